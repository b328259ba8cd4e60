"""Paired training speed: this checkout against a reference commit, on one fixed slice, in one sitting.

Each tree trains the pose module for 2 epochs on the first 300 episodes of the committed ``agent_aware-close`` dataset
(one thread, the default recipe and seed), in turn (reference, this, reference, this, ...); the script prints each
run's epoch times and losses from its ``log.csv``, the training samples per second of each epoch, their ratio pair by
pair, and the largest relative difference of any logged loss between the two trees.

    python docs/experiments/2026-12-24-training-speed/paired_training.py --reference /path/to/worktree [--pairs 2]

The reference is a checkout of another commit (``git worktree add --detach DIR COMMIT``); its clouds are regenerated
from the records where its dataset folder has none.
"""

from __future__ import annotations

import argparse
import csv
import os
import platform
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

HERE = Path(__file__).resolve().parents[3]
DATA = "baselines/affordance/datasets/agent_aware-close"
TRAIN = ("import sys, torch; torch.set_num_threads(1); from baselines.affordance.train import train; "
         "from baselines.affordance.config import TrainConfig; "
         "train([sys.argv[1]], sys.argv[2], TrainConfig(max_epochs=2, data_episodes=300), quiet=True)")
LOSSES = ("train_affordance", "train_orientation", "train_actionability", "train_total", "val_affordance",
          "val_orientation", "val_actionability", "val_total", "val_affordance_auc")


def cpu_model() -> str:
    """The CPU's model name, from /proc/cpuinfo."""
    for line in Path("/proc/cpuinfo").read_text().splitlines():
        if line.startswith("model name"):
            return line.split(":", 1)[1].strip()
    return platform.processor()


def run(tree: Path, out: Path) -> list[dict]:
    """Train in ``tree`` into ``out``; its log rows."""
    environment = {**os.environ, "PYTHONPATH": str(tree), "OMP_NUM_THREADS": "1"}
    subprocess.run([sys.executable, "-c", TRAIN, str(tree / DATA), str(out)], cwd=tree, env=environment, check=True)
    with open(out / "log.csv") as log:
        return [{key: float(value) for key, value in row.items()} for row in csv.DictReader(log)]


def samples(tree: Path, out: Path) -> int:
    """The training samples a run in ``out`` went through, from its last checkpoint."""
    import torch

    return int(torch.load(out / "last.pt", weights_only=True)["samples"]["training"])


def main() -> None:
    """Run the pairs and print each pair's rates and losses."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference", type=Path, required=True, help="a checkout of the reference commit")
    parser.add_argument("--pairs", type=int, default=2)
    args = parser.parse_args()
    print(f"CPU: {cpu_model()}; {os.cpu_count()} cores; this tree {HERE}, reference {args.reference.resolve()}")
    logs = {"reference": [], "this": []}
    with tempfile.TemporaryDirectory() as scratch:
        for pair in range(args.pairs):
            for name, tree in (("reference", args.reference.resolve()), ("this", HERE)):
                out = Path(scratch) / f"{name}-{pair}"
                rows = run(tree, out)
                count = samples(tree, out)
                logs[name].append((rows, count))
                seconds = [row["seconds"] for row in rows]
                print(f"{name} run {pair + 1}: {count} training samples; epoch seconds "
                      f"{', '.join(f'{s:.1f}' for s in seconds)}; samples/s "
                      f"{', '.join(f'{count / s:.2f}' for s in seconds)}", flush=True)
    ratios = [ref_row["seconds"] / this_row["seconds"]
              for (ref_rows, _), (this_rows, _) in zip(logs["reference"], logs["this"], strict=True)
              for ref_row, this_row in zip(ref_rows, this_rows, strict=True)]
    print(f"samples per second, this / reference, pair by pair: {', '.join(f'{r:.2f}' for r in ratios)} "
          f"(median {statistics.median(ratios):.2f})")
    worst = max(abs(this_row[key] - ref_row[key]) / abs(ref_row[key])
                for (ref_rows, _), (this_rows, _) in zip(logs["reference"], logs["this"], strict=True)
                for ref_row, this_row in zip(ref_rows, this_rows, strict=True) for key in LOSSES)
    print(f"largest relative difference of a logged loss (either epoch, every pair): {worst:.2e}")
    for key in LOSSES:
        print(f"  {key}: reference {[round(row[key], 5) for row in logs['reference'][0][0]]}, "
              f"this {[round(row[key], 5) for row in logs['this'][0][0]]}")


if __name__ == "__main__":
    main()
