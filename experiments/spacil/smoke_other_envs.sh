#!/usr/bin/env bash
# A smoke-scale run of expert -> demos -> GAIL -> SPaCIL on Walker2d, HalfCheetah and Ant: it shows the
# pipeline runs on these environments, not what the methods reach (budgets far below the paper's).
# Usage: experiments/spacil/smoke_other_envs.sh EXPERT_STEPS IL_ITERATIONS
set -euo pipefail
EXPERT_STEPS=${1:-20000}; ITERS=${2:-4}
export OMP_NUM_THREADS=1
for ENV in Walker2d-v5 HalfCheetah-v5 Ant-v5; do
  NAME=$(echo "${ENV%%-*}" | tr '[:upper:]' '[:lower:]')
  ROOT=runs/spacil-smoke/$NAME
  mkdir -p "$ROOT"
  [ -f "$ROOT/expert/policy-last.pt" ] || smoothpolicy expert --env "$ENV" --steps "$EXPERT_STEPS" --out "$ROOT/expert" --no-progress
  [ -f "$ROOT/demos.npz" ] || smoothpolicy demos "$ROOT/expert" --out "$ROOT/demos.npz" --no-progress
  for algo in gail spacil; do
    [ -f "$ROOT/$algo-seed0/eval-final.json" ] || smoothpolicy train "$algo" --env "$ENV" --demos "$ROOT/demos.npz" \
      --preset quick --iterations "$ITERS" --seed 0 --out "$ROOT/$algo-seed0" --no-progress \
      --set final_eval_episodes=10 --set j_trajectories=10
  done
done
