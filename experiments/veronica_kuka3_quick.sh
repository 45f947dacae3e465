#!/usr/bin/env bash
# VERONICA issue-4 measurement: the kuka3-reach `quick` preset with each regularizer (seed 0), one after
# the other, then a table of Q_BC per ADMM iteration and the final policies' task error on the TO model.
#   bash experiments/veronica_kuka3_quick.sh            # writes runs/kuka3-{none,gaussian,ar,sar}
set -euo pipefail
cd "$(dirname "$0")/.."
for reg in none gaussian ar sar; do
  if [ -f "runs/kuka3-$reg/eval-model.json" ]; then continue; fi   # finished already
  rm -rf "runs/kuka3-$reg.partial"
  start=$(date +%s)
  smoothpolicy train veronica --task kuka3-reach --reg "$reg" --preset quick --seed 0 \
    --out "runs/kuka3-$reg.partial" --no-progress | tee "runs/kuka3-$reg.log"
  echo "wall $(( $(date +%s) - start )) s" | tee -a "runs/kuka3-$reg.log"
  rm -rf "runs/kuka3-$reg" && mv "runs/kuka3-$reg.partial" "runs/kuka3-$reg"
done
python experiments/summarize_veronica.py runs/kuka3-none runs/kuka3-gaussian runs/kuka3-ar runs/kuka3-sar
