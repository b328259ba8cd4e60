"""Interaction poses: the contract between pose proposers (agents) and the controller.

A pose is where the finger tip should be (point p, world frame) and how the
finger points (rotation R whose z column is the finger axis, from flange to tip).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from agent_aware_envs.objects.model import ObjectModel


class NoPoseError(Exception):
    """Raised by a proposer that has no pose to give for this observation (the arm hides the movable part,
    the cloud is empty, every candidate fails a filter); its message says why.

    It is an outcome, not a fault: the policy backs the robot out of the camera's way and asks again, and
    ends the task with the message as its ``reason`` once the re-observations are used up.
    """


@dataclass(frozen=True)
class InteractionPose:
    """One proposal: finger-tip point (3,), rotation (3, 3) with the finger axis as z, and a score."""

    point: np.ndarray
    rotation: np.ndarray
    score: float = 0.0

    @property
    def matrix(self) -> np.ndarray:
        """The pose as a (4, 4) transform."""
        out = np.eye(4)
        out[:3, :3] = self.rotation
        out[:3, 3] = self.point
        return out

    @property
    def direction(self) -> np.ndarray:
        """Unit finger axis (3,)."""
        return self.rotation[:, 2]


def frame_along(direction: np.ndarray, roll_hint: np.ndarray | None = None) -> np.ndarray:
    """A rotation (3, 3) whose z column is ``direction``; x is as close to ``roll_hint`` (default world z) as possible."""
    z = np.asarray(direction, dtype=float)
    z = z / np.linalg.norm(z)
    hint = np.array([0.0, 0.0, 1.0]) if roll_hint is None else np.asarray(roll_hint, dtype=float)
    x = hint - (hint @ z) * z
    if np.linalg.norm(x) < 1e-6:
        x = np.array([1.0, 0.0, 0.0]) - z[0] * z
    x = x / np.linalg.norm(x)
    return np.stack([x, np.cross(z, x), z], axis=1)


@dataclass(frozen=True)
class ProposalContext:
    """What a proposer may use besides the observation.

    Attributes:
        object_model: the controller's a-priori object knowledge (the paper assumes it known).
        target: o*, the target joint value.
        task_direction: +1 to open, -1 to close.
        rng: the proposer's random generator for this episode.
        robot_q: (n,) the robot's current joint values, for proposers that check reachability; or None.
        tried: the poses already proposed in this task (oldest first), so a re-query after a
            failure can offer something else.
    """

    object_model: ObjectModel
    target: float
    task_direction: float
    rng: np.random.Generator = field(default_factory=np.random.default_rng)
    robot_q: np.ndarray | None = None
    tried: tuple[InteractionPose, ...] = ()
