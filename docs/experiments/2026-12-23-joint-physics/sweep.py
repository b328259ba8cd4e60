"""Random and oracle on the first 200 ``paper-table1`` episodes under each joint physics preset (resumable).

Run: .venv/bin/python docs/experiments/2026-12-23-joint-physics/sweep.py [PRESET ...]
Writes runs/PRESET/paper-table1/AGENT.jsonl beside this file, or under $SWEEP_OUT.
"""
import os
import sys
from pathlib import Path

HERE = Path(__file__).parent
# the checkout this file is in, not the one the environment's editable install points to (a frozen worktree)
sys.path.insert(0, str(HERE.parents[2]))
sys.meta_path[:] = [finder for finder in sys.meta_path if "editable" not in getattr(finder, "__module__", "")]

import agent_aware_envs  # noqa: E402, F401
from leaderboard.runner import run_suite  # noqa: E402

RUNS = Path(os.environ.get("SWEEP_OUT", HERE / "runs"))
ORDER = ("paper-weighted", "paper-balanced", "friction-weighted", "friction-balanced", "damping-weighted",
         "damping-balanced", "calibrated-weighted", "calibrated-balanced")

if __name__ == "__main__":
    for preset in sys.argv[1:] or ORDER:
        for agent in ("random", "oracle"):
            run_suite(agent, "paper-table1", limit=200, workers=2, out=RUNS / preset, quiet=True,
                      env_overrides=dict(joint_physics=preset))
            print(preset, agent, "done", flush=True)
