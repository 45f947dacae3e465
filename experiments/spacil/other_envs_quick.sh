#!/usr/bin/env bash
# Walker2d / HalfCheetah at the quick budget (docs/RESULTS.md): TRPO expert (quick preset, 1M steps) ->
# demonstrations (Table 3 counts) -> GAIL and SPaCIL (lambda1 300, lambda2 1: the Hopper quick weights).
# Usage: experiments/spacil/other_envs_quick.sh HalfCheetah-v5 "0 1"
set -euo pipefail
ENV=$1; SEEDS=${2:-0}
export OMP_NUM_THREADS=1
case $ENV in HalfCheetah-v5) ROOT=runs/spacil-cheetah ;; Walker2d-v5) ROOT=runs/spacil-walker ;; *) ROOT=runs/spacil-$ENV ;; esac
mkdir -p "$ROOT"
[ -f "$ROOT/expert/policy-last.pt" ] || smoothpolicy expert --env "$ENV" --preset quick --out "$ROOT/expert" --no-progress
[ -f "$ROOT/demos.npz" ] || smoothpolicy demos "$ROOT/expert" --out "$ROOT/demos.npz" --no-progress
for seed in $SEEDS; do
  [ -f "$ROOT/gail-seed$seed/eval-final.json" ] || smoothpolicy train gail --env "$ENV" --demos "$ROOT/demos.npz" \
    --preset quick --seed "$seed" --out "$ROOT/gail-seed$seed" --no-progress
  [ -f "$ROOT/spacil-l1_300-seed$seed/eval-final.json" ] || smoothpolicy train spacil --env "$ENV" \
    --demos "$ROOT/demos.npz" --preset quick --lambda1 300 --lambda2 1 --seed "$seed" \
    --out "$ROOT/spacil-l1_300-seed$seed" --no-progress
done
