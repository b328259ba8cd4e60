"""Table of the sweep: per preset and agent, Table I open / close success and reach with 95% Wilson intervals.

Run: .venv/bin/python docs/experiments/2026-12-23-joint-physics/summarize.py [RUNS_DIR]
"""
import json
import sys
from pathlib import Path

from leaderboard.results import wilson_interval
from leaderboard.runner import read_result_file
from leaderboard.suites import load_suite
from leaderboard.tables import successes, table_one_successes

RUNS = Path(sys.argv[1]) if len(sys.argv) > 1 else Path(__file__).parent / "runs"
PAPER_RANDOM = dict(open=0.155, close=0.21)
GATE_EPISODES = 50
"""The gate's episodes per task."""


def cell(episodes: list[dict], task: str, tasks: dict, count=table_one_successes) -> tuple[str, float]:
    """The ``task`` episodes' successes by ``count`` (count, rate, interval) and reach as text, and the rate.

    Table I counts a sample success only where the pose was reached (``leaderboard.tables.table_one_successes``);
    the gate counts task successes.
    """
    mine = [e for e in episodes if tasks[e["id"]] == task]
    won, n = count(mine)
    reached = sum(bool(e.get("reached") and e["reached"][0]) for e in mine)
    low, high = wilson_interval(won, n)
    return (f"{won}/{n} = {100 * won / max(n, 1):.1f}% [{100 * low:.1f}, {100 * high:.1f}], reach "
            f"{100 * reached / max(n, 1):.0f}%"), won / max(n, 1)


tasks = {e.id: e.task for e in load_suite("paper-table1", version=1).episodes}
print("| joint physics | agent | open success | close success | gap to the paper's random |")
print("|---|---|---|---|---|")
for preset in sorted(p.name for p in RUNS.iterdir() if p.is_dir()):
    for agent in ("random", "oracle"):
        path = RUNS / preset / "paper-table1" / f"{agent}.jsonl"
        if not path.exists():
            continue
        episodes = [e.to_json() for e in read_result_file(path)[1]]
        (open_text, open_rate), (close_text, close_rate) = (cell(episodes, t, tasks) for t in ("open", "close"))
        gap = abs(open_rate - PAPER_RANDOM["open"]) + abs(close_rate - PAPER_RANDOM["close"])
        print(f"| {preset} | {agent} | {open_text} | {close_text} | {100 * gap:.1f} |" if agent == "random" else
              f"| {preset} | {agent} | {open_text} | {close_text} | |")
        errors = [e for e in episodes if e.get("error")]
        if errors:
            print(json.dumps(errors[:2]))

gate_tasks = {e.id: e.task for e in load_suite("paper-table2", version=1).episodes}
print()
print("| joint physics | oracle, Table II closed loop: full open | full close | both at 90% or more |")
print("|---|---|---|---|")
for preset in sorted(p.name for p in RUNS.iterdir() if p.is_dir()):
    path = RUNS / preset / "paper-table2" / "oracle.jsonl"
    if not path.exists():
        continue
    episodes = [e.to_json() for e in read_result_file(path)[1]]
    (open_text, open_rate), (close_text, close_rate) = (cell(episodes, t, gate_tasks, successes)
                                                         for t in ("open", "close"))
    passed = "yes" if min(open_rate, close_rate) >= 0.9 else "no"
    for task in ("open", "close"):  # a run stopped part way: the best it could still reach
        mine = [e for e in episodes if gate_tasks[e["id"]] == task]
        if len(mine) < GATE_EPISODES:
            best = successes(mine)[0] + GATE_EPISODES - len(mine)
            passed += f"; {task}: at most {best}/{GATE_EPISODES} with the rest all successes"
    print(f"| {preset} | {open_text.split(', reach')[0]} | {close_text.split(', reach')[0]} | {passed} |")
