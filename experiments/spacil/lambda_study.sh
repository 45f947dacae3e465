#!/usr/bin/env bash
# SPaCIL weight study on Hopper at the quick budget (docs/RESULTS.md, "The SPaCIL weights on Hopper").
# Usage: experiments/spacil/lambda_study.sh "300 1000" "0 1 2"
# Needs the demonstrations of experiments/spacil/pipeline.sh (runs/spacil/hopper/demos.npz); the GAIL runs of
# that pipeline (same seeds) are the reference. Skips finished runs, resumes interrupted ones.
set -euo pipefail
L1S=${1:-"300 1000"}; SEEDS=${2:-"0 1 2"}
export OMP_NUM_THREADS=1
for l1 in $L1S; do
  for seed in $SEEDS; do
    out=runs/spacil-lambda/hopper-l1_${l1}-l2_1-seed$seed
    [ -f "$out/eval-final.json" ] && continue
    resume=""; [ -f "$out/checkpoint.pt" ] && resume="--resume"
    smoothpolicy train spacil --env Hopper-v5 --demos runs/spacil/hopper/demos.npz --preset quick \
      --iterations 100 --lambda1 "$l1" --lambda2 1 --seed "$seed" --out "$out" --no-progress $resume
  done
done
