"""The section timer counts each wrapped call toward its own section only, and puts everything back."""

from __future__ import annotations

import time

from agent_aware_envs.profiling import SectionTimer


class _Work:
    def inner(self) -> int:
        return sum(range(20_000))

    def outer(self) -> int:
        return self.inner() + self.inner()


def test_nested_sections_are_exclusive_and_add_up_to_the_outer_call():
    work, timer = _Work(), SectionTimer()
    timer.wrap(work, "inner", "inner")
    timer.wrap(work, "outer", "outer")
    start = time.perf_counter()
    assert work.outer() == 2 * sum(range(20_000))
    elapsed = time.perf_counter() - start
    assert timer.calls == {"outer": 1, "inner": 2}
    assert timer.seconds["inner"] > 0 and timer.seconds["outer"] >= 0
    # the outer call's own time plus the inner calls' is the outer call's whole time, within the call itself
    assert timer.total <= elapsed


def test_uninstall_puts_back_methods_and_attributes():
    work, timer = _Work(), SectionTimer()
    own = lambda: 3  # noqa: E731  (an attribute set on the instance, not a method)
    work.own = own
    timer.wrap(work, "inner", "inner")
    timer.wrap(work, "own", "own")
    work.inner()
    assert work.own() == 3
    assert timer.calls == {"inner": 1, "own": 1}
    timer.uninstall()
    assert "inner" not in vars(work) and work.own is own
    work.inner()
    assert timer.calls["inner"] == 1  # no longer timed


def test_a_speed_line_states_its_ratio_against_its_bound_with_both_times_and_the_cpu():
    import pytest

    from agent_aware_envs.numerics import numerics
    from agent_aware_envs.profiling import SPEED_BOUNDS, SpeedLine

    line = SpeedLine("control step / its physics", 0.00273, 0.00135)
    assert line.bound == SPEED_BOUNDS["control step / its physics"] == 1.4 and round(line.ratio, 2) == 2.02
    assert line.text() == ("speed line, control step / its physics: 2.02x "
                           f"(over the bound of 1.4x; 2.730 ms / 1.350 ms; "
                           f"{numerics().cpu}, torch {numerics().torch_capability})")
    assert "(within the bound of 1.4x;" in SpeedLine("control step / its physics", 0.0013, 0.001).text()
    with pytest.raises(ValueError, match="no speed line 'step / nothing'; the lines are"):
        SpeedLine("step / nothing", 1.0, 1.0)
