#!/bin/bash
# usage: BEFORE=<checkout of the code before> AFTER=<this checkout> docs/experiments/2026-12-24-speed-ratios/before_after.sh
# (the before checkout given this commit's bench code: agent_aware_envs/cli.py and baselines/affordance/cli.py)
# before ($BEFORE: HEAD without the change) and after ($AFTER), alternating
PY=${PY:-$PWD/.venv/bin/python}  # run from the repository root; BEFORE and AFTER: two checkouts
run() { (cd $1 && PYTHONPATH=$1 $PY -c "import sys; from aae.cli import main; main(sys.argv[1:])" "${@:2}"); }
for i in 1 2; do
  for t in $BEFORE $AFTER; do echo "== $t profile"; run $t bench profile --seconds 20 2>&1 | grep -v Warn | tail -28; done
  for t in $BEFORE $AFTER; do echo "== $t env"; run $t bench env --steps 500 2>&1 | tail -1; done
done
echo "== $AFTER affordance"; run $AFTER bench affordance --episodes 10 2>&1 | tail -6
