#!/usr/bin/env bash
# aae train starts from every committed dataset under each setting; the clouds are regenerated under each
cd "$(dirname "$0")/../../.."
D=baselines/affordance/datasets
for s in "X=pinned" "ATEN_CPU_CAPABILITY=default NPY_DISABLE_CPU_FEATURES=X86_V3" "ATEN_CPU_CAPABILITY=avx2 NPY_DISABLE_CPU_FEATURES=X86_V3"; do
  echo "== $s"
  rm -rf $D/*/clouds
  out=${TMPDIR:-/tmp}/aae-train-check/$(echo $s | tr ' =' '__')
  rm -rf $out
  for name in agent_aware-close ee_aware-close ee_aware-open; do
    env $s .venv/bin/python -m aae train --data $D/$name --out $out/$name --epochs 1 --points 256 --data-episodes 100 2>&1 | grep -E "epoch 1|error|Error" | head -3
  done
  env $s .venv/bin/python -m aae train --data $D/vat_mart-close $D/vat_mart-open --out $out/vat_mart --epochs 1 --points 256 --data-episodes 100 --model vatmart 2>&1 | grep -E "epoch 1|error|Error" | head -3
done
