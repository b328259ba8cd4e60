"""Trajectory collections (``aae collect --interaction trajectory``) as training pairs for the VAT-Mart networks.

Each episode tried one trajectory from one contact point and recorded the motion it achieved, ``a`` (signed, over the
joint's range). As in VAT-Mart, the pairs are labelled in hindsight:

* a trajectory that moved the part by ``MIN_MOTION`` or more is a positive for the task ``a``, and a negative for a
  task drawn away from ``a`` (outside VAT-Mart's 15%): its task-shifted copy;
* any other trajectory is a negative for the episode's own task.

A sample is the object cloud resampled to ``points`` with the contact point first, normalized into the unit sphere,
the trajectory vector (:data:`~baselines.vatmart.network.TRAJECTORY_SIZE` entries: the start orientation's first two
columns, then each waypoint's translation in the normalized cloud's units and its rotation vector), the task and the
label.
"""

from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from baselines.affordance.collect import VATMART_TOLERANCE, Collection
from baselines.affordance.dataset import PoseDataset
from baselines.vatmart.network import TrajectoryBatch

MIN_MOTION = 10.0 / 90.0
"""The smallest achieved motion (over the joint's range) that makes a trajectory a positive: VAT-Mart's smallest task,
10 deg of a 90 deg door."""


def shifted_task(achieved: float, rng: np.random.Generator) -> float:
    """A task in [-1, -MIN_MOTION] or [MIN_MOTION, 1] that ``achieved`` misses by more than VAT-Mart's 15%."""
    while True:
        task = rng.uniform(MIN_MOTION, 1.0) * rng.choice([-1.0, 1.0])
        if abs(achieved - task) > VATMART_TOLERANCE * abs(task):
            return float(task)


class TrajectoryDataset(PoseDataset):
    """Hindsight-labelled pairs from trajectory collections (see the module docstring).

    Its arguments are :class:`~baselines.affordance.dataset.PoseDataset`'s, with trajectory datasets; a pair's label
    stands in for the reward when balancing.
    """

    def _check(self, directory: Path, collection: Collection) -> None:
        if self.label != "reward":
            raise ValueError(f"VAT-Mart's pairs are labelled by the motion they achieved, not by label={self.label!r}")
        if collection.config.interaction != "trajectory":
            raise ValueError(f"{directory} holds {collection.config.interaction} episodes, not trajectories "
                             "(aae collect --interaction trajectory)")

    def _samples(self, episode: dict, record: dict) -> list[dict]:
        """An episode's labelled (trajectory, task) pairs (see the module docstring)."""
        episode = dict(episode, rotation=record["rotation"], waypoints=record["waypoints"])
        achieved = float(record["achieved"])
        if abs(achieved) >= MIN_MOTION:
            rng = np.random.default_rng([int(record["seed"]), 5])
            return [dict(episode, task=achieved, reward=1.0),
                    dict(episode, task=shifted_task(achieved, rng), reward=0.0)]
        return [dict(episode, task=float(record["task"]), reward=0.0)]

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        record = self.records[index]
        cloud, scale = self.resampled_cloud(index)
        return dict(xyz=cloud, trajectory=torch.from_numpy(trajectory_vector(record["rotation"], record["waypoints"],
                                                                             scale)),
                    task=torch.tensor(record["task"], dtype=torch.float32),
                    reward=torch.tensor(record["reward"], dtype=torch.float32))


def trajectory_vector(rotation: np.ndarray, offsets: np.ndarray, scale: float) -> np.ndarray:
    """The network's trajectory vector (D,) float32.

    It holds ``rotation`` (3, 3)'s first two columns, then ``offsets`` (K, 6) with each translation divided by the
    cloud's normalizing ``scale``.
    """
    offsets = np.asarray(offsets, dtype=np.float64).copy()
    offsets[:, :3] /= scale
    return np.concatenate([rotation[:, 0], rotation[:, 1], offsets.reshape(-1)]).astype(np.float32)


def to_trajectory_batch(samples: dict) -> TrajectoryBatch:
    """A collated batch of :class:`TrajectoryDataset` samples as a :class:`TrajectoryBatch`.

    The samples may be with their structure.
    """
    return TrajectoryBatch(xyz=samples["xyz"], trajectory=samples["trajectory"], task=samples["task"],
                           label=samples["reward"], structure=samples.get("structure"))
