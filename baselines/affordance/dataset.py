"""Collected episodes (:mod:`~baselines.affordance.collect` datasets) as training samples for the pose module.

Each sample is one interaction: its object cloud resampled to ``points`` points (the
interaction point first; the same draw every time the sample is read), centred and
scaled into the unit sphere; the finger
orientation as a unit quaternion (w, x, y, z); the task; the reward. Objects are
told apart by their generator parameters, so a validation split never shares an
object with training.
"""

from __future__ import annotations

import copy
import hashlib
import json
from pathlib import Path

import numpy as np
import torch

from baselines.affordance.collect import Collection
from baselines.affordance.config import BALANCING
from baselines.affordance.network import Batch, normalize_cloud


def rotation_to_quaternion(rotation: np.ndarray) -> np.ndarray:
    """Unit quaternions (..., 4) (w, x, y, z; w >= 0) of rotation matrices (..., 3, 3)."""
    r = np.asarray(rotation, dtype=np.float64)
    w = np.sqrt(np.clip(1.0 + r[..., 0, 0] + r[..., 1, 1] + r[..., 2, 2], 0.0, None)) / 2
    x = np.sqrt(np.clip(1.0 + r[..., 0, 0] - r[..., 1, 1] - r[..., 2, 2], 0.0, None)) / 2
    y = np.sqrt(np.clip(1.0 - r[..., 0, 0] + r[..., 1, 1] - r[..., 2, 2], 0.0, None)) / 2
    z = np.sqrt(np.clip(1.0 - r[..., 0, 0] - r[..., 1, 1] + r[..., 2, 2], 0.0, None)) / 2
    x = np.copysign(x, r[..., 2, 1] - r[..., 1, 2])
    y = np.copysign(y, r[..., 0, 2] - r[..., 2, 0])
    z = np.copysign(z, r[..., 1, 0] - r[..., 0, 1])
    q = np.stack([w, x, y, z], axis=-1)
    return q / np.linalg.norm(q, axis=-1, keepdims=True)


def object_key(params: str) -> str:
    """An object's identity from its recorded parameters (the variant, not the episode nor its joint physics)."""
    fields = {k: v for k, v in json.loads(params).items() if k not in ("per_degree", "joint_physics")}
    return hashlib.sha256(json.dumps(fields, sort_keys=True).encode()).hexdigest()[:16]


def _draw(size: int, count: int, balance: str, rng: np.random.Generator) -> np.ndarray:
    """``count`` indices into a class of ``size`` episodes.

    They are distinct ones when dropping; when repeating, every episode once, then a seeded order of them again
    until the count is reached.
    """
    if balance == "dropping":
        return rng.choice(size, count, replace=False)
    return np.concatenate([rng.permutation(size) for _ in range(-(-count // size))])[:count]


class PoseDataset(torch.utils.data.Dataset):
    """Samples from collection directories.

    Args:
        directories: ``aae collect`` datasets (their records' checksums are verified; clouds missing from the
            cache are regenerated from the seeds and checked).
        points: cloud size per sample.
        objects: keep only the objects whose keys (:func:`object_key`) are in this set; None keeps all.
        balance: how successes and failures are made equal (a key of :data:`BALANCING`), or None to keep the
            episodes as collected.
        seed: for balancing and for the clouds' resampling (sample i draws with ``seed + i``, so a repeated
            episode is a new draw of its cloud).
        episodes: read only the first this many episodes of each dataset (None: all of its finished shards), or a
            dict of that number per dataset (keyed by the directory as given).
        label: the samples' label (a key of :data:`~baselines.affordance.config.LABELS`).

    Attributes:
        provenance: per dataset, the records' SHA-256 of each shard read (``shards``) and the ``episodes`` read.
    """

    def __init__(self, directories, points: int = 4096, objects: set[str] | None = None,
                 balance: str | None = "dropping", seed: int = 0, episodes: int | dict[str, int] | None = None,
                 label: str = "reward"):
        self.provenance, self.label = {}, label
        loaded = []
        for directory in map(Path, directories):
            limit = episodes.get(str(directory)) if isinstance(episodes, dict) else episodes
            collection = Collection.open(directory)
            self._check(directory, collection)
            collection.verify()
            manifest = collection._manifest()
            taken = 0
            shards = {}
            for shard in collection.finished_shards():
                if limit is not None and taken >= limit:
                    break
                arrays = collection.shard_arrays(shard)
                shards[collection.records_path(shard).name] = manifest[collection.records_path(shard).name]["sha256"]
                for i in range(len(arrays["episode"])):
                    if limit is not None and taken >= limit:
                        break
                    start, end = arrays["offsets"][i], arrays["offsets"][i + 1]
                    episode = dict(xyz=arrays["xyz"][start:end], point=int(arrays["point"][i]),
                                   object=object_key(str(arrays["params"][i])))
                    loaded += self._samples(episode, {key: value[i] for key, value in arrays.items()
                                                      if key not in ("xyz", "normal", "movable", "offsets")})
                    taken += 1
            self.provenance[str(directory)] = dict(shards=shards, episodes=taken)
        self._loaded = loaded
        self._select(points, objects, balance, seed)

    def _check(self, directory: Path, collection: Collection) -> None:
        """Refuse a dataset these samples cannot come from."""
        if collection.config.interaction != "pose":
            raise ValueError(f"{directory} holds {collection.config.interaction} episodes, not poses")

    def _samples(self, episode: dict, record: dict) -> list[dict]:
        """The samples of one episode: its cloud, point and object (``episode``) with its record's entries."""
        if self.label == "reached_success" and "sample_success" not in record:
            raise ValueError("these records were written before the sample success was kept: label='reward' only")
        reward = record["reward"] if self.label == "reward" else record["reached"] and record["sample_success"]
        return [dict(episode, quaternion=rotation_to_quaternion(record["rotation"]), task=float(record["task"]),
                     reward=float(reward))]

    def subset(self, objects: set[str] | None, balance: str | None, seed: int, cap: int = 0) -> PoseDataset:
        """The same loaded episodes, selected anew (no file is read again).

        ``cap``: at most this many, balanced ones only (half of each class), 0 for no cap.
        """
        other = copy.copy(self)
        other._select(self.points, objects, balance, seed, cap)
        return other

    def _select(self, points: int, objects: set[str] | None, balance: str | None, seed: int, cap: int = 0) -> None:
        if balance is not None and balance not in BALANCING:
            raise ValueError(f"balance is one of {sorted(BALANCING)} or None, not {balance!r}")
        if cap and balance is None:
            raise ValueError("a cap on the samples takes half of each class: it needs a balance")
        self.points, self.seed = points, seed
        records = [r for r in self._loaded if objects is None or r["object"] in objects]
        if balance is not None:
            rng = np.random.default_rng(seed)
            groups = ([r for r in records if r["reward"] > 0.5], [r for r in records if r["reward"] <= 0.5])
            records = []
            if all(groups):  # with one class missing there is nothing to balance against (training says so)
                count = (min if balance == "dropping" else max)(map(len, groups))
                for group in groups:
                    kept = [group[i] for i in sorted(_draw(len(group), count, balance, rng))]
                    if cap and count > cap // 2:  # a seeded half of the cap from each balanced class
                        kept = [kept[i] for i in sorted(rng.choice(count, cap // 2, replace=False))]
                    records += kept
        self.records = records

    @property
    def objects(self) -> list[str]:
        """The objects of the selected episodes, sorted, each once."""
        return sorted({r["object"] for r in self.records})

    def __len__(self) -> int:
        return len(self.records)

    def resampled_cloud(self, index: int) -> tuple[torch.Tensor, float]:
        """Sample ``index``'s cloud (points, 3), its point first, normalized, and the normalizing scale.

        The other points are drawn with ``seed + index``, so a sample reads the same at every epoch.
        """
        record = self.records[index]
        xyz = record["xyz"].astype(np.float32)
        rng = np.random.default_rng(self.seed + index)
        others = np.delete(np.arange(len(xyz)), record["point"])
        chosen = rng.choice(others, size=self.points - 1, replace=len(others) < self.points - 1)
        cloud, _, scale = normalize_cloud(torch.from_numpy(xyz[np.concatenate([[record["point"]], chosen])])[None])
        return cloud[0], float(scale[0])

    def __getitem__(self, index: int) -> dict[str, torch.Tensor]:
        record = self.records[index]
        cloud, _ = self.resampled_cloud(index)
        return dict(xyz=cloud, quaternion=torch.tensor(record["quaternion"], dtype=torch.float32),
                    task=torch.tensor(record["task"], dtype=torch.float32),
                    reward=torch.tensor(record["reward"], dtype=torch.float32))


class WithStructure(torch.utils.data.Dataset):
    """A dataset's samples with the encoder's structure of each cloud at its point 0.

    The structure (:meth:`~baselines.affordance.pointnet2.PointNet2.structure`) is computed on first read and kept: a
    sample's cloud is the same at every read, so its sampling and grouping are too.
    """

    def __init__(self, samples: torch.utils.data.Dataset, encoder):
        self.samples, self.encoder, self.kept = samples, encoder, {}

    def __len__(self) -> int:
        return len(self.samples)

    def __getitem__(self, index: int) -> dict:
        if index not in self.kept:
            sample = self.samples[index]
            with torch.no_grad():
                structure = self.encoder.structure(sample["xyz"][None], at=torch.zeros(1, 1, dtype=torch.long))
            # indices kept as int32: half the memory; the encoder widens them
            self.kept[index] = {**sample, "structure": {
                key: value[0] if value.is_floating_point() else value[0].to(torch.int32)
                for key, value in structure.items()}}
        return self.kept[index]


def to_batch(samples: dict) -> Batch:
    """A collated batch of :class:`PoseDataset` (or :class:`WithStructure`) samples as the network's :class:`Batch`.

    The batch's poses are at point 0 of each cloud.
    """
    xyz = samples["xyz"]
    return Batch(xyz=xyz, point=torch.zeros(len(xyz), dtype=torch.long), quaternion=samples["quaternion"],
                 task=samples["task"], reward=samples["reward"], structure=samples.get("structure"))


def split_objects(objects: list[str], validation: float, seed: int = 0) -> tuple[set[str], set[str]]:
    """(training, validation) object keys: a seeded ``validation`` share of the objects (at least one) held out."""
    rng = np.random.default_rng(seed)
    order = list(rng.permutation(sorted(objects)))
    held = max(1, int(round(validation * len(order)))) if len(order) > 1 else 0
    return set(order[held:]), set(order[:held])
