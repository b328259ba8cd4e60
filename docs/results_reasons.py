"""How the episodes of result files ended, per table cell: the counts docs/results.md cites.

For each file (a leaderboard result file, whole or under way) and each cell (task, mode; for paper-table3 also the
joint type), prints the number of episodes, then each (success, reason, whether any interaction moved the part
5 deg) with its count, and how often the first proposed pose was reached.
Usage: python docs/results_reasons.py leaderboard/results/v1/paper-table2/agent_aware.jsonl [...]
"""

import json
import sys
from collections import Counter, defaultdict
from pathlib import Path

from leaderboard.suites import load_suite


def cell_counts(path: Path) -> dict[tuple[str, ...], list[dict]]:
    """The file's episodes grouped by cell: (task, "closed loop" or "fixed pose"[, joint type])."""
    lines = [json.loads(line) for line in path.read_text().splitlines()]
    suite = lines[0]["header"]["suite"]
    specs = {spec.id: spec for spec in load_suite(suite).episodes}
    cells = defaultdict(list)
    for line in lines[1:]:
        episode = line["episode"]
        spec = specs[episode["id"]]
        key = (spec.task, "closed loop" if spec.closed_loop else "fixed pose")
        cells[key + ((spec.joint_type,) if suite == "paper-table3" else ())].append(episode)
    return cells


def main(paths: list[str]) -> None:
    """Print each file's cells."""
    for path in map(Path, paths):
        print(path)
        for cell, episodes in sorted(cell_counts(path).items()):
            first_reached = sum(bool(e.get("reached")) and e["reached"][0] for e in episodes)
            print(f"  {', '.join(cell)}: {len(episodes)} episodes, {sum(e['success'] for e in episodes)} successes; "
                  f"first pose reached {first_reached}")
            outcomes = Counter((e["success"], e.get("reason") or e.get("error"),
                                "moved 5 deg" if e.get("motions") else "no motion") for e in episodes)
            for (success, reason, moved), count in outcomes.most_common():
                print(f"    {count:4d}  {'success' if success else 'failure'}, {reason}, {moved}")


if __name__ == "__main__":
    main(sys.argv[1:])
