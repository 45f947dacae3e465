#!/usr/bin/env bash
# Medium budget (N = 400, 60 epochs per ADMM iteration) for none and SAR, then the MuJoCo comparison.
cd "$(dirname "$0")/.."
for reg in none sar; do
  rm -rf runs/kuka3m-$reg
  smoothpolicy train veronica --task kuka3-reach --reg $reg --preset quick --seed 0 --num-trajectories 400 --epochs 60 --out runs/kuka3m-$reg --no-progress > runs/kuka3m-$reg.log 2>&1
done
smoothpolicy compare runs/kuka3m-none runs/kuka3m-sar --out reports/kuka3-medium > runs/compare-medium.log 2>&1
