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
from baselines.affordance.dataset import PoseDataset, object_key
from baselines.affordance.network import normalize_cloud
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

    Args:
        directories: trajectory datasets (their records' checksums are verified; missing clouds are regenerated).
        points, objects, balance, seed, episodes: as :class:`~baselines.affordance.dataset.PoseDataset`; a pair's
            label stands in for the reward when balancing.
    """

    def __init__(self, directories, points: int = 4096, objects: set[str] | None = None,
                 balance: str | None = "dropping", seed: int = 0, episodes: int | None = None):
        self.provenance = {}
        loaded = []
        for directory in map(Path, directories):
            collection = Collection.open(directory)
            if collection.config.interaction != "trajectory":
                raise ValueError(f"{directory} holds {collection.config.interaction} episodes, not trajectories "
                                 "(aae collect --interaction trajectory)")
            collection.verify()
            manifest = collection._manifest()
            taken, shards = 0, {}
            for shard in collection.finished_shards():
                if episodes is not None and taken >= episodes:
                    break
                arrays = collection.shard_arrays(shard)
                shards[collection.records_path(shard).name] = manifest[collection.records_path(shard).name]["sha256"]
                for i in range(len(arrays["episode"])):
                    if episodes is not None and taken >= episodes:
                        break
                    start, end = arrays["offsets"][i], arrays["offsets"][i + 1]
                    episode = dict(xyz=arrays["xyz"][start:end], point=int(arrays["point"][i]),
                                   rotation=arrays["rotation"][i], waypoints=arrays["waypoints"][i],
                                   object=object_key(str(arrays["params"][i])))
                    loaded += _pairs(episode, float(arrays["achieved"][i]), float(arrays["task"][i]),
                                     np.random.default_rng([int(arrays["seed"][i]), 5]))
                    taken += 1
            self.provenance[str(directory)] = dict(shards=shards, episodes=taken)
        self._loaded = loaded
        self._select(points, objects, balance, seed)

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        record = self.records[index]
        xyz = record["xyz"].astype(np.float32)
        rng = np.random.default_rng(self.seed + index)
        others = np.delete(np.arange(len(xyz)), record["point"])
        chosen = rng.choice(others, size=self.points - 1, replace=len(others) < self.points - 1)
        cloud, _, scale = normalize_cloud(torch.from_numpy(xyz[np.concatenate([[record["point"]], chosen])])[None])
        return dict(xyz=cloud[0], trajectory=torch.from_numpy(trajectory_vector(
            record["rotation"], record["waypoints"], float(scale[0]))),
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


def _pairs(episode: dict, achieved: float, task: float, rng: np.random.Generator) -> list[dict]:
    """An episode's labelled (trajectory, task) pairs (see the module docstring)."""
    if abs(achieved) >= MIN_MOTION:
        return [dict(episode, task=achieved, reward=1.0), dict(episode, task=shifted_task(achieved, rng), reward=0.0)]
    return [dict(episode, task=task, reward=0.0)]


def to_trajectory_batch(samples: dict) -> TrajectoryBatch:
    """A collated batch of :class:`TrajectoryDataset` samples (or with their structure) as a :class:`TrajectoryBatch`."""
    return TrajectoryBatch(xyz=samples["xyz"], trajectory=samples["trajectory"], task=samples["task"],
                           label=samples["reward"], structure=samples.get("structure"))
