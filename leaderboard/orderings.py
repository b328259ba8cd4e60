"""The paper's orderings, checked on the results: which agent or mode does better, by how much, and how surely.

Each ordering the paper claims is a chain of sides, best first, every side one agent on one cell of a table:

* Table I, closing: agent-aware > EE-aware + IK + collision check > EE-aware + IK check > EE-aware > random
  (Table I's sample success: the pose reached and the object moved 5 deg toward the target);
* Table II: closed loop > fixed pose for both networks, and agent-aware > EE-aware in both modes (task success);
* Table III: agent-aware, in each mode, > the VAT-Mart-style agent (one trajectory, never re-planned) in every cell.

A chain is checked link by link. A link compares two rates on the same cell with the 95% interval of their difference
(Newcombe's hybrid score interval, built from the two rates' Wilson intervals): it ``holds`` where that interval lies
above zero, ``fails`` where it lies below, is ``unresolved`` where it holds zero, and is ``missing`` where either side
has no episodes.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from itertools import pairwise

from leaderboard.results import COMMITTED_DIR, UNDER_WAY_DIR, wilson_interval
from leaderboard.tables import ResultSet, load_results, successes, table_one_successes


@dataclass(frozen=True)
class Side:
    """One agent on one cell: ``where`` holds the episode-spec fields that select the cell (task, closed_loop, ...)."""

    agent: str
    where: dict = field(default_factory=dict)

    def name(self) -> str:
        """e.g. "agent_aware, closed loop, close"."""
        parts = [self.agent]
        if "closed_loop" in self.where:
            parts.append("closed loop" if self.where["closed_loop"] else "fixed pose")
        parts += [str(v) for k, v in self.where.items() if k != "closed_loop"]
        return ", ".join(parts)


@dataclass(frozen=True)
class Ordering:
    """A claimed chain of sides, best first, counted by Table I's sample success (``table_one``) or task success."""

    claim: str
    chain: tuple[Side, ...]
    table_one: bool = False


@dataclass(frozen=True)
class Link:
    """One comparison of a chain: ``better`` was claimed above ``worse``.

    Attributes:
        counts: (successes, episodes) of each side, better first.
        labels: the result sets counted (as the tables name them), better first; "" where there is none.
        difference: the better side's rate minus the worse side's; ``low``, ``high``: its 95% interval.
        verdict: "holds", "fails", "unresolved" or "missing" (see the module docstring).
    """

    better: Side
    worse: Side
    counts: tuple[tuple[int, int], tuple[int, int]]
    labels: tuple[str, str]
    difference: float
    low: float
    high: float
    verdict: str


TABLE3_CELLS = (("close", "revolute"), ("open", "revolute"), ("close", "prismatic"), ("open", "prismatic"))

ORDERINGS = {
    "paper-table1": (
        Ordering("Table I, closing: agent-aware > EE + IK + collision > EE + IK > EE-aware > random",
                 tuple(Side(agent, dict(task="close")) for agent in
                       ("agent_aware", "ee_aware_ik_collision", "ee_aware_ik", "ee_aware", "random")), table_one=True),
    ),
    "paper-table2": tuple(
        Ordering(f"Table II, {task}: closed loop > fixed pose for {agent}",
                 (Side(agent, dict(closed_loop=True, task=task)), Side(agent, dict(closed_loop=False, task=task))))
        for agent in ("agent_aware", "ee_aware") for task in ("open", "close")
    ) + tuple(
        Ordering(f"Table II, {task}, {'closed loop' if closed else 'fixed pose'}: agent-aware > EE-aware",
                 (Side("agent_aware", dict(closed_loop=closed, task=task)),
                  Side("ee_aware", dict(closed_loop=closed, task=task))))
        for closed in (True, False) for task in ("open", "close")
    ),
    "paper-table3": tuple(
        Ordering(f"Table III, {task} {'door' if joint == 'revolute' else 'drawer'}: agent-aware "
                 f"({'closed loop' if closed else 'fixed pose'}) > VAT-Mart-style",
                 (Side("agent_aware", dict(closed_loop=closed, task=task, joint_type=joint)),
                  Side("vat_mart", dict(closed_loop=False, task=task, joint_type=joint))))
        for task, joint in TABLE3_CELLS for closed in (True, False)
    ),
}
"""The paper's orderings, by suite."""


def difference_interval(better: tuple[int, int], worse: tuple[int, int]) -> tuple[float, float, float]:
    """The difference of two rates (k, n) and its 95% interval (Newcombe's hybrid score interval, method 10)."""
    (k1, n1), (k2, n2) = better, worse
    p1, p2 = k1 / n1, k2 / n2
    (l1, u1), (l2, u2) = wilson_interval(k1, n1), wilson_interval(k2, n2)
    difference = p1 - p2
    return (difference, difference - math.sqrt((p1 - l1) ** 2 + (u2 - p2) ** 2),
            difference + math.sqrt((u1 - p1) ** 2 + (p2 - l2) ** 2))


def _counts(sets: list[ResultSet], side: Side, table_one: bool) -> tuple[tuple[int, int], str]:
    """The side's (successes, episodes) in the first result set of its agent, and that set's label."""
    for result in sets:
        if result.agent == side.agent:
            episodes = result.select(**side.where)
            return (table_one_successes if table_one else successes)(episodes), result.label
    return (0, 0), ""


def check(ordering: Ordering, sets: list[ResultSet]) -> list[Link]:
    """Each link of ``ordering``, counted on ``sets`` (the first result set of each agent; see :func:`load_results`)."""
    links = []
    for better, worse in pairwise(ordering.chain):
        (high_counts, high_label), (low_counts, low_label) = (_counts(sets, side, ordering.table_one)
                                                              for side in (better, worse))
        if not high_counts[1] or not low_counts[1]:
            links.append(Link(better, worse, (high_counts, low_counts), (high_label, low_label), math.nan, math.nan,
                              math.nan, "missing"))
            continue
        difference, low, high = difference_interval(high_counts, low_counts)
        verdict = "holds" if low > 0 else "fails" if high < 0 else "unresolved"
        links.append(Link(better, worse, (high_counts, low_counts), (high_label, low_label), difference, low, high,
                          verdict))
    return links


def suite_orderings(suite_name: str, directories=None, version: int | None = None) -> list[tuple[Ordering, list[Link]]]:
    """Every ordering of ``suite_name`` checked on its results (default: the committed ones and those under way).

    ``version``: an older version of the suite, on its results (default: the current version).
    """
    if suite_name not in ORDERINGS:
        raise ValueError(f"the paper claims no ordering on {suite_name!r}; suites with orderings: {sorted(ORDERINGS)}")
    if directories is None:
        directories = [("committed", COMMITTED_DIR), ("under way", UNDER_WAY_DIR)]
    sets = load_results(suite_name, directories, version=version)
    return [(ordering, check(ordering, sets)) for ordering in ORDERINGS[suite_name]]


def _side_text(side: Side, counts: tuple[int, int]) -> str:
    k, n = counts
    if not n:
        return f"{side.name()}: no episodes"
    low, high = wilson_interval(k, n)
    return f"{side.name()}: {k}/{n} = {100 * k / n:.1f}% [{100 * low:.1f}, {100 * high:.1f}]"


def link_text(link: Link) -> str:
    """One line: both sides' rates with their intervals, the difference with its interval, the verdict."""
    sides = f"{_side_text(link.better, link.counts[0])} > {_side_text(link.worse, link.counts[1])}"
    if link.verdict == "missing":
        return f"{sides}: missing"
    return (f"{sides}: difference {100 * link.difference:+.1f} points [{100 * link.low:+.1f}, {100 * link.high:+.1f}], "
            f"{link.verdict}")
