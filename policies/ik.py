"""Whole-body inverse kinematics onto an interaction pose: is the pose one the robot can take at all?

The paper's EE-aware + IK filter, with its authors' limits: a damped-least-squares
IK of the whole robot (a mobile base's x, y and yaw free with the arm) onto the
finger pose, tried from the current configuration and then from arm configurations
drawn within the joint limits. A pose passes when one start converges within the
joint limits and with the finger tip clear of the base's footprint; the robot cannot
reach into its own body. The authors' solver also gives up early on a slow start and
tests the base on the world's axes; on this robot the first refuses nothing more and
the second refuses the poses reached best (docs/experiments/2026-12-21-ik-rules.md).

The finger is a rod, so a pose is its tip point and its axis; the roll about the
axis is free. The error is the 6-vector (tip position error (m), finger axis error
(unit vector difference)), and a start has converged when its norm is below the
tolerance.

Shapes: B starts solved at once, n inputs; the Jacobian is the robot model's (6, n)
in input coordinates (a mobile base's are base-frame velocities).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import torch

from agent_aware_envs.robots.urdf import BASE_SIZE
from policies.robot_model import RobotModel


@dataclass(frozen=True)
class IKConfig:
    """Settings of :func:`solve_pose_ik` (defaults: the paper authors' iterations, tolerance and restarts).

    Attributes:
        max_iterations: damped-least-squares steps per start.
        tolerance: a start has converged when the norm of its 6-vector pose error is below this.
        restarts: further starts after the current configuration, the arm drawn uniformly within its limits
            (the base starts where it is).
        damping: lambda of the damped pseudo-inverse.
        max_step: the largest input change of one step (rad or m, Euclidean over the inputs).
        footprint_margin: a solution whose finger tip lies over the base's footprint grown by this (m) is refused.
        stall_iterations, stall_improvement: a start whose error fell by less than ``stall_improvement`` over the
            last ``stall_iterations`` steps is given up (damped least squares stuck in a local minimum or out of
            reach does not converge later; this only saves time).
        jacobian_step: finite-difference step (input units) of the Jacobian.
    """

    max_iterations: int = 1000
    tolerance: float = 1e-2
    restarts: int = 20
    damping: float = 0.05
    max_step: float = 0.2
    footprint_margin: float = 0.05
    stall_iterations: int = 50
    stall_improvement: float = 1e-4
    jacobian_step: float = 1e-3

    def __post_init__(self):
        if self.max_iterations < 1 or self.restarts < 0 or self.tolerance <= 0:
            raise ValueError(f"IKConfig needs max_iterations >= 1, restarts >= 0, tolerance > 0, got {self}")


@dataclass(frozen=True)
class IKResult:
    """The outcome of :func:`solve_pose_ik`.

    Attributes:
        success: a start converged within the joint limits, clear of the base footprint.
        q: (n,) the solution, or the start that came closest where none succeeded.
        error: the norm of the pose error at ``q``.
        iterations: steps taken by the round that ended the search.
        starts: starts tried (1 plus the restarts used).
        reason: "" on success, else why the pose was refused.
    """

    success: bool
    q: np.ndarray
    error: float
    iterations: int
    starts: int
    reason: str = ""


def pose_error(robot: RobotModel, q: torch.Tensor, pose: torch.Tensor) -> torch.Tensor:
    """Norms (B,) of the 6-vector (tip position error, finger axis error) at ``q`` (B, n) for ``pose`` (4, 4)."""
    frames = robot.ee_pose(robot.chain.frames(q))
    return torch.cat([pose[:3, 3] - frames[:, :3, 3], pose[:3, 2] - frames[:, :3, 2]], dim=-1).norm(dim=-1)


def over_footprint(robot: RobotModel, q: torch.Tensor, point: torch.Tensor, margin: float) -> torch.Tensor:
    """(B,) whether ``point`` (3,) lies over the base's footprint, grown by ``margin``, at ``q`` (B, n).

    Always False for a robot without a mobile base.
    """
    if robot.base_index is None:
        return torch.zeros(q.shape[0], dtype=torch.bool)
    ix, iy, iyaw = robot.base_index
    dx, dy = point[0] - q[:, ix], point[1] - q[:, iy]
    c, s = torch.cos(q[:, iyaw]), torch.sin(q[:, iyaw])
    along, across = c * dx + s * dy, -s * dx + c * dy
    return (along.abs() < BASE_SIZE[0] / 2 + margin) & (across.abs() < BASE_SIZE[1] / 2 + margin)


def _solve_round(robot: RobotModel, starts: torch.Tensor, pose: torch.Tensor, config: IKConfig):
    """Damped least squares from each of ``starts`` (B, n); returns (q (B, n), error (B,), ok (B,), steps taken).

    A start is frozen once it has converged or stalled; the round ends when one has converged clear of the
    footprint, or when no start is left or the iterations are used up.
    """
    q = starts.clone()
    lower, upper = robot.joint_lower.to(q.dtype), robot.joint_upper.to(q.dtype)
    target = torch.cat([pose[:3, 3], pose[:3, 2]])
    identity = torch.eye(6, dtype=q.dtype)
    active = torch.ones(q.shape[0], dtype=torch.bool)
    error = torch.full((q.shape[0],), float("inf"), dtype=q.dtype)
    history = []  # the errors of the last stall_iterations steps
    for iteration in range(1, config.max_iterations + 1):
        tip, axis, jacobian = robot.tip_jacobian(q[active], config.jacobian_step)
        residual = target - torch.cat([tip, axis], dim=-1)  # (b, 6) for the b active starts
        error[active] = residual.norm(dim=-1)
        history = (history + [error.clone()])[-config.stall_iterations - 1:]
        stalled = (len(history) > config.stall_iterations) & (history[0] - error < config.stall_improvement)
        still = (error >= config.tolerance)[active] & ~stalled[active]  # (b,)
        active[active.clone()] = still
        ok = (error < config.tolerance) & ~over_footprint(robot, q, pose[:3, 3], config.footprint_margin)
        if ok.any() or not active.any():
            return q, error, ok, iteration
        jacobian, residual = jacobian[still], residual[still]
        gram = jacobian @ jacobian.transpose(-1, -2) + config.damping**2 * identity
        step = (jacobian.transpose(-1, -2) @ torch.linalg.solve(gram, residual[..., None]))[..., 0]
        step = step * (config.max_step / step.norm(dim=-1, keepdim=True).clamp_min(config.max_step))
        moved = (robot.input_to_joint_velocity(q[active]) @ step[..., None])[..., 0]
        q[active] = torch.minimum(torch.maximum(q[active] + moved, lower), upper)
    ok = (error < config.tolerance) & ~over_footprint(robot, q, pose[:3, 3], config.footprint_margin)
    return q, error, ok, config.max_iterations


def solve_pose_ik(robot: RobotModel, pose: np.ndarray, q0: np.ndarray, rng: np.random.Generator,
                  config: IKConfig | None = None) -> IKResult:
    """Whole-body IK of ``robot`` onto the finger pose ``pose`` (4, 4), from ``q0`` (n,) and then random restarts.

    The first round starts from ``q0``; where it fails, a second round solves ``config.restarts`` starts at once:
    the base where ``q0`` has it, the other joints drawn uniformly within their limits with ``rng``. Of the starts
    that succeed, the first is returned.
    """
    config = config or IKConfig()
    dtype = robot.dtype
    pose_t = torch.as_tensor(np.asarray(pose), dtype=dtype)
    start = torch.as_tensor(np.asarray(q0), dtype=dtype)[None]
    q, error, ok, iterations = _solve_round(robot, start, pose_t, config)
    starts = 1
    if not ok.any() and config.restarts > 0:
        lower, upper = robot.chain.lower, robot.chain.upper
        drawn = np.repeat(np.asarray(q0, dtype=float)[None], config.restarts, axis=0)
        solved = np.ones(robot.n, dtype=bool)
        if robot.base_index is not None:
            solved[robot.base_index] = False
        bounded = solved & np.isfinite(lower) & np.isfinite(upper)
        drawn[:, bounded] = rng.uniform(lower[bounded], upper[bounded], size=(config.restarts, int(bounded.sum())))
        unbounded = solved & ~bounded
        drawn[:, unbounded] = rng.uniform(-np.pi, np.pi, size=(config.restarts, int(unbounded.sum())))
        restart_q, restart_error, restart_ok, iterations = _solve_round(
            robot, torch.as_tensor(drawn, dtype=dtype), pose_t, config)
        starts += config.restarts
        q, error, ok = torch.cat([q, restart_q]), torch.cat([error, restart_error]), torch.cat([ok, restart_ok])
    if ok.any():
        best = int(torch.nonzero(ok)[0])
        return IKResult(True, q[best].numpy().astype(float), float(error[best]), iterations, starts)
    best = int(error.argmin())
    converged = bool((error < config.tolerance).any())
    reason = ("every converged solution puts the finger tip over the base's footprint" if converged
              else f"no start converged (best pose error {float(error[best]):.3f})")
    return IKResult(False, q[best].numpy().astype(float), float(error[best]), iterations, starts, reason)
