"""Stage-cost terms of the sampling-based controller (paper appendix, "Sampling-based controller").

Every term maps a predicted :class:`Rollout` (K samples, T steps) and the current
:class:`Reference` to stage costs of shape (K, T); a :class:`CostFunction` sums
its terms over time into (K,) for MPPI. The two controller modes of the task
scheduler are two term sets: reaching (m = 1: collision + joint limits + arm
reach + pose reach) and interacting (m = 2: object + joint limits + arm reach +
pose reach).
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

import numpy as np
import torch


@dataclass
class Rollout:
    """Predicted trajectories of K samples over T steps.

    Attributes:
        q: (K, T, n_q) robot joint values.
        ee_pose: (K, T, 4, 4) end-effector (finger tip) poses in the world frame.
        object_q: (K, T) object joint values.
        clearance: (K, T) smallest signed distance between robot and object geometry (m); < 0 is
            penetration. None in an interacting rollout: that mode's cost has no collision term
            (touching is the point), so the rollout models skip the distance work.
        reach: (K, T) arm reach r(q): distance from the arm's shoulder to the end effector (m).
        step_weight: (T,) how many integration steps each entry stands for, where a rollout
            model evaluates only every few steps (see ``policies.dynamics.evaluated_steps``);
            None: every step is evaluated.
    """

    q: torch.Tensor
    ee_pose: torch.Tensor
    object_q: torch.Tensor
    clearance: torch.Tensor | None
    reach: torch.Tensor
    step_weight: torch.Tensor | None = None


@dataclass
class Reference:
    """What the controller is asked to achieve.

    Attributes:
        object_target: o*, the target object joint value.
        pose: (4, 4) reference end-effector pose (point p and orientation R), world frame; or
            (K, T, 4, 4), one per rollout step (a pose attached to the moving part).
    """

    object_target: float
    pose: torch.Tensor


class CostTerm(Protocol):
    """A stage-cost term: maps a rollout and the reference to stage costs (K, T)."""

    def __call__(self, rollout: Rollout, reference: Reference) -> torch.Tensor:
        """Stage costs (K, T)."""
        ...


def so3_log(rotation: torch.Tensor) -> torch.Tensor:
    """Rotation vectors (..., 3) of rotation matrices (..., 3, 3); stable near 0 and pi."""
    trace = rotation[..., 0, 0] + rotation[..., 1, 1] + rotation[..., 2, 2]
    cos = ((trace - 1) / 2).clamp(-1.0, 1.0)
    angle = torch.acos(cos)
    skew = torch.stack([
        rotation[..., 2, 1] - rotation[..., 1, 2],
        rotation[..., 0, 2] - rotation[..., 2, 0],
        rotation[..., 1, 0] - rotation[..., 0, 1],
    ], dim=-1)
    small = angle < 1e-4
    scale = torch.where(small, 0.5 + angle**2 / 12, angle / (2 * torch.sin(angle).clamp_min(1e-12)))
    vector = skew * scale[..., None]
    near_pi = angle > torch.pi - 1e-2
    if not bool(near_pi.any()):  # the usual case: the exact branch below costs as much as everything above
        return vector
    # near pi the skew part vanishes; the symmetric part gives a a^T = (S - cos I) / (1 - cos) exactly,
    # and its largest column the axis a
    symmetric = (rotation + rotation.transpose(-1, -2)) / 2
    eye = torch.eye(3, dtype=rotation.dtype)
    outer = (symmetric - cos[..., None, None] * eye) / (1 - cos[..., None, None]).clamp_min(1e-12)
    column = outer.diagonal(dim1=-2, dim2=-1).argmax(-1)
    axis_pi = torch.gather(outer, -1, column[..., None, None].expand(*column.shape, 3, 1))[..., 0]
    axis_pi = axis_pi / axis_pi.norm(dim=-1, keepdim=True).clamp_min(1e-12)
    axis_pi = torch.where((axis_pi * skew).sum(-1, keepdim=True) < 0, -axis_pi, axis_pi)
    return torch.where(near_pi[..., None], axis_pi * angle[..., None], vector)


def rigid_inverse(transform: torch.Tensor) -> torch.Tensor:
    """Inverses (..., 4, 4) of rigid transforms: (R, p) -> (R^T, -R^T p), exact and cheaper than a general inverse."""
    inverse = torch.zeros_like(transform)
    rotation = transform[..., :3, :3].transpose(-1, -2)
    inverse[..., :3, :3] = rotation
    inverse[..., :3, 3] = -(rotation @ transform[..., :3, 3:4])[..., 0]
    inverse[..., 3, 3] = 1.0
    return inverse


def se3_log(transform: torch.Tensor) -> torch.Tensor:
    """Twist coordinates (..., 6) = (rho, phi) of rigid transforms (..., 4, 4)."""
    phi = so3_log(transform[..., :3, :3])
    theta = phi.norm(dim=-1, keepdim=True)
    # rho = V^-1 p with V^-1 = I - hat/2 + (1/theta^2)(1 - theta sin(theta) / (2 (1 - cos theta))) hat^2, where
    # hat v = phi x v: two cross products instead of building hat
    safe = theta.clamp_min(1e-6)
    coefficient = torch.where(
        theta < 1e-4, torch.full_like(theta, 1.0 / 12.0),
        (1 - safe * torch.sin(safe) / (2 * (1 - torch.cos(safe)))) / safe**2,
    )
    position = transform[..., :3, 3]
    turned = torch.linalg.cross(phi, position)
    rho = position - 0.5 * turned + coefficient * torch.linalg.cross(phi, turned)
    return torch.cat([rho, phi], dim=-1)


@dataclass
class ObjectCost:
    """c_o = w (o - o*)^2: the manipulation objective."""

    weight: float = 100.0

    def __call__(self, rollout: Rollout, reference: Reference) -> torch.Tensor:
        """Stage costs (K, T): w (o - o*)^2 of the rollout's object values."""
        return self.weight * (rollout.object_q - reference.object_target) ** 2


@dataclass
class PoseReachCost:
    """c_t = || log(T*^-1 T(q)) ||^2_W: end-effector distance to the reference pose on SE(3).

    The twist is expressed in the reference frame; ``weights`` = (3 translation,
    3 rotation). The default ignores rotation about the reference's z axis: the
    finger is a cylinder, so spinning it about its own axis changes nothing.
    """

    weights: Sequence[float] = (3000.0, 3000.0, 3000.0, 300.0, 300.0, 0.0)

    def __call__(self, rollout: Rollout, reference: Reference) -> torch.Tensor:
        """Stage costs (K, T): the weighted squared twist from the reference pose to the end-effector pose."""
        error = rigid_inverse(reference.pose.to(rollout.ee_pose.dtype)) @ rollout.ee_pose
        twist = se3_log(error)
        weights = torch.as_tensor(self.weights, dtype=twist.dtype)
        return (weights * twist**2).sum(-1)


@dataclass
class CollisionCost:
    """c_c = w_c if robot and object overlap, else 0 (plus an optional slope on the penetration depth).

    ``tolerance`` (m) is the overlap that still counts as none: a rollout model whose
    collision geometry over-approximates the robot (spheres around its links) sets it
    to how much the geometry bulges beyond the real surfaces.
    """

    weight: float = 1000.0
    depth_weight: float = 0.0
    tolerance: float = 0.0

    def __call__(self, rollout: Rollout, reference: Reference) -> torch.Tensor:
        """Stage costs (K, T) from the rollout's clearance; raises ValueError for a rollout without clearance."""
        if rollout.clearance is None:
            raise ValueError("the collision cost needs a rollout with clearance "
                             "(a reaching rollout, interacting=False)")
        depth = (-rollout.clearance - self.tolerance).clamp_min(0.0)
        return torch.where(depth > 0, self.weight + self.depth_weight * depth, torch.zeros_like(depth))


@dataclass
class JointLimitCost:
    """c_j = sum over joints of 1[q > q_up](w_j + W_j (q - q_up)^2) + 1[q < q_lo](w_j + W_j (q - q_lo)^2)."""

    lower: torch.Tensor
    upper: torch.Tensor
    weight: float = 1000.0
    quadratic_weight: float = 10000.0

    def __call__(self, rollout: Rollout, reference: Reference) -> torch.Tensor:
        """Stage costs (K, T): the limit costs of the rollout's joint values, summed over joints."""
        above = (rollout.q - self.upper).clamp_min(0.0)
        below = (self.lower - rollout.q).clamp_min(0.0)
        cost = (above > 0) * (self.weight + self.quadratic_weight * above**2)
        cost = cost + (below > 0) * (self.weight + self.quadratic_weight * below**2)
        return cost.sum(-1)


@dataclass
class ArmReachCost:
    """c_a = 1[r(q) > r_max](w_a + w_as (r(q) - r_max)): keeps the end effector within the arm's reach."""

    max_reach: float = 0.8
    weight: float = 100.0
    slope: float = 1000.0

    def __call__(self, rollout: Rollout, reference: Reference) -> torch.Tensor:
        """Stage costs (K, T) of the rollout's arm reach beyond ``max_reach``."""
        excess = rollout.reach - self.max_reach
        return torch.where(excess > 0, self.weight + self.slope * excess, torch.zeros_like(excess))


@dataclass
class CostFunction:
    """Sum of stage-cost terms over time: (K, T) per term -> (K,).

    Each step is weighted by the integration steps it stands for (``Rollout.step_weight``).
    """

    terms: list[CostTerm] = field(default_factory=list)

    def stage(self, rollout: Rollout, reference: Reference) -> torch.Tensor:
        """Total stage cost (K, T)."""
        total = torch.zeros_like(rollout.object_q)
        for term in self.terms:
            total = total + term(rollout, reference)
        return total

    def __call__(self, rollout: Rollout, reference: Reference) -> torch.Tensor:
        """Total cost (K,): the stage costs summed over time, each step weighted by ``Rollout.step_weight``."""
        stage = self.stage(rollout, reference)
        return stage.sum(-1) if rollout.step_weight is None else stage @ rollout.step_weight.to(stage.dtype)


REACHING = 1
INTERACTING = 2


def mode_cost(mode: int, *, object_cost: ObjectCost, pose: PoseReachCost, collision: CollisionCost,
              limits: JointLimitCost, reach: ArmReachCost) -> CostFunction:
    """The appendix's two modes: reaching (m = 1) and interacting (m = 2)."""
    if mode == REACHING:
        return CostFunction([collision, limits, reach, pose])
    if mode == INTERACTING:
        return CostFunction([object_cost, limits, reach, pose])
    raise ValueError(f"unknown controller mode {mode!r}; "
                     f"valid modes: {REACHING} (reaching), {INTERACTING} (interacting)")


def mode_cost_parameters(cost: CostFunction, object_target: float) -> tuple[int, torch.Tensor, JointLimitCost] | None:
    """A :func:`mode_cost` cost as the native rollout kernel reads it, or None for any other cost.

    Returns the mode, the 17 parameters (collision weight, depth weight, tolerance; joint-limit weight, quadratic
    weight; max reach, reach weight, slope; the six pose weights; object weight, ``object_target``) and the
    joint-limit term (its bounds). The terms must be exactly those :func:`mode_cost` builds, of exactly these types:
    a cost with other terms, or subclasses, keeps the torch code.
    """
    kinds = [type(term) for term in cost.terms]
    if kinds == [CollisionCost, JointLimitCost, ArmReachCost, PoseReachCost]:
        mode, (collision, limits, reach, pose), objective = REACHING, cost.terms, ObjectCost(0.0)
    elif kinds == [ObjectCost, JointLimitCost, ArmReachCost, PoseReachCost]:
        mode, (objective, limits, reach, pose), collision = INTERACTING, cost.terms, CollisionCost(0.0)
    else:
        return None
    values = [collision.weight, collision.depth_weight, collision.tolerance, limits.weight, limits.quadratic_weight,
              reach.max_reach, reach.weight, reach.slope, *pose.weights, objective.weight, object_target]
    return mode, torch.from_numpy(np.array(values, dtype=np.float32)), limits  # NumPy: a third of torch.tensor's time
