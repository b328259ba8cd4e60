"""VAT-Mart's interaction trajectories: a start pose and waypoints offset from it, sampled and executed.

A trajectory (Wu et al., ICLR 2022) starts with the finger at the contact point in
a start orientation and then moves it through K waypoints. Each waypoint is an
offset from the start pose: a translation (3, world frame, m) and a rotation vector
(3, world frame, rad) applied to the start orientation. This suite uses K = 4.

Training trajectories are sampled around the contact point. Most follow the
object's known articulation toward a task, with noise: for a door, the contact
point carried about the hinge and the finger turned with it; for a drawer, moved
along the slide. The rest are uniform within ``TrajectorySampling.uniform_translation``
and ``uniform_rotation``.

Shapes: K waypoints; a trajectory's offsets are (K, 6).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial.transform import Rotation

from agent_aware_envs.objects.geometry import rotation_about

WAYPOINTS = 4
"""K, the waypoints of a trajectory after its start pose."""


@dataclass(frozen=True)
class TrajectorySampling:
    """How training trajectories are drawn around a contact point.

    Attributes:
        guided_share: the share that follow the articulation toward a task (the rest are uniform).
        task_scale: a guided trajectory aims at the episode's task times a factor drawn in this range, so the
            data holds motions of many sizes.
        translation_noise: standard deviation (m) of the noise added to each guided waypoint's translation.
        rotation_noise: standard deviation (rad) of the noise added to each guided waypoint's rotation vector.
        uniform_translation: half-range (m) of each translation component of a uniform waypoint.
        uniform_rotation: half-range (rad) of each rotation-vector component of a uniform waypoint.
    """

    guided_share: float = 0.7
    task_scale: tuple[float, float] = (0.5, 1.5)
    translation_noise: float = 0.02
    rotation_noise: float = math.radians(5.0)
    uniform_translation: float = 0.4
    uniform_rotation: float = math.radians(30.0)


def guided_offsets(model, point: np.ndarray, task: float, rng: np.random.Generator,
                   sampling: TrajectorySampling) -> np.ndarray:
    """Offsets (K, 6) that carry ``point`` (3,) along the part's motion by ``task`` (joint units, signed), with noise.

    ``model`` is the world-frame :class:`~agent_aware_envs.objects.model.ObjectModel`; waypoint k is the motion's
    k / K-th part.
    """
    offsets = np.zeros((WAYPOINTS, 6))
    for k in range(1, WAYPOINTS + 1):
        change = task * k / WAYPOINTS
        if model.joint_type == "revolute":
            turn = rotation_about(model.axis, change)
            offsets[k - 1, :3] = turn @ (point - model.origin) + model.origin - point
            offsets[k - 1, 3:] = model.axis * change
        else:
            offsets[k - 1, :3] = model.axis * change
    offsets[:, :3] += rng.normal(0.0, sampling.translation_noise, (WAYPOINTS, 3))
    offsets[:, 3:] += rng.normal(0.0, sampling.rotation_noise, (WAYPOINTS, 3))
    return offsets


def sample_offsets(model, point: np.ndarray, task: float, rng: np.random.Generator,
                   sampling: TrajectorySampling | None = None) -> tuple[np.ndarray, bool]:
    """A training trajectory's offsets (K, 6) at ``point`` for the episode's ``task``, and whether it is guided."""
    sampling = sampling or TrajectorySampling()
    if rng.uniform() < sampling.guided_share:
        return guided_offsets(model, point, task * rng.uniform(*sampling.task_scale), rng, sampling), True
    offsets = np.concatenate([rng.uniform(-sampling.uniform_translation, sampling.uniform_translation, (WAYPOINTS, 3)),
                              rng.uniform(-sampling.uniform_rotation, sampling.uniform_rotation, (WAYPOINTS, 3))], 1)
    return offsets, False


def waypoint_poses(point: np.ndarray, rotation: np.ndarray, offsets: np.ndarray) -> np.ndarray:
    """World finger poses (K, 4, 4) of a trajectory.

    Start at ``point`` (3,) with ``rotation`` (3, 3), ``offsets`` (K, 6).
    """
    poses = np.tile(np.eye(4), (len(offsets), 1, 1))
    poses[:, :3, :3] = Rotation.from_rotvec(offsets[:, 3:]).as_matrix() @ rotation
    poses[:, :3, 3] = point + offsets[:, :3]
    return poses
