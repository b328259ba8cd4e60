"""Compare the episodes of two leaderboard result files, every recorded value but the wall time.

    python docs/experiments/2026-12-24-speed-ratios/same_episodes.py BEFORE.jsonl AFTER.jsonl

Prints how many episodes both files hold and which differ (an episode in one file only is not compared); exits 1 on
a difference.
"""

from __future__ import annotations

import json
import sys


def episodes(path: str) -> dict[str, dict]:
    """{episode id: its outcome without the wall time} of a result file."""
    found = {}
    with open(path) as lines:
        for line in lines:
            entry = json.loads(line).get("episode")
            if entry is not None:
                found[entry["id"]] = {key: value for key, value in entry.items() if key != "wall_s"}
    return found


def main() -> int:
    """Compare; the exit status is 1 where anything differs or nothing was compared."""
    before, after = episodes(sys.argv[1]), episodes(sys.argv[2])
    shared = sorted(set(before) & set(after))
    differing = [name for name in shared if before[name] != after[name]]
    print(f"{len(shared)} episodes in both files, {len(differing)} differ"
          + (": " + ", ".join(differing) if differing else ""))
    return int(bool(differing) or not shared)


if __name__ == "__main__":
    sys.exit(main())
