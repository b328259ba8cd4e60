"""The tie on the first 200 broken on the first 400 of ``paper-table1`` v2, and the doors that open by themselves.

Per run: the rule's figures (random's Table I sample success, open and close, and the sum of the gaps to the paper's
15.5% / 21.0%), and how many open episodes reach their target in under 1 s of simulated time with the pose never
reached: the door falling open from its start under its own weight (the earliest success after a reached pose in
these runs takes 3.3 s). The same count for every preset's first-200 random run in ``runs/``.

Run: .venv/bin/python docs/experiments/2026-12-23-joint-physics/tiebreak.py
"""
from pathlib import Path

from leaderboard.results import wilson_interval
from leaderboard.runner import read_result_file
from leaderboard.suites import load_suite
from leaderboard.tables import table_one_successes

HERE = Path(__file__).parent
REPO = HERE.parents[2]
PAPER_RANDOM = dict(open=15.5, close=21.0)
SELF_OPENED_S = 1.0
RUNS_400 = {"firm-weighted": HERE / "tiebreak" / "firm-weighted-random.jsonl",
            "sturdy-weighted": REPO / "leaderboard" / "results" / "paper-table1" / "random.jsonl"}


def self_opened(episodes: list[dict], tasks: dict) -> int:
    """Open episodes whose target was reached within ``SELF_OPENED_S`` simulated seconds, no pose reached."""
    return sum(tasks[e["id"]] == "open" and e["reason"] == "target reached" and e["sim_s"] < SELF_OPENED_S
               and not (e["reached"] and e["reached"][0]) for e in episodes)


def rule_row(name: str, episodes: list[dict], tasks: dict) -> str:
    """A table row: each task's sample success with its interval, the gap sum, the self-opened count."""
    cells, gap = [], 0.0
    for task in ("open", "close"):
        won, n = table_one_successes([e for e in episodes if tasks[e["id"]] == task])
        low, high = wilson_interval(won, n)
        cells.append(f"{won}/{n} = {100 * won / n:.1f}% [{100 * low:.1f}, {100 * high:.1f}]")
        gap += abs(100 * won / n - PAPER_RANDOM[task])
    opens = sum(tasks[e["id"]] == "open" for e in episodes)
    return f"| {name} | {cells[0]} | {cells[1]} | {gap:.1f} | {self_opened(episodes, tasks)} of {opens} |"


print("| joint physics (first 400, v2) | random open | random close | gap sum | open episodes self-opened |")
print("|---|---|---|---|---|")
tasks_v2 = {e.id: e.task for e in load_suite("paper-table1").episodes}
for name, path in RUNS_400.items():
    print(rule_row(name, [e.to_json() for e in read_result_file(path)[1]], tasks_v2))

print()
print("| joint physics (first 200, v1 seeds) | random open | random close | gap sum | open episodes self-opened |")
print("|---|---|---|---|---|")
tasks_v1 = {e.id: e.task for e in load_suite("paper-table1", version=1).episodes}
for preset in sorted(p.name for p in (HERE / "runs").iterdir() if p.is_dir()):
    path = HERE / "runs" / preset / "paper-table1" / "random.jsonl"
    if path.exists():
        print(rule_row(preset, [e.to_json() for e in read_result_file(path)[1]], tasks_v1))
