"""Evaluation protocols of the paper: how start and target are drawn and what counts as success.

Angles are given for revolute joints; a prismatic joint uses the same fraction of
its range (5 degrees of a 90 degree range = 1/18 of the drawer's travel).

* ``sample`` (Table I): half the episodes start at rest (closed for open, fully
  open for close), half at a random intermediate value; the target lies in the
  task direction at least 20 degrees away. Success: the object moved at least
  5 degrees toward the target. 40 s to reach + 30 s to interact.
* ``full`` (Tables II, IV): open 0 -> 90 degrees, close 90 -> 0. Success:
  final error at most 5 degrees. 40 s + 300 s.
* ``vatmart`` (Table III): task distance in [10, 70] degrees (revolute) or
  [0.1, 0.7] of the range (prismatic), start drawn so that start and target fit
  the range. Success: error within 15% of the task distance. 40 s + 300 s.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import torch

TASKS = ("open", "close")
"""The two tasks: ``open`` moves the part toward its open limit, ``close`` toward its closed one."""
MOVED_THRESHOLD_DEG = 5.0
"""An interaction "moved" the object when it came this much closer to the target (paper: 5 degrees)."""


def per_degree(joint_type: str, joint_range: float) -> float:
    """Joint units that stand for one degree: 1 deg in rad (revolute), 1/90 of the range (prismatic)."""
    return math.radians(1.0) if joint_type == "revolute" else joint_range / 90.0


@dataclass(frozen=True)
class Protocol:
    """One evaluation protocol.

    Attributes:
        name: protocol id.
        reach_time_s: time given to reach the interaction pose (s).
        interact_time_s: time given to interact (s).
    """

    name: str
    reach_time_s: float
    interact_time_s: float

    @property
    def time_limit_s(self) -> float:
        """Reach time plus interaction time (s)."""
        return self.reach_time_s + self.interact_time_s

    def sample_task(self, rng: np.random.Generator, task: str, joint_type: str, limits) -> tuple[float, float]:
        """Draw (start, target) joint values for ``task`` on a joint with ``limits`` (closed, open)."""
        lo, hi = limits
        span = hi - lo
        sign = 1.0 if task == "open" else -1.0
        rest, end = (lo, hi) if task == "open" else (hi, lo)
        if self.name == "full":
            return rest, end
        unit = per_degree(joint_type, span)
        if self.name == "sample":
            min_delta = 20.0 * unit
            if rng.uniform() < 0.5:
                start = rest
            else:
                # an intermediate start that still leaves room for the minimum task distance
                start = rest + sign * rng.uniform(0.0, span - min_delta)
            target = start + sign * rng.uniform(min_delta, abs(end - start))
            return float(start), float(target)
        # [10, 70] deg, or [0.1, 0.7] of a prismatic range (= 9 to 63 "degrees" of it)
        low, high = (10.0, 70.0) if joint_type == "revolute" else (0.1 * 90.0, 0.7 * 90.0)
        delta = rng.uniform(low, high) * unit
        start = rest + sign * rng.uniform(0.0, span - delta)
        return float(start), float(start + sign * delta)

    def success(self, start: torch.Tensor, target: torch.Tensor, current: torch.Tensor,
                unit: torch.Tensor) -> torch.Tensor:
        """Success flags (num_envs,) for joint values (num_envs,); ``unit`` (num_envs,) from :func:`per_degree`.

        Torch tensors or NumPy arrays alike (operators only).
        """
        error = abs(current - target)
        if self.name == "sample":
            return moved_toward_target(start, target, current, unit)
        if self.name == "full":
            return error <= MOVED_THRESHOLD_DEG * unit
        return error <= 0.15 * abs(target - start)

    def target_tolerance(self, start: float, target: float, unit: float) -> float:
        """The error |o - o*| (joint units) within which the task is done: where a controller may stop.

        ``full``: 5 degrees; ``vatmart``: 15% of the task distance, as :meth:`success` judges it.
        ``sample``: 5 degrees too, though its success (5 degrees moved) comes on the way there.
        """
        if self.name == "vatmart":
            return 0.15 * abs(target - start)
        return MOVED_THRESHOLD_DEG * unit


def moved_toward_target(start, target, current, unit) -> torch.Tensor:
    """True where the object came at least 5 degrees (or the prismatic equivalent) closer to the target.

    Torch tensors or NumPy arrays alike (operators only).
    """
    gained = abs(start - target) - abs(current - target)
    return gained >= MOVED_THRESHOLD_DEG * unit


PROTOCOLS = {
    "sample": Protocol("sample", reach_time_s=40.0, interact_time_s=30.0),
    "full": Protocol("full", reach_time_s=40.0, interact_time_s=300.0),
    "vatmart": Protocol("vatmart", reach_time_s=40.0, interact_time_s=300.0),
}


def get_protocol(name: str) -> Protocol:
    """The protocol named ``name``; raises ValueError for an unknown name."""
    if name not in PROTOCOLS:
        raise ValueError(f"unknown protocol {name!r}; valid protocols: {list(PROTOCOLS)}")
    return PROTOCOLS[name]
