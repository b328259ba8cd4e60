"""MPPI iteration rates of two source trees, paired: ``aae bench controller`` of each in turn, in one sitting.

    python docs/experiments/2026-12-24-speed-ratios/paired_controller.py --reference REFERENCE_TREE [--pairs N]

The reference tree is a checkout of another commit (``git worktree add REFERENCE_TREE b7bc352``); both run with this
interpreter, each tree first on its ``PYTHONPATH``, the first of each pair alternating. Prints each tree's it/s per
cell (rollout model, K, state, reaching / interacting) and, per pair, this tree's rate over the reference's.
"""

from __future__ import annotations

import argparse
import re
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parents[3]
LINE = re.compile(r"^(\w+)\s+rollout model, K = +(\d+), .*?: (.*?)\s+\(paper")
CELL = re.compile(r"([a-z ]+?) +([\d.]+) / +([\d.]+)")


def rates(tree: Path, window_s: float) -> dict[tuple, float]:
    """{(model, K, state, mode): it/s} of one ``aae bench controller`` run of ``tree``."""
    command = [sys.executable, "-c", "import sys; from aae.cli import main; main(sys.argv[1:])", "bench", "controller",
               "--seconds", "0.5", "--window", str(window_s)]
    out = subprocess.run(command, cwd=tree, env={"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin"}, check=True,
                         capture_output=True, text=True).stdout
    found = {}
    for line in out.splitlines():
        match = LINE.match(line)
        if match:
            for where, reaching, interacting in CELL.findall(match.group(3)):
                key = (match.group(1), int(match.group(2)), where.strip(", "))
                found[(*key, "reaching")], found[(*key, "interacting")] = float(reaching), float(interacting)
    if not found:
        raise RuntimeError(f"no rates in the output of {tree}:\n{out}")
    return found


def main() -> None:
    """Run the pairs and print each cell."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--reference", required=True, type=Path)
    parser.add_argument("--pairs", type=int, default=3)
    parser.add_argument("--window", type=float, default=1.0, help="seconds each cell is counted over")
    args = parser.parse_args()
    for pair in range(args.pairs):
        order = [HERE, args.reference] if pair % 2 == 0 else [args.reference, HERE]
        measured = {tree: rates(tree, args.window) for tree in order}
        new, old = measured[HERE], measured[args.reference]
        print(f"pair {pair + 1} ({'this tree' if order[0] == HERE else 'reference'} first):")
        for key in sorted(set(new) & set(old)):
            print(f"  {' / '.join(map(str, key)):45s} reference {old[key]:8.1f}  this {new[key]:8.1f}  "
                  f"ratio {new[key] / old[key]:.2f}", flush=True)


if __name__ == "__main__":
    main()
