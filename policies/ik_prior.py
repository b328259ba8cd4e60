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

The algebra runs in NumPy (float64) on the model's Jacobian: it is a few dozen
operations on 6 x n matrices, where each torch call costs more than the arithmetic.
Tensors go in and come out. In float32 without gradients the whole law, Jacobian
included, is one native call (``policies.native``, ``resolved_rate``) where a C
compiler builds it; the NumPy code defines it.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from policies import native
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
        # the base's inputs and the arm's (the solved ones) as slices: list indexing costs more than the algebra
        n, base = robot.n, robot.base_index
        if base is None:
            self._base, self._solved = None, slice(0, n)
        elif base == list(range(base[0], base[0] + 3)) and base[0] in (0, n - 3):
            self._base = slice(base[0], base[0] + 3)
            self._solved = slice(3, n) if base[0] == 0 else slice(0, n - 3)
        else:
            raise ValueError(f"the base inputs {base} must be the first or the last three")

        def numpy(tensor):
            return tensor.double().numpy()

        self._lower, self._upper = numpy(robot.joint_lower)[self._solved], numpy(robot.joint_upper)[self._solved]
        self._velocity_lower, self._velocity_upper = numpy(robot.velocity_lower), numpy(robot.velocity_upper)
        self._rest_pull = None if robot.rest is None else numpy(robot.rest * robot.posture_mask)[self._solved]
        self._posture_mask = numpy(robot.posture_mask)[self._solved]
        # the native kernel's constant inputs
        self._native = robot.chain._native
        f32 = torch.float32
        rest = torch.zeros(n) if robot.rest is None else robot.rest * robot.posture_mask
        self._native_bounds = tuple(x.to(f32).contiguous() for x in (
            robot.joint_lower, robot.joint_upper, robot.velocity_lower, robot.velocity_upper))
        self._native_posture = (rest.to(f32).contiguous(), (robot.posture_mask if robot.rest is not None
                                                             else torch.zeros(n)).to(f32).contiguous())
        c = self.config
        self._native_config = torch.tensor(
            [c.gain, c.max_tip_speed, c.damping, c.axis_weight, c.posture_gain, c.stance_gain, c.stance_reach,
             c.stance_min_distance, c.stance_max_distance, c.arm_reach, c.limit_zone, c.limit_margin, c.step],
            dtype=f32)
        self._native_constants = native.resolved_rate_constants(
            robot.chain._native_chain, robot.ee_index, robot.shoulder_index,
            None if self._base is None else self._base.start, self._native_bounds, self._native_posture,
            self._native_config)

    def velocity(self, q: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
        """Inputs (..., n) that move the tip from joint values ``q`` (..., n) toward ``pose`` (..., 4, 4).

        A mobile base drives to its stance (see ``ResolvedRateConfig``) and the arm
        solves the tip task with the base motion as feed-forward; a robot without a
        base solves the task with all its inputs.
        """
        if self._native is not None and q.dtype == torch.float32 and not q.requires_grad:
            return self._native_velocity(q, pose)
        config = self.config
        tip, axis, jacobian = (x.double().numpy() for x in self.robot.tip_jacobian(q, config.step))
        q_np = q.detach().double().numpy()
        pose = pose.detach().double().numpy()
        point, finger_axis = pose[..., :3, 3], pose[..., :3, 2]
        position_error = point - tip
        distance = np.linalg.norm(position_error, axis=-1, keepdims=True)
        speed = np.minimum(config.gain * distance, config.max_tip_speed)
        error = np.concatenate([position_error / np.maximum(distance, 1e-9) * speed,
                                config.gain * config.axis_weight * (finger_axis - axis)], axis=-1)
        jacobian = np.concatenate([jacobian[..., :3, :], config.axis_weight * jacobian[..., 3:, :]], axis=-2)
        velocity = np.zeros(np.broadcast_shapes(q_np.shape, point.shape[:-1] + q_np.shape[-1:]))
        solved = self._solved
        if self._base is not None:
            base = self._base
            velocity[..., base], gate = self._stance_inputs(q, q_np, point, finger_axis)
            error = error - (jacobian[..., base] @ velocity[..., base, None])[..., 0]
            # the arm reaches only once the point comes within its reach; before, it keeps its posture
            error = error * gate[..., None]
        # joints near a limit take a smaller share of the task (weighted damped least squares)
        lower, upper, arm_q = self._lower, self._upper, q_np[..., solved]
        room = np.minimum(arm_q - lower, upper - arm_q)
        weight = np.clip(room / config.limit_zone, 0.05, 1.0)
        arm = jacobian[..., solved]
        weighted = np.swapaxes(arm, -1, -2) * weight[..., None]  # W A^T, (..., m, 6)
        gram = arm @ weighted + config.damping**2 * np.eye(6)
        inverse = weighted @ np.linalg.inv(gram)  # (..., m, 6)
        arm_velocity = (inverse @ error[..., None])[..., 0]
        if self._rest_pull is not None:
            # posture pull projected into the task's null space
            pull = config.posture_gain * (self._rest_pull - arm_q * self._posture_mask)
            arm_velocity = arm_velocity + pull - (inverse @ (arm @ pull[..., None]))[..., 0]
        # never drive a joint closer than limit_margin to its limit
        margin = config.limit_margin
        velocity[..., solved] = np.maximum(np.minimum(arm_velocity, config.gain * (upper - margin - arm_q)),
                                           config.gain * (lower + margin - arm_q))
        # scale the whole vector into the bounds, so the direction of the motion is kept
        ratio = np.maximum(velocity / self._velocity_upper, velocity / self._velocity_lower)
        velocity = velocity / np.maximum(ratio.max(axis=-1, keepdims=True), 1.0)
        return torch.as_tensor(velocity, dtype=q.dtype)

    def _native_velocity(self, q: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
        """:meth:`velocity` in one native call (``policies.native``, ``resolved_rate``)."""
        if q.dim() == 1 and pose.dim() == 2:  # the controller's guide: one configuration, one pose
            return native.resolved_rate(self._native, q, pose, self._native_constants)
        batch = np.broadcast_shapes(q.shape[:-1], pose.shape[:-2])  # torch.broadcast_shapes imports sympy
        flat_q = q.expand(*batch, q.shape[-1]).reshape(-1, q.shape[-1])
        flat_pose = pose.expand(*batch, 4, 4).reshape(-1, 4, 4)
        inputs = native.resolved_rate(self._native, flat_q, flat_pose, self._native_constants)
        return inputs.reshape(*batch, q.shape[-1])

    def _stance_inputs(self, q: torch.Tensor, q_np: np.ndarray, point: np.ndarray, axis: np.ndarray):
        """Base inputs (..., 3) that drive the shoulder to its stance, facing ``point``, and the arm's gate (...).

        The inputs are base-frame vx, vy and yaw rate; the gate is 0 while the point is out of ``arm_reach``, 1 from
        0.2 m closer. ``q`` (..., n) is given as the tensor (for the chain) and as ``q_np``.
        """
        config = self.config
        ix, iy, iyaw = self.robot.base_index
        shoulder = self.robot.chain.frames(q)[self.robot.shoulder_index][1].double().numpy()
        behind = -axis[..., :2]
        toward_robot = shoulder[..., :2] - point[..., :2]
        direction = np.where(np.linalg.norm(behind, axis=-1, keepdims=True) < 0.3, toward_robot, behind)
        direction = direction / np.maximum(np.linalg.norm(direction, axis=-1, keepdims=True), 1e-9)
        height = point[..., 2] - shoulder[..., 2]
        horizontal = np.sqrt(np.maximum(config.stance_reach**2 - height**2, 0.0))
        horizontal = np.clip(horizontal, config.stance_min_distance, config.stance_max_distance)
        stance = point[..., :2] + horizontal[..., None] * direction
        world = config.stance_gain * (stance - shoulder[..., :2])
        facing = np.arctan2(point[..., 1] - q_np[..., iy], point[..., 0] - q_np[..., ix])
        turn = np.remainder(facing - q_np[..., iyaw] + np.pi, 2 * np.pi) - np.pi
        c, s = np.cos(q_np[..., iyaw]), np.sin(q_np[..., iyaw])
        # world-frame velocity -> base frame
        inputs = np.stack([c * world[..., 0] + s * world[..., 1], -s * world[..., 0] + c * world[..., 1],
                           config.stance_gain * turn], axis=-1)
        gate = np.clip((config.arm_reach - np.linalg.norm(point - shoulder, axis=-1)) / 0.2, 0.0, 1.0)
        return inputs, gate

    def sequence(self, q: torch.Tensor, pose: torch.Tensor, num_steps: int) -> torch.Tensor:
        """The candidate (1, T, n).

        The resolved-rate input for ``q`` (n,) and ``pose`` (4, 4), held over the horizon.
        """
        return self.velocity(q, pose).expand(1, num_steps, -1).clone()

    def solve(self, q: torch.Tensor, poses: torch.Tensor, duration_s: float = 6.0,
              step_s: float = 0.05) -> torch.Tensor:
        """Joint paths (B, S, n) of the resolved-rate law run on the model.

        From ``q`` (n,) to each of ``poses`` (B, 4, 4). Velocities are integrated directly (no acceleration
        limit): the path a proposer checks for reach and collision before it commits to a pose.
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
