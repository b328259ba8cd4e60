"""``EpisodeRecord``: one collected episode as its dataset keeps it, a line of ``records/shard-K.jsonl``.

The episode's cloud is not in it (the cloud is regenerated from the seeds, :mod:`baselines.affordance.collect`);
its size and SHA-256 are. A line holds the fields in the order below; a field written only since some version
(``wall_s``, ``precheck``, ``moved_deg``, ``reach_moved_deg``, ``sample_success``), or only by one kind of
collection (a trajectory's ``waypoints``, ``guided``, ``achieved``; a pose's ``precheck`` and motions), is left out
where it is None. Float32 values are written as the Python floats that convert back to them exactly, so a record
read and written again gives the same line, byte for byte (``tests/test_episode_record.py`` checks every committed
line; the first collections' lines held ``reward`` and ``reached`` after ``rotation``, and ``wall_s`` and
``precheck`` before the motions: they read the same, and are written in this order).
"""

from __future__ import annotations

import dataclasses
import json
from dataclasses import dataclass
from typing import ClassVar

import numpy as np

ARRAY_TYPES = dict(point=np.int32, rotation=np.float32, reward=np.int8, reached=np.bool_, task=np.float32,
                   start_object=np.float32, target=np.float32, start_robot=np.float32, episode=np.int64,
                   seed=np.int64, wall_s=np.float32, moved_deg=np.float32, reach_moved_deg=np.float32,
                   sample_success=np.bool_, waypoints=np.float32, guided=np.bool_, achieved=np.float32)
"""The dtype of each field as :meth:`EpisodeRecord.arrays` (and the training sets stacked from it) give it."""


@dataclass(frozen=True, kw_only=True)
class PoseOutcome:
    """How trying one pose ended (``collect.try_pose``): the reward, and the part's motion toward the target.

    Attributes:
        reward: 1 for a success by the collection's reward rule, else 0.
        reached: whether the controller reached the pose.
        moved_deg, reach_moved_deg: the part's motion toward the target over the episode and over the reach alone,
            in degrees (prismatic: the same share of the range), float32.
        sample_success: the env's sample-protocol success.
    """

    reward: int
    reached: bool
    moved_deg: float
    reach_moved_deg: float
    sample_success: bool

    @classmethod
    def refused(cls) -> PoseOutcome:
        """The outcome of a pose the feasibility check refused: a failure, nothing moved."""
        return cls(reward=0, reached=False, moved_deg=0.0, reach_moved_deg=0.0, sample_success=False)


@dataclass(frozen=True, kw_only=True)
class TrajectoryOutcome:
    """How following one sampled trajectory ended (VAT-Mart's data).

    Attributes:
        waypoints: (K, 6) the trajectory's offsets, float32.
        guided: whether the offsets were guided by the joint's motion.
        achieved: the part's motion over the joint's range, float32.
        reward: VAT-Mart's success against the episode's task.
        reached: every waypoint reached within its time.
    """

    waypoints: np.ndarray
    guided: bool
    achieved: float
    reward: int
    reached: bool


@dataclass(frozen=True, kw_only=True)
class EpisodeRecord:
    """One collected episode without its cloud.

    Attributes:
        point: index of the drawn pose's point in the cloud.
        rotation: (3, 3) the pose's rotation (finger axis as z), float32.
        task: the task, (target - start) over the joint's range, float32.
        start_object, target: the object's joint value at the start and the target, float32.
        start_robot: (n,) the robot's joint values at the start, float32.
        episode, seed: the episode's index in its collection and its env seed.
        params: the object's parameters, with its ``category`` and ``per_degree`` (one degree in the joint's unit).
        waypoints, guided, achieved: a trajectory's (:class:`TrajectoryOutcome`); None for a pose.
        reward, reached: the label, and whether the pose (or every waypoint) was reached.
        moved_deg, reach_moved_deg, sample_success: a pose's (:class:`PoseOutcome`); None for a trajectory or an
            old record.
        wall_s: the episode's wall time (s); None in old records.
        precheck: why the feasibility check refused the pose, "" where it passed or none ran; None for a trajectory
            or an old record.
        cloud_points, cloud_sha256: the cloud's size and the SHA-256 of its stored bytes (``collect.cloud_checksum``).
    """

    SCHEMA: ClassVar[int] = 1
    """The layout of every record line written so far (finished shards name it in the manifest)."""

    point: int
    rotation: np.ndarray
    task: float
    start_object: float
    target: float
    start_robot: np.ndarray
    episode: int
    seed: int
    params: dict
    waypoints: np.ndarray | None = None
    guided: bool | None = None
    achieved: float | None = None
    reward: int
    reached: bool
    moved_deg: float | None = None
    reach_moved_deg: float | None = None
    sample_success: bool | None = None
    wall_s: float | None = None
    precheck: str | None = None
    cloud_points: int
    cloud_sha256: str

    @classmethod
    def of(cls, outcome: PoseOutcome | TrajectoryOutcome, **fields) -> EpisodeRecord:
        """A record of ``outcome`` and the episode's other ``fields``, float32 values rounded as the line keeps them."""
        merged = {**dataclasses.asdict(outcome), **fields}
        line = {field.name: _json_value(merged[field.name]) for field in dataclasses.fields(cls)
                if merged.get(field.name) is not None}
        return cls.from_json(json.loads(json.dumps(line, default=float)))  # NumPy numbers in params as floats

    def to_json(self) -> dict:
        """The record line: its fields in order, those that are None left out."""
        return {field.name: _json_value(getattr(self, field.name)) for field in dataclasses.fields(self)
                if getattr(self, field.name) is not None}

    @classmethod
    def from_json(cls, line: dict, schema: int = SCHEMA) -> EpisodeRecord:
        """The record of a line of layout ``schema``; a ValueError names a missing or unknown field."""
        if schema != cls.SCHEMA:
            raise ValueError(f"a record of schema {schema!r}; this version reads {cls.SCHEMA}")
        names = {field.name for field in dataclasses.fields(cls)}
        unknown = sorted(set(line) - names)
        if unknown:
            raise ValueError(f"a record line with unknown fields {unknown}")
        values = dict(line)
        for name in ("rotation", "start_robot", "waypoints"):
            if name in values:
                values[name] = np.asarray(values[name], dtype=np.float32)
        try:
            return cls(**values)
        except TypeError as error:
            raise ValueError(f"a record line without a field it needs: {error}") from None

    def arrays(self) -> dict[str, np.ndarray]:
        """The record's values as arrays of :data:`ARRAY_TYPES`, what a training set stacks.

        ``params`` is given as its JSON text, ``precheck`` as "" where it is None.
        """
        out = {name: np.asarray(getattr(self, name), dtype=dtype) for name, dtype in ARRAY_TYPES.items()
               if getattr(self, name) is not None}
        out["params"] = np.array(json.dumps(self.params, default=float))
        out["precheck"] = np.array("" if self.precheck is None else self.precheck)
        return out


def _json_value(value):
    """A field's JSON value: arrays and NumPy scalars as lists and Python numbers (float32 exactly), else as is."""
    if isinstance(value, np.ndarray | np.generic):
        return value.tolist()
    return value
