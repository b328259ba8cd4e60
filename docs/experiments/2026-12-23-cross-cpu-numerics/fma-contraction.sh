#!/usr/bin/env bash
# The C kernels built as shipped (-ffp-contract=off) and with FMA contraction back on, timed in turn, 3 rounds.
here=$(cd "$(dirname "$0")" && pwd)
cd "$here/../../.."
for r in 1 2 3; do
  for cc in cc "$here/cc-contract"; do
    CC=$cc .venv/bin/python -m aae numerics time --parts rollouts pose_network controller episode --repeat 2 \
      --out "${TMPDIR:-/tmp}/fma-$r-$(basename "$cc").json"
  done
done
