"""How hard the oracle pulls on the behaviour suite's side-hinged doors that start closed.

``probe_strength.py``'s measure (the largest torque about the hinge on a door that does not give), beside what the
default's friction holds. The behaviour suite's door-opening episodes of safes and tables (v2: ``sturdy-weighted``),
each capped at 40 simulated seconds. Run: .venv/bin/python docs/experiments/2026-12-23-joint-physics/probe_safes.py
"""
import json
from pathlib import Path

from probe_strength import strongest_push

from leaderboard.suites import load_suite

HERE = Path(__file__).parent

if __name__ == "__main__":
    specs = [s for s in load_suite("behaviour").run_specs()
             if s["task"] == "open" and s["category"] in ("safe", "table") and s["joint_type"] == "revolute"]
    with open(HERE / "probe_safes.jsonl", "w") as handle:
        for spec in specs:
            row = strongest_push(spec)
            print(json.dumps(row), flush=True)
            handle.write(json.dumps(row) + "\n")
