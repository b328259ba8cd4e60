"""The oracle's Table II gate under each joint physics preset given (resumable).

The closed-loop episodes among the first 200 of ``paper-table2`` (v1 seeds): 100 of them, 50 full open, 50 full close.

Run: .venv/bin/python docs/experiments/2026-12-23-joint-physics/gate.py PRESET [PRESET ...]
Writes runs/PRESET/paper-table2/oracle.jsonl beside this file, or under $SWEEP_OUT; its header's ``selection`` says
which episodes it holds.
"""
# ruff: noqa: I001  (sweep first: it makes the imports below this checkout's, as sweep.py runs)
import sys

from sweep import RUNS
from leaderboard.runner import BACKENDS, _append, _open_result_file, episode_kwargs, make_header  # noqa: E402
from leaderboard.suites import load_suite  # noqa: E402

FIRST = 200
SELECTION = "the closed-loop episodes among the first 200"


def gate(preset: str, agent: str = "oracle") -> None:
    """Run ``agent`` on the gate's episodes under ``preset`` into runs/PRESET/paper-table2/AGENT.jsonl."""
    suite, overrides = load_suite("paper-table2", version=1), dict(joint_physics=preset)
    path = RUNS / preset / suite.name / f"{agent}.jsonl"
    header = dict(make_header(agent, {}, suite, FIRST, overrides), selection=SELECTION)
    finished = _open_result_file(path, header)
    todo = [episode_kwargs(spec, overrides) for spec in suite.run_specs(FIRST)
            if spec["closed_loop"] and spec["id"] not in finished]
    BACKENDS["local"](todo, agent, {}, 2, lambda line: _append(path, line))
    print(preset, agent, "gate done", flush=True)


if __name__ == "__main__":
    for name in sys.argv[1:]:
        gate(name)
