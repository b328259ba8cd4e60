"""One episode's line of a result file, as a typed record.

A result file (:mod:`leaderboard.runner`) is a header line, then one ``{"episode": ...}`` line per finished
episode. The episode's fields are :class:`EpisodeOutcome`'s; its schema is the file's ``format``: every format so far
(1 to 3) writes the same episode fields, so the one reader takes them all.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar

OUTCOME_KEYS = ("success", "start", "target", "final", "interactions", "motions", "reached", "reason", "sim_s")
"""The per-episode fields that depend on the episode alone (wall time and errors aside)."""
REQUIRED_KEYS = ("id", "success", "wall_s", "error")
"""What every episode line holds, one that failed before it ran too."""


@dataclass(frozen=True)
class EpisodeOutcome:
    """One episode of a leaderboard run.

    Attributes:
        id: the suite's episode id.
        success: whether the task was done (the env's ``evaluate``).
        wall_s: wall-clock seconds the episode took (0 where its worker died).
        error: what went wrong where the episode raised or its worker died, else None.
        start, target, final: the object's joint value at the start, the task's target, and at the end (rad or m);
            None where the episode did not run.
        interactions, motions: the controller's interactions and motions (the paper's n. int. and n. mot.).
        reached: per interaction, whether its pose was reached.
        reason: why the episode ended ("target reached", "time out", ...).
        sim_s: simulated seconds.
    """

    SCHEMA: ClassVar[int] = 3
    """The result-file format this record is written in; :data:`READABLE_SCHEMAS` are read."""
    READABLE_SCHEMAS: ClassVar[tuple[int, ...]] = (1, 2, 3)

    id: str
    success: bool
    wall_s: float
    error: str | None = None
    start: float | None = None
    target: float | None = None
    final: float | None = None
    interactions: int | None = None
    motions: int | None = None
    reached: list[bool] | None = None
    reason: str | None = None
    sim_s: float | None = None

    @property
    def ran(self) -> bool:
        """Whether the episode ran to an end (it has an outcome, not only an error)."""
        return self.sim_s is not None

    @property
    def outcome(self) -> dict:
        """The fields that depend on the episode alone (:data:`OUTCOME_KEYS`) and the error, for comparing runs."""
        return {key: getattr(self, key) for key in (*OUTCOME_KEYS, "error")}

    def to_json(self) -> dict:
        """The episode line's fields, in the order result files have always held them."""
        if not self.ran:
            return dict(id=self.id, success=self.success, wall_s=self.wall_s, error=self.error)
        return dict(id=self.id, **{key: getattr(self, key) for key in OUTCOME_KEYS}, wall_s=self.wall_s,
                    error=self.error)

    @classmethod
    def from_json(cls, line: dict, schema: int = SCHEMA) -> EpisodeOutcome:
        """The episode of a line of a result file of format ``schema``.

        A ValueError names a missing or unknown field.
        """
        if schema not in cls.READABLE_SCHEMAS:
            raise ValueError(f"result file format {schema!r}; this version reads {list(cls.READABLE_SCHEMAS)}")
        missing = [key for key in REQUIRED_KEYS if key not in line]
        if missing:
            raise ValueError(f"episode {line.get('id')!r} lacks {missing}")
        unknown = sorted(set(line) - {*REQUIRED_KEYS, *OUTCOME_KEYS})
        if unknown:
            raise ValueError(f"episode {line.get('id')!r} has unknown fields {unknown}")
        return cls(**line)
