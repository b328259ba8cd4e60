"""Summarise a stalls.py output: which fixed-pose open successes passed a stall first, and how closed loop did."""

import json
import sys
from pathlib import Path

import numpy as np

LEADERBOARD = Path(__file__).resolve().parents[3] / "leaderboard"


def committed_episodes(suite: str, agent: str) -> dict[str, dict]:
    """The committed episodes of ``agent`` on ``suite``, whole run or under way, by id."""
    for folder in ("results", "under_way"):
        path = LEADERBOARD / folder / suite / f"{agent}.jsonl"
        if path.exists():
            return {e["id"]: e for e in (json.loads(line).get("episode") for line in path.read_text().splitlines())
                    if e}
    raise FileNotFoundError(f"no result file for {agent} on {suite}")


def main(path: str) -> None:
    """Print the counts the record cites, after checking the fixed-pose reruns against the committed run."""
    rows = [json.loads(line) for line in Path(path).read_text().splitlines()]
    committed = committed_episodes(rows[0]["id"].split("/")[0], rows[0]["agent"])
    same = sum(committed[r["id"]]["sim_s"] == r["fixed"]["time_s"] and r["fixed"]["success"] for r in rows)
    print(f"{rows[0]['agent']}: {len(rows)} fixed-pose open successes rerun; as committed (success, time): {same}")
    for label, group in (("no stall", [r for r in rows if r["fixed"]["first_stall"] is None]),
                         ("a stall first", [r for r in rows if r["fixed"]["first_stall"] is not None])):
        times = np.array([r["fixed"]["time_s"] for r in group])
        closed = sum(r["closed"]["success"] for r in group)
        print(f"  {label}: {len(group)}; fixed-pose time median {np.median(times):.1f} s, range "
              f"[{times.min():.1f}, {times.max():.1f}]; closed loop from the same seed succeeds {closed}")
        if label == "a stall first":
            angles = np.array([r["fixed"]["first_stall"]["angle_deg"] for r in group])
            succeeded = np.array([r["closed"]["success"] for r in group])
            for name, within in (("under 5 deg", np.abs(angles) < 5.0), ("5 to 60 deg", (angles >= 5) & (angles < 60)),
                                 ("60 deg or more", angles >= 60)):
                if within.any():
                    print(f"    door {name} at the stall: {int(within.sum())}, fixed-pose time median "
                          f"{np.median(times[within]):.1f} s; closed loop succeeds {int(succeeded[within].sum())}")
            failed = [r["closed"] for r in group if not r["closed"]["success"]]
            reasons = sorted({c["reason"] for c in failed})
            print(f"    closed-loop failures {len(failed)}: {reasons}; with no motion of 5 deg "
                  f"{sum(c['motions'] == 0 for c in failed)}")


if __name__ == "__main__":
    for argument in sys.argv[1:]:
        main(argument)
