#!/bin/bash
# The order this session's runs were queued in: gates and sweep stages, one after another, from a frozen worktree.
# Run: cd WORKTREE && SWEEP_OUT=DIR bash docs/experiments/2026-12-23-joint-physics/queue.sh
set -e
here=docs/experiments/2026-12-23-joint-physics
py=${PYTHON:-.venv/bin/python}
$py $here/gate.py calibrated-balanced
$py $here/sweep.py strong-weighted
$py $here/gate.py strong-weighted firm-weighted
# restarted here (the runs resume): an intermediate friction between strong and the paper's, then the rest
$py $here/sweep.py heavy-weighted
$py $here/gate.py heavy-weighted
# restarted here: a friction between strong and heavy, the paper's own joint through the gate, then the rest
$py $here/sweep.py sturdy-weighted
$py $here/gate.py sturdy-weighted paper-weighted
for p in paper-balanced strong-balanced friction-weighted friction-balanced calibrated-weighted damping-weighted damping-balanced; do
  $py $here/sweep.py $p
done
