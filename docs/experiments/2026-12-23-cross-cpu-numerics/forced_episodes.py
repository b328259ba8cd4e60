"""Replay committed episodes of one agent under the current process's settings; print each against its line.

Usage: python forced_episodes.py SUITE AGENT NUMBER [...], e.g. under a forced path:
    OPENBLAS_CORETYPE=Sandybridge python forced_episodes.py paper-table1 agent_aware 00000 00001 00002 00003
Printed per episode: identical or DIFF, then the replay's success, simulated time and final value, and the committed
simulated time.
"""

import dataclasses
import sys

from leaderboard.runner import outcomes, read_result_file, run_episode_spec
from leaderboard.suites import load_suite

suite, agent = sys.argv[1], sys.argv[2]
specs = {spec.id: spec for spec in load_suite(suite).episodes}
committed = outcomes(read_result_file(f"leaderboard/results/{suite}/{agent}.jsonl")[1])
for number in sys.argv[3:]:
    episode = f"{suite}/{number}"
    after = outcomes([run_episode_spec(dataclasses.asdict(specs[episode]), agent, {})])[episode]
    print(episode, agent, "identical" if after == committed[episode] else "DIFF", after["success"], after["sim_s"],
          after["final"], committed[episode]["sim_s"], flush=True)
