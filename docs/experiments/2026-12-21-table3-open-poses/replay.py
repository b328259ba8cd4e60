"""Replay committed paper-table3 episodes through the leaderboard runner and print each beside its committed line.

Usage: python replay.py AGENT EPISODE_NUMBER [...]   e.g. python replay.py agent_aware 00199 00247
"""

import dataclasses
import sys
from pathlib import Path

from leaderboard.runner import outcomes, read_result_file, run_episode_spec
from leaderboard.suites import load_suite

RESULTS = Path(__file__).resolve().parents[3] / "leaderboard" / "results" / "paper-table3"
SHOWN = ("success", "reason", "interactions", "motions", "sim_s", "final")


def main(agent: str, numbers: list[str]) -> None:
    """Print, per episode, the committed and the replayed outcome, and whether they are the same to every digit."""
    committed = outcomes(read_result_file(RESULTS / f"{agent}.jsonl")[1])
    specs = {spec.id: spec for spec in load_suite("paper-table3").episodes}
    for number in numbers:
        episode_id = f"paper-table3/{number}"
        before = committed[episode_id]
        after = outcomes([run_episode_spec(dataclasses.asdict(specs[episode_id]), agent, {})])[episode_id]
        verdict = "same to every digit" if before == after else (
            "same outcome" if (before["success"], before["reason"]) == (after["success"], after["reason"])
            else "different outcome")
        print(f"{episode_id} {agent}: committed {[before[k] for k in SHOWN]}; replayed {[after[k] for k in SHOWN]}: "
              f"{verdict}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
