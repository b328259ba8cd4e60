"""A resolved-rate (damped least-squares IK) input sequence toward the reference pose, as one MPPI candidate.

Not in the paper. With 12 samples in a 10-dimensional input space, MPPI alone
rarely finds the few-centimetre funnel behind a handle: the perturbations wander
and the weighted mean wanders with them. This module adds one guided candidate
per iteration: the joint velocity that a damped least-squares IK step would
command to move the finger tip toward the reference point and the finger axis
toward the reference axis, with the arm's null space pulled toward its rest
posture. MPPI scores it with the same rollout and cost as every other sample, so
it only wins when the model predicts it is better (e.g. it is collision free).

Shapes: n inputs; the task error is 6-dimensional (tip position, finger axis).
"""

from __future__ import annotations

from dataclasses import dataclass

import torch

from policies.robot_model import RobotModel


@dataclass
class ResolvedRateConfig:
    """Settings of the guided candidate.

    Attributes:
        gain: task-space error is closed at this rate (1/s).
        max_tip_speed: the commanded tip speed is capped at this (m/s).
        damping: lambda of the damped pseudo-inverse (keeps speeds bounded near singularities).
        axis_weight: weight of the finger-axis error against the tip-position error (m per unit axis error).
        posture_gain: null-space pull (1/s) of the posture joints toward the rest posture.
        stance_gain: rate (1/s) at which a mobile base drives to its stance: the shoulder
            at a comfortable distance ``stance_reach`` (m) from the reference point,
            horizontally between ``stance_min_distance`` and ``stance_max_distance`` (m)
            from it, behind the finger (or on the robot's side of the point when the
            finger is near vertical), the base facing the point. The arm then works in
            front of the base instead of the base driving into the object.
        arm_reach: a mobile robot's arm starts reaching once the point is this close (m) to its
            shoulder (fully 0.2 m closer); before, only the base moves.
        limit_zone: joints within this distance (rad or m) of a limit take a smaller share of the task.
        limit_margin: no joint is driven closer than this to a limit.
        step: finite-difference step (input units) of the Jacobian.
    """

    gain: float = 2.0
    max_tip_speed: float = 0.4
    damping: float = 0.05
    axis_weight: float = 0.3
    posture_gain: float = 0.3
    stance_gain: float = 1.0
    stance_reach: float = 0.65
    stance_min_distance: float = 0.45
    stance_max_distance: float = 0.65
    arm_reach: float = 1.0
    limit_zone: float = 0.3
    limit_margin: float = 0.05
    step: float = 1e-3


class ResolvedRatePrior:
    """Damped least-squares IK in input coordinates (see the module docstring).

    Args:
        robot: the robot model (its ``input_jacobian`` and posture).
        config: the settings.
    """

    def __init__(self, robot: RobotModel, config: ResolvedRateConfig | None = None):
        self.robot = robot
        self.config = config or ResolvedRateConfig()

    def velocity(self, q: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
        """Inputs (..., n) that move the tip from joint values ``q`` (..., n) toward ``pose`` (..., 4, 4).

        A mobile base drives to its stance (see ``ResolvedRateConfig``) and the arm
        solves the tip task with the base motion as feed-forward; a robot without a
        base solves the task with all its inputs.
        """
        config = self.config
        tip, axis, jacobian = self.robot.tip_jacobian(q, config.step)  # (..., 3), (..., 3), (..., 6, n)
        position_error = pose[..., :3, 3] - tip
        distance = position_error.norm(dim=-1, keepdim=True)
        speed = (config.gain * distance).clamp_max(config.max_tip_speed)
        error = torch.cat([position_error / distance.clamp_min(1e-9) * speed,
                           config.gain * config.axis_weight * (pose[..., :3, 2] - axis)], dim=-1)
        jacobian = torch.cat([jacobian[..., :3, :], config.axis_weight * jacobian[..., 3:, :]], dim=-2)
        velocity = torch.zeros_like(q)
        solved = list(range(self.robot.n))
        if self.robot.base_index is not None:
            base = self.robot.base_index
            solved = [i for i in solved if i not in base]
            velocity[..., base], gate = self._stance_inputs(q, pose[..., :3, 3], pose[..., :3, 2])
            error = error - (jacobian[..., base] @ velocity[..., base, None])[..., 0]
            # the arm reaches only once the point comes within its reach; before, it keeps its posture
            error = error * gate[..., None]
        # joints near a limit take a smaller share of the task (weighted damped least squares)
        lower, upper = self.robot.joint_lower[solved], self.robot.joint_upper[solved]
        room = torch.minimum(q[..., solved] - lower, upper - q[..., solved])
        weight = (room / config.limit_zone).clamp(0.05, 1.0)
        arm = jacobian[..., solved]
        weighted = arm.transpose(-1, -2) * weight[..., None]  # W A^T, (..., m, 6)
        gram = arm @ weighted + config.damping**2 * torch.eye(6, dtype=q.dtype)
        inverse = weighted @ torch.linalg.inv(gram)  # (..., m, 6)
        velocity[..., solved] = (inverse @ error[..., None])[..., 0]
        if self.robot.rest is not None:
            # posture pull projected into the task's null space
            pull = (config.posture_gain * (self.robot.rest - q) * self.robot.posture_mask)[..., solved]
            velocity[..., solved] += pull - (inverse @ (arm @ pull[..., None]))[..., 0]
        # never drive a joint closer than limit_margin to its limit
        margin = config.limit_margin
        velocity[..., solved] = torch.maximum(torch.minimum(velocity[..., solved], config.gain * (upper - margin - q[..., solved])),
                                              config.gain * (lower + margin - q[..., solved]))
        # scale the whole vector into the bounds, so the direction of the motion is kept
        ratio = torch.maximum(velocity / self.robot.velocity_upper, velocity / self.robot.velocity_lower)
        return velocity / ratio.max(dim=-1, keepdim=True).values.clamp_min(1.0)

    def _stance_inputs(self, q: torch.Tensor, point: torch.Tensor, axis: torch.Tensor):
        """Base inputs (..., 3) that drive the shoulder to its stance, facing ``point``, and the arm's gate (...).

        The inputs are base-frame vx, vy and yaw rate; the gate is 0 while the point is out of ``arm_reach``, 1 from
        0.2 m closer.
        """
        config = self.config
        ix, iy, iyaw = self.robot.base_index
        shoulder = self.robot.chain.frames(q)[self.robot.shoulder_index][1]
        behind = -axis[..., :2]
        toward_robot = shoulder[..., :2] - point[..., :2]
        direction = torch.where(behind.norm(dim=-1, keepdim=True) < 0.3, toward_robot, behind)
        direction = direction / direction.norm(dim=-1, keepdim=True).clamp_min(1e-9)
        height = point[..., 2] - shoulder[..., 2]
        horizontal = (config.stance_reach**2 - height**2).clamp_min(0.0).sqrt()
        horizontal = horizontal.clamp(config.stance_min_distance, config.stance_max_distance)
        stance = point[..., :2] + horizontal[..., None] * direction
        world = config.stance_gain * (stance - shoulder[..., :2])
        facing = torch.atan2(point[..., 1] - q[..., iy], point[..., 0] - q[..., ix])
        turn = torch.remainder(facing - q[..., iyaw] + torch.pi, 2 * torch.pi) - torch.pi
        c, s = torch.cos(q[..., iyaw]), torch.sin(q[..., iyaw])
        # world-frame velocity -> base frame
        inputs = torch.stack([c * world[..., 0] + s * world[..., 1], -s * world[..., 0] + c * world[..., 1],
                              config.stance_gain * turn], dim=-1)
        gate = ((config.arm_reach - (point - shoulder).norm(dim=-1)) / 0.2).clamp(0.0, 1.0)
        return inputs, gate

    def sequence(self, q: torch.Tensor, pose: torch.Tensor, num_steps: int) -> torch.Tensor:
        """The candidate (1, T, n): the resolved-rate input for ``q`` (n,) and ``pose`` (4, 4), held over the horizon."""
        return self.velocity(q, pose).expand(1, num_steps, -1).clone()

    def solve(self, q: torch.Tensor, poses: torch.Tensor, duration_s: float = 6.0, step_s: float = 0.05) -> torch.Tensor:
        """Joint paths (B, S, n) of the resolved-rate law run on the model from ``q`` (n,) to each of ``poses`` (B, 4, 4).

        Velocities are integrated directly (no acceleration limit): the path a
        proposer checks for reach and collision before it commits to a pose.
        """
        current = q.expand(poses.shape[0], -1).clone()
        path = []
        for _ in range(int(round(duration_s / step_s))):
            inputs = self.velocity(current, poses)
            # inputs -> joint velocities (base inputs are base-frame velocities)
            joint_velocity = (self.robot.input_to_joint_velocity(current) @ inputs[..., None])[..., 0]
            current = current + joint_velocity * step_s
            path.append(current)
        return torch.stack(path, dim=1)
