"""A checkpoint as `agent_aware` on paper-table2's first full opens, closed loop or fixed pose (the runner's episodes).

Writes each episode's outcome line (as a result file's episode line) to OUT.jsonl; run again, it appends the episodes
that OUT.jsonl does not hold yet.
Usage: python table2_opens.py CHECKPOINT N OUT.jsonl [fixed]
"""

import json
import os
import sys

import agent_aware_envs  # noqa: F401  (pins the numeric paths, registers the ids)
from leaderboard.runner import run_episode_spec
from leaderboard.suites import load_suite


def main(checkpoint: str, count: int, out: str, closed_loop: bool = True) -> None:
    """Run the first ``count`` open episodes played ``closed_loop`` (or fixed pose) among the suite's first 800."""
    specs = [e for e in load_suite("paper-table2").run_specs(800)
             if e["task"] == "open" and e["closed_loop"] == closed_loop][:count]
    done = set()
    if os.path.exists(out):
        with open(out) as file:
            done = {json.loads(line)["id"] for line in file}
    with open(out, "a") as file:
        for spec in [spec for spec in specs if spec["id"] not in done]:
            outcome = run_episode_spec(spec, "agent_aware", {"checkpoint": checkpoint})
            file.write(json.dumps(outcome.to_json()) + "\n")
            file.flush()
            print(spec["id"], spec["category"], outcome.success, outcome.interactions, flush=True)


if __name__ == "__main__":
    main(sys.argv[1], int(sys.argv[2]), sys.argv[3], closed_loop=sys.argv[4:] != ["fixed"])
