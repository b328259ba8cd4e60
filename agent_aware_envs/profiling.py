"""Where the time goes: exclusive wall time per named section of a running program.

:class:`SectionTimer` replaces chosen attributes (bound methods, functions) by timed
wrappers for as long as it is installed. A section's time is exclusive: a
wrapped call made inside another wrapped call counts toward its own section only, so the
sections add up to the time spent in wrapped calls.
"""

from __future__ import annotations

import time
from collections import Counter, defaultdict
from collections.abc import Callable


class SectionTimer:
    """Exclusive wall time (s) and call counts per section; see the module docstring."""

    def __init__(self):
        self.seconds: dict[str, float] = defaultdict(float)
        self.calls: Counter[str] = Counter()
        self._children: list[float] = []  # per open call: time spent in the wrapped calls it made
        self._restore: list[Callable[[], None]] = []

    def timed(self, function: Callable, section: str) -> Callable:
        """``function`` wrapped so that its calls count toward ``section``."""

        def call(*args, **kwargs):
            self._children.append(0.0)
            start = time.perf_counter()
            try:
                return function(*args, **kwargs)
            finally:
                elapsed = time.perf_counter() - start
                self.seconds[section] += elapsed - self._children.pop()
                self.calls[section] += 1
                if self._children:
                    self._children[-1] += elapsed

        return call

    def wrap(self, owner, name: str, section: str) -> None:
        """Time ``owner.name`` (an attribute set on the instance, shadowing a method) as ``section``."""
        original = getattr(owner, name)
        had_own = name in vars(owner)
        setattr(owner, name, self.timed(original, section))
        self._restore.append(lambda: setattr(owner, name, original) if had_own else delattr(owner, name))

    def uninstall(self) -> None:
        """Put every wrapped attribute back, newest first."""
        while self._restore:
            self._restore.pop()()

    @property
    def total(self) -> float:
        """Wall time (s) spent in wrapped calls."""
        return sum(self.seconds.values())
