"""What a dataset's regenerated clouds are checked against on a CPU that rounds differently.

A record keeps its cloud's SHA-256 (float16 bytes): a cloud regenerated on the machine that collected it has
the same bytes. On another CPU the ray caster's inputs may round differently in their last bits, and one
float16 value in thousands may then round to its neighbour: the bytes differ, the cloud does not, for training.
So each shard also keeps, per episode, a :class:`CloudReference` (``reference/shard-K.npz``, committed
beside the records): the cloud's point count, its movable count, the mean of its points, and
:data:`REFERENCE_SAMPLES` of its points with their normals, evenly spaced through the cloud. A regenerated cloud
whose bytes differ is accepted when it matches its reference within :class:`CloudTolerance`; otherwise the error
says by how much it differs.

The clouds keep their pixels' order, so the points are matched one to one by their place in the cloud.
"""

from __future__ import annotations

import os
from dataclasses import dataclass
from pathlib import Path

import numpy as np

REFERENCE_FORMAT = 1
"""The schema version of a reference file; a file of another version is an error."""
REFERENCE_SAMPLES = 8
"""Points per cloud whose position and normal a reference keeps."""


@dataclass(frozen=True)
class CloudTolerance:
    """How far a regenerated cloud may lie from its reference.

    Attributes:
        steps: how many float16 steps a sampled point's coordinates and its normal's components may lie off, a
            step taken at the value's scale (the spacing of float16 values at the point's largest coordinate, and
            at 1 for a unit normal): one is a last-bit difference rounded the other way; a moved object is off by
            many.
        odd_samples: how many of the sampled points may lie further off: a ray along the edge between two faces
            hits one face on one path and the other on another, which turns its normal (measured: 1 of 8
            sampled normals in 1 of some thousand clouds, with OpenBLAS's and numpy's paths pinned); a moved
            object moves all of them.
        movable_share: how many points may be on the movable part in one cloud and not in the other, as a share of
            the points (at least one): a ray along the edge between the door and the frame hits the one on one
            path and the other on another (measured: 1 point of 5383 with OpenBLAS's and numpy's paths pinned).
            The pose drawn from the movable points is checked on its own.
        mean_m: how far the mean of all the points may move (m): with every point a float16 step off (2 mm at
            2 to 4 m), a few hundred of the 6000 would move it 0.1 mm.
    """

    steps: int = 1
    odd_samples: int = 1
    movable_share: float = 0.001
    mean_m: float = 1e-4


@dataclass(frozen=True)
class CloudReference:
    """One episode's cloud as its reference keeps it (the cloud as stored: ``xyz``, ``normal`` float16, ``movable``).

    Attributes:
        points: the cloud's point count; it must match exactly, as the drawn subsample depends on it.
        movable: its points on the movable part.
        mean: (3,) the mean of its points (float64 over the float16 values).
        xyz, normal: (REFERENCE_SAMPLES, 3) float16, the points at :func:`sample_indices`.
    """

    points: int
    movable: int
    mean: np.ndarray
    xyz: np.ndarray
    normal: np.ndarray

    @classmethod
    def of(cls, cloud: dict) -> CloudReference:
        """The reference of a stored cloud (``xyz`` and ``normal`` float16 (N, 3), ``movable`` (N,) bool)."""
        xyz, normal = np.asarray(cloud["xyz"], np.float16), np.asarray(cloud["normal"], np.float16)
        index = sample_indices(len(xyz))
        return cls(len(xyz), int(np.count_nonzero(cloud["movable"])), xyz.astype(np.float64).mean(axis=0),
                   xyz[index], normal[index])

    def differences(self, cloud: dict, tolerance: CloudTolerance = CloudTolerance()) -> list[str]:
        """How a stored cloud differs from this reference beyond ``tolerance``: one phrase each, none if within."""
        xyz, normal = np.asarray(cloud["xyz"], np.float16), np.asarray(cloud["normal"], np.float16)
        if len(xyz) != self.points:
            return [f"{len(xyz)} points, the reference {self.points}"]
        found = []
        movable = int(np.count_nonzero(cloud["movable"]))
        if abs(movable - self.movable) > max(1, tolerance.movable_share * self.points):
            found.append(f"{movable} points on the movable part, the reference {self.movable} (tolerance "
                         f"{tolerance.movable_share:.1%} of the points)")
        shift = float(np.linalg.norm(xyz.astype(np.float64).mean(axis=0) - self.mean))
        if shift > tolerance.mean_m:
            found.append(f"the points' mean {shift * 1e3:.3f} mm off (tolerance {tolerance.mean_m * 1e3:g} mm)")
        index = sample_indices(len(xyz))
        # a float16 step at each value's scale: a point's largest coordinate, a unit normal's 1
        step = np.spacing(np.abs(self.xyz).max(axis=1, keepdims=True)).astype(np.float64)
        point_off = (np.abs(xyz[index].astype(np.float64) - self.xyz) / step).max(axis=1)
        normal_off = (np.abs(normal[index].astype(np.float64) - self.normal) / np.spacing(np.float16(1))).max(axis=1)
        odd = (point_off > tolerance.steps) | (normal_off > tolerance.steps)
        if np.count_nonzero(odd) > tolerance.odd_samples:
            found.append(f"{np.count_nonzero(odd)} of {len(index)} sampled points off (up to {point_off.max():.0f} "
                         f"float16 steps in position, {normal_off.max():.0f} in the normal; tolerance "
                         f"{tolerance.steps} step, {tolerance.odd_samples} point further)")
        return found


def sample_indices(points: int) -> np.ndarray:
    """The :data:`REFERENCE_SAMPLES` indices, evenly spaced from first to last, of a cloud of ``points`` points."""
    return np.unique(np.linspace(0, points - 1, REFERENCE_SAMPLES).round().astype(np.int64)) if points else \
        np.zeros(0, np.int64)


def save_references(path: Path, episodes: list[int], references: list[CloudReference]) -> None:
    """Write a shard's references (episode i has ``references[i]``), atomically."""
    path.parent.mkdir(parents=True, exist_ok=True)
    width = REFERENCE_SAMPLES

    def padded(array: np.ndarray) -> np.ndarray:  # a cloud of fewer points has fewer samples
        return np.concatenate([array, np.full((width - len(array), 3), np.nan, np.float16)])

    arrays = dict(format=np.int64(REFERENCE_FORMAT), episodes=np.asarray(episodes, np.int64),
                  points=np.array([r.points for r in references], np.int64),
                  movable=np.array([r.movable for r in references], np.int64),
                  mean=np.stack([r.mean for r in references]),
                  xyz=np.stack([padded(r.xyz) for r in references]),
                  normal=np.stack([padded(r.normal) for r in references]))
    scratch = path.with_name(path.name + ".tmp.npz")
    np.savez_compressed(scratch, **arrays)
    os.replace(scratch, path)


def load_references(path: Path) -> dict[int, CloudReference]:
    """A shard's references by episode; none where the file is missing."""
    if not path.exists():
        return {}
    with np.load(path) as arrays:
        if int(arrays["format"]) != REFERENCE_FORMAT:
            raise ValueError(f"{path}: reference format {int(arrays['format'])}, this version reads "
                             f"{REFERENCE_FORMAT}")
        found = {}
        for k, episode in enumerate(arrays["episodes"].tolist()):
            count = len(sample_indices(int(arrays["points"][k])))
            found[episode] = CloudReference(int(arrays["points"][k]), int(arrays["movable"][k]), arrays["mean"][k],
                                            arrays["xyz"][k][:count], arrays["normal"][k][:count])
    return found
