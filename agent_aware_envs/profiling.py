"""Where the time goes: exclusive wall time per named section of a running program.

:class:`SectionTimer` replaces chosen attributes (bound methods, functions) by timed
wrappers for as long as it is installed. A section's time is exclusive: a
wrapped call made inside another wrapped call counts toward its own section only, so the
sections add up to the time spent in wrapped calls.

:class:`SpeedLine` is how the benches state a speed: the ratio of two times measured in
the same run, beside the bound the benchmark sets for it, with both raw times and the
machine. Machines differ and drift, so a speed is stated and compared as such a ratio;
the raw times are printed, never gated.
"""

from __future__ import annotations

import time
from collections import Counter, defaultdict
from collections.abc import Callable
from dataclasses import dataclass

from agent_aware_envs.numerics import numerics

SPEED_BOUNDS = {
    "control step / its physics": 1.4,
    "env.step / its raw physics": 1.25,
    "collection episode / its physics, mobile_panda_finger": 1.5,
    "collection episode / its physics, floating_finger": 1.5,
    "pose inference / env.step": 15.0,
}
"""Each speed line's bound on its ratio (docs/benchmarks.md): what the benches print their ratios against."""


@dataclass(frozen=True)
class SpeedLine:
    """One speed line: ``measured`` / ``reference``, two times of the same run, against its bound.

    Attributes:
        name: what is divided by what, a key of :data:`SPEED_BOUNDS`.
        measured_s, reference_s: the two times (s), each per the unit the name gives (a step, an episode, ...).
    """

    name: str
    measured_s: float
    reference_s: float

    def __post_init__(self):
        if self.name not in SPEED_BOUNDS:
            raise ValueError(f"no speed line {self.name!r}; the lines are {sorted(SPEED_BOUNDS)}")

    @property
    def bound(self) -> float:
        """The line's bound on its ratio."""
        return SPEED_BOUNDS[self.name]

    @property
    def ratio(self) -> float:
        """Measured over reference time."""
        return self.measured_s / self.reference_s

    def text(self) -> str:
        """One line: the ratio, the bound and whether it is under it, both raw times, and the machine's CPU paths."""
        machine = numerics()
        verdict = "within" if self.ratio <= self.bound else "over"
        return (f"speed line, {self.name}: {self.ratio:.2f}x ({verdict} the bound of {self.bound:g}x; "
                f"{1e3 * self.measured_s:.3f} ms / {1e3 * self.reference_s:.3f} ms; {machine.cpu}, torch "
                f"{machine.torch_capability})")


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


def env_sections(env) -> list[tuple[object, str, str]]:
    """A task env's parts of a control step, to time with :meth:`SectionTimer.wrap`: (owner, attribute, section).

    ``env`` is the gym env (its wrappers' ``step`` is the rest of ``env.step``).
    """
    base = env.unwrapped
    controller = "low-level controller (PI, inverse dynamics)"
    return [
        (base.scene, "step", "physics (scene.step)"),
        (base.agent, "set_action", controller),
        (base.agent, "before_simulation_step", controller),
        (base, "_before_simulation_step", "object joint damping"),
        (base, "evaluate", "evaluation"),
        (base, "get_obs", "observation"),
        (base, "get_reward", "reward"),
        (env, "step", "env.step, rest"),
        (base.sensor, "observe", "camera cloud for the agent"),
    ]
