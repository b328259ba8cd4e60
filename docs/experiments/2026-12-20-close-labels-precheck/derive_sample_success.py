"""Add the env's sample success to the first 100 label-bench pairs, which were recorded before the bench kept it.

Those episodes ran to the env's sample success or to the window's end, so a run's sample success is its motion over
the episode reaching 5 deg toward the target (``moved_deg``). On the next 200 poses, which recorded both
(``pairs-after-200.jsonl``), that rule and the recorded sample success agree in all 400 runs; this script checks it
again before it writes.

Run from the repository root: python docs/experiments/2026-12-20-close-labels-precheck/derive_sample_success.py
"""

import json
from pathlib import Path

from agent_aware_envs.protocols import MOVED_THRESHOLD_DEG

HERE = Path(__file__).parent


def rows(name):
    """The pairs of the bench file ``name`` beside this script."""
    return [json.loads(line) for line in (HERE / name).read_text().splitlines() if line.strip()]


recorded = rows("pairs-after-200.jsonl")
assert all((moved >= MOVED_THRESHOLD_DEG) == success
           for row in recorded for moved, success in zip(row["moved_deg"], row["sample_success"], strict=True))
derived = [dict(row, sample_success=[moved >= MOVED_THRESHOLD_DEG for moved in row["moved_deg"]])
           for row in rows("pairs-interact10.jsonl")]
(HERE / "pairs-interact10-sample-success.jsonl").write_text("".join(json.dumps(row) + "\n" for row in derived))
