"""Summarise first_poses.py's files beside the committed runs: where the first poses lie and how the episodes ended.

Usage: python summary.py POSES.jsonl [...] (each file one agent's, as first_poses.py writes them)
"""

import json
import sys
from collections import defaultdict
from pathlib import Path

import numpy as np

from leaderboard.runner import read_result_file

RESULTS = Path(__file__).resolve().parents[3] / "leaderboard" / "results" / "paper-table3"
ON_HANDLE_M = 0.02
"""A pose this near the handle's surface is on it (the pose point stands 1 cm off the surface the agent chose)."""
STRAIGHT_IN_DEG = 150.0
"""A finger at this angle or more to the handle face's outward normal points within 30 deg of straight into it."""


def committed(agent: str) -> dict[str, dict]:
    """The committed run's episodes of ``agent`` by id."""
    return {episode.id: episode.to_json() for episode in read_result_file(RESULTS / f"{agent}.jsonl")[1]}


def opened(posed: list[dict], episodes: dict[str, dict], keep) -> str:
    """How many of ``posed`` have a first pose that ``keep`` accepts, and how many of those opened the part."""
    subset = [r for r in posed if keep(r["pose"])]
    return f"{len(subset)} (opened {sum(episodes[r['id']]['success'] for r in subset)})"


def median(posed: list[dict], key: str) -> float:
    """The median of the first poses' ``key``."""
    return float(np.median([r["pose"][key] for r in posed]))


def main(paths: list[str]) -> None:
    """Print per agent, joint type and mode where the first poses lie and how many of each kind opened the part."""
    for path in paths:
        rows = [json.loads(line) for line in Path(path).read_text().splitlines()]
        episodes = committed(rows[0]["agent"])
        cells = defaultdict(list)
        for row in rows:
            cells[(row["joint_type"], "closed loop" if row["closed_loop"] else "fixed pose")].append(row)
        print(rows[0]["agent"])
        for (joint, mode), group in sorted(cells.items()):
            posed = [r for r in group if r["pose"]]
            later = sum(episodes[r["id"]]["success"] and episodes[r["id"]]["interactions"] > 1 for r in group)
            print(f"  {joint}, {mode}: {len(group)} episodes, {len(posed)} with a first pose")
            on_handle = opened(posed, episodes, lambda p: p["to_handle_surface_m"] < ON_HANDLE_M)
            off_handle = opened(posed, episodes, lambda p: p["to_handle_surface_m"] >= ON_HANDLE_M)
            straight = opened(posed, episodes, lambda p: p["finger_to_normal_deg"] >= STRAIGHT_IN_DEG)
            tilted = opened(posed, episodes, lambda p: p["finger_to_normal_deg"] < STRAIGHT_IN_DEG)
            print(f"    on the handle {on_handle}, off it {off_handle}")
            print(f"    finger within 30 deg of straight in {straight}, tilted more {tilted}")
            print(f"    median: distance to the handle {median(posed, 'to_handle_surface_m'):.3f} m, offset along "
                  f"its normal {median(posed, 'along_normal_m'):+.3f} m, finger-to-normal angle "
                  f"{median(posed, 'finger_to_normal_deg'):.0f} deg")
            print(f"    successes after more than one interaction: {later}")


if __name__ == "__main__":
    main(sys.argv[1:])
