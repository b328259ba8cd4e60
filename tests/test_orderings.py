"""The paper's orderings checked link by link (leaderboard/orderings.py)."""

from __future__ import annotations

import math

import pytest

from aae.cli import main
from leaderboard.orderings import ORDERINGS, Ordering, Side, check, difference_interval, suite_orderings
from leaderboard.outcome import EpisodeOutcome
from leaderboard.suites import load_suite
from leaderboard.tables import ResultSet


def test_the_difference_interval_is_newcombes_hybrid_score_interval():
    # Newcombe (1998), Statistics in Medicine 17, 873-890, method 10: 56/70 - 48/80 and 9/10 - 3/10
    assert difference_interval((56, 70), (48, 80)) == pytest.approx((0.2, 0.0524, 0.3339), abs=5e-5)
    assert difference_interval((9, 10), (3, 10)) == pytest.approx((0.6, 0.1705, 0.8090), abs=5e-5)


def _result(agent: str, outcomes: dict[str, tuple[bool, bool]]) -> ResultSet:
    """A result set of ``agent``: episode id -> (success, reached)."""
    specs = {e.id: e for e in load_suite("paper-table1").episodes}
    episodes = [EpisodeOutcome(i, s, 0.0, reached=[r]) for i, (s, r) in outcomes.items()]
    return ResultSet(f"{agent} v1 (test)", dict(agent=agent), episodes, specs)


def test_a_chain_is_checked_link_by_link_on_its_cell():
    close = [e.id for e in load_suite("paper-table1").episodes if e.task == "close"][:60]
    opening = [e.id for e in load_suite("paper-table1").episodes if e.task == "open"][:60]
    strong = _result("a", {i: (n < 50, True) for n, i in enumerate(close)} | {i: (False, True) for i in opening})
    # b's 30 successes include 10 the robot never reached: Table I does not count them
    weak = _result("b", {i: (n < 30, n >= 10) for n, i in enumerate(close)})
    equal = _result("c", {i: (n < 20, True) for n, i in enumerate(close)})
    ordering = Ordering("a > b > c > d", tuple(Side(agent, dict(task="close")) for agent in "abcd"), table_one=True)
    first, second, third = check(ordering, [strong, weak, equal])
    assert first.counts == ((50, 60), (20, 60)) and first.verdict == "holds" and first.labels[0] == "a v1 (test)"
    assert first.difference == pytest.approx(0.5) and 0 < first.low < 0.5 < first.high
    assert second.counts == ((20, 60), (20, 60)) and second.verdict == "unresolved" and second.low < 0 < second.high
    assert third.verdict == "missing" and third.counts[1] == (0, 0) and math.isnan(third.difference)
    # counted by task success, b's unreached successes count, and the link the other way round fails
    reversed_ = Ordering("c > a", (Side("c", dict(task="close")), Side("a", dict(task="close"))))
    assert check(reversed_, [strong, equal])[0].verdict == "fails"
    by_task = Ordering("b > c", (Side("b", dict(task="close")), Side("c", dict(task="close"))))
    assert check(by_task, [weak, equal])[0].counts == ((30, 60), (20, 60))


def test_every_suite_with_orderings_is_checked_from_the_command_line(capsys):
    assert set(ORDERINGS) == {"paper-table1", "paper-table2", "paper-table3"}
    table_one = ORDERINGS["paper-table1"][0]
    assert [side.agent for side in table_one.chain] == ["agent_aware", "ee_aware_ik_collision", "ee_aware_ik",
                                                        "ee_aware", "random"] and table_one.table_one
    assert len(ORDERINGS["paper-table2"]) == 8 and len(ORDERINGS["paper-table3"]) == 8
    main(["leaderboard", "orderings", "--version", "1"])  # the learned agents' committed runs are version 1's
    out = capsys.readouterr().out
    assert out.count("\n") == sum(1 + len(o.chain) - 1 for orderings in ORDERINGS.values() for o in orderings)
    assert "Table I, closing: agent-aware > EE + IK + collision > EE + IK > EE-aware > random\n" in out
    # the committed vat_mart run: 33 of 100 fixed-pose close-door episodes
    assert "vat_mart, fixed pose, close, revolute: 33/100 = 33.0% [24.6, 42.7]" in out
    with pytest.raises(SystemExit, match="claims no ordering on 'smoke'"):
        main(["leaderboard", "orderings", "--suite", "smoke"])
    assert [len(links) for _, links in suite_orderings("paper-table3", version=1)] == [1] * 8
