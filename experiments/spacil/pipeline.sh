#!/usr/bin/env bash
# expert -> demonstrations -> GAIL and SPaCIL (3 seeds) -> perturb-check, for one environment.
# Usage: experiments/spacil/pipeline.sh ENV EXPERT_STEPS IL_ITERATIONS [SEEDS...]
#   e.g. experiments/spacil/pipeline.sh Hopper-v5 1500000 60 0 1 2
# Writes under runs/spacil/<env>/ (gitignored); skips steps whose outputs already exist.
# One torch thread per job (the machine's 2 cores are shared).
set -euo pipefail
ENV=$1; EXPERT_STEPS=$2; ITERS=$3; shift 3
SEEDS=${*:-0 1 2}
export OMP_NUM_THREADS=1
NAME=$(echo "${ENV%%-*}" | tr '[:upper:]' '[:lower:]')
ROOT=runs/spacil/$NAME
mkdir -p "$ROOT"
[ -f "$ROOT/expert/policy-last.pt" ] || smoothpolicy expert --env "$ENV" --steps "$EXPERT_STEPS" --out "$ROOT/expert" --no-progress
[ -f "$ROOT/demos.npz" ] || smoothpolicy demos "$ROOT/expert" --out "$ROOT/demos.npz" --no-progress
for seed in $SEEDS; do
  for algo in gail spacil; do
    out=$ROOT/$algo-seed$seed
    [ -f "$out/eval-final.json" ] && continue
    resume=""; [ -f "$out/checkpoint.pt" ] && resume="--resume"
    smoothpolicy train "$algo" --env "$ENV" --demos "$ROOT/demos.npz" --preset quick --iterations "$ITERS" \
      --seed "$seed" --out "$out" --no-progress $resume
  done
done
