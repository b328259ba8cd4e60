"""Random and oracle on the first 200 ``paper-table1`` (v1) episodes under each joint physics preset (resumable).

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
STAGES = (
    ("calibrated-balanced", "random", "paper-table1", 200), ("calibrated-balanced", "oracle", "paper-table1", 200),
    ("firm-balanced", "random", "paper-table1", 200), ("firm-balanced", "oracle", "paper-table1", 200),
    ("paper-weighted", "random", "paper-table1", 200), ("paper-weighted", "oracle", "paper-table1", 200),
    ("firm-weighted", "random", "paper-table1", 200), ("firm-weighted", "oracle", "paper-table1", 200),
    ("damping-balanced", "random", "paper-table1", 200), ("damping-balanced", "oracle", "paper-table1", 200),
    ("damping-weighted", "random", "paper-table1", 200), ("damping-weighted", "oracle", "paper-table1", 200),
    ("calibrated-weighted", "random", "paper-table1", 200), ("calibrated-weighted", "oracle", "paper-table1", 200),
    ("paper-balanced", "random", "paper-table1", 200), ("paper-balanced", "oracle", "paper-table1", 200),
    ("friction-weighted", "random", "paper-table1", 200), ("friction-weighted", "oracle", "paper-table1", 200),
    ("friction-balanced", "random", "paper-table1", 200), ("friction-balanced", "oracle", "paper-table1", 200),
    ("strong-weighted", "random", "paper-table1", 200), ("strong-weighted", "oracle", "paper-table1", 200),
    ("strong-balanced", "random", "paper-table1", 200), ("strong-balanced", "oracle", "paper-table1", 200),
    ("heavy-weighted", "random", "paper-table1", 200), ("heavy-weighted", "oracle", "paper-table1", 200),
    ("sturdy-weighted", "random", "paper-table1", 200), ("sturdy-weighted", "oracle", "paper-table1", 200),
)
"""(joint physics, agent, suite, first N episodes), in the order they run: today's joint and the firm one (whose
friction the oracle's pull can overcome, ``probe_strength.py``) first, then the paper's, then the rest of the causes;
last intermediate frictions (``strong``, ``heavy``, ``sturdy``) between the firm one and the paper's."""

if __name__ == "__main__":
    wanted = sys.argv[1:]
    for preset, agent, suite, limit in STAGES:
        if wanted and preset not in wanted:
            continue
        run_suite(agent, suite, limit=limit, workers=2, out=RUNS / preset, quiet=True, suite_version=1,
                  env_overrides=dict(joint_physics=preset))
        print(preset, agent, suite, "done", flush=True)
