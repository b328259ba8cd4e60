"""Replay committed paper-table3 episodes through the leaderboard runner and print each beside its committed line.

Usage: python replay.py AGENT EPISODE_NUMBER [...]   e.g. python replay.py agent_aware 00199 00247
"""

import dataclasses
import json
import sys
from pathlib import Path

from leaderboard.runner import run_episode_spec
from leaderboard.suites import load_suite

RESULTS = Path(__file__).resolve().parents[3] / "leaderboard" / "results" / "paper-table3"
FIELDS = ("success", "reason", "interactions", "motions", "sim_s", "final")


def main(agent: str, numbers: list[str]) -> None:
    """Print, per episode, the committed and the replayed outcome, and whether they are the same to every digit."""
    lines = (json.loads(line) for line in (RESULTS / f"{agent}.jsonl").read_text().splitlines())
    committed = {line["episode"]["id"]: line["episode"] for line in lines if "episode" in line}
    specs = {spec.id: spec for spec in load_suite("paper-table3").episodes}
    for number in numbers:
        episode_id = f"paper-table3/{number}"
        replayed = run_episode_spec(dataclasses.asdict(specs[episode_id]), agent, {})
        before, after = ([line[k] for k in FIELDS] for line in (committed[episode_id], replayed))
        verdict = "same to every digit" if before == after else (
            "same outcome" if before[:2] == after[:2] else "different outcome")
        print(f"{episode_id} {agent}: committed {before}; replayed {after}: {verdict}", flush=True)


if __name__ == "__main__":
    main(sys.argv[1], sys.argv[2:])
