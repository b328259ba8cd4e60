"""Summarise poses.jsonl: how near the handle the opener's poses come, and how the episodes ended."""

import json
import sys
from pathlib import Path

import numpy as np

COMMITTED = Path(__file__).resolve().parents[3] / "leaderboard" / "results" / "paper-table4" / "agent_aware.jsonl"


def main(path: str) -> None:
    """Print the counts the record cites, after checking the reruns against the committed run."""
    rows = [json.loads(line) for line in Path(path).read_text().splitlines()]
    committed = {e["id"]: e for e in (json.loads(line).get("episode") for line in COMMITTED.read_text().splitlines())
                 if e}
    same = sum((committed[r["id"]]["success"], committed[r["id"]]["interactions"]) == (r["success"], r["interactions"])
               for r in rows)
    print(f"outcome and interaction count as in the committed run: {same} of {len(rows)}")
    poses = [p for r in rows for p in r["poses"]]
    surface = np.array([p["to_handle_surface_m"] for p in poses])
    behind = np.array([p["along_normal_m"] for p in poses])
    print(f"{len(rows)} open episodes, {sum(r['success'] for r in rows)} successes, {len(poses)} proposals")
    print(f"distance to the handle's surface: within 2 cm (on the handle) {int((surface < 0.02).sum())}, within 5 cm "
          f"{int((surface < 0.05).sum())}; nearest {surface.min():.3f} m, median {np.median(surface):.3f} m")
    for outcome in (True, False):
        near = [min(p["to_handle_surface_m"] for p in r["poses"])
                for r in rows if r["success"] == outcome and r["poses"]]
        print(f"  {'successes' if outcome else 'failures'}: median of each episode's nearest proposal "
              f"{np.median(near):.3f} m")
    print(f"distance to the handle's front-face centre: median {np.median([p['to_handle_m'] for p in poses]):.3f} m")
    print(f"offset along the handle face's normal: median {np.median(behind):+.3f} m, "
          f"range [{behind.min():+.3f}, {behind.max():+.3f}] (negative: behind the handle's face, on the door)")
    for outcome in (True, False):
        group = [r for r in rows if r["success"] == outcome]
        stalled = sum(r["motions"] == 0 for r in group)
        print(f"{'successes' if outcome else 'failures'}: {len(group)}, of them with no motion of 5 deg: {stalled}; "
              f"reasons: {sorted({r['reason'] for r in group})}")


if __name__ == "__main__":
    main(sys.argv[1])
