"""Reacher-v5's do-nothing policy against the committed quick GAIL/SPaCIL runs (issue 17 item 3).

The normalized score's 0 is a uniformly random policy, whose control cost dominates Reacher's return; a policy
that always outputs the zero action pays no control cost. This script runs that policy on the same test resets
as the committed evaluations (``docs/reproduce/spacil-table1-quick-reacher60/evals/reacher-*-seed*.json``'s
``reset_seeds``) and val's, scores it with the report's R_expert and R_random, and gives each method's return
minus the zero policy's, paired by reset within a seed, averaged per seed, with a 95 % percentile-bootstrap
interval over the seeds (the project's `bootstrap_ci`, 10,000 resamples). Since session 10 the
`spacil-table1` report computes the same floor itself (`zero_action_return`, `gain_over_reference`); this
script is kept for the 60-iteration page it was run on.

    OMP_NUM_THREADS=1 python experiments/spacil/reacher_zero_action.py \\
        docs/reproduce/spacil-table1-quick-reacher60 \\
        --out docs/reproduce/spacil-table1-quick-reacher60/reacher-zero-action.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from smoothpolicy.evaluation.splits import gym_episode_seed
from smoothpolicy.evaluation.stats import bootstrap_ci
from smoothpolicy.runio import atomic_write_json
from smoothpolicy.sim.gym_utils import run_episodes

ENV = "Reacher-v5"


def zero_action_returns(reset_seeds: list[int]) -> np.ndarray:
    """The zero action's return from each of ``reset_seeds`` (consecutive, as every split's are)."""
    if reset_seeds != list(range(reset_seeds[0], reset_seeds[0] + len(reset_seeds))):
        raise SystemExit("the evaluations' resets are not consecutive; run_episodes needs a base seed")
    returns = run_episodes(
        lambda obs: torch.zeros(obs.shape[0], 2), ENV, len(reset_seeds), seed=reset_seeds[0]
    )
    return np.asarray(returns.returns, dtype=float)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("report", type=Path, help="a spacil-table1 report folder (imitation.json, evals/)")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    torch.set_num_threads(1)

    reacher = next(
        r for r in json.loads((args.report / "imitation.json").read_text()) if r["env"] == "Reacher"
    )
    r_expert, r_random = reacher["expert_return"], reacher["random_return"]
    evals = {
        f.stem: json.loads(f.read_text())
        for f in sorted((args.report / "evals").glob("reacher-*-seed*.json"))
        if "expert" not in f.stem
    }
    resets = next(iter(evals.values()))["reset_seeds"]
    if any(e["reset_seeds"] != resets for e in evals.values()) or reacher["random"]["reset_seeds"] != resets:
        raise SystemExit("the evaluations do not share their test resets")
    zero = zero_action_returns(resets)
    val_resets = list(range(gym_episode_seed("val"), gym_episode_seed("val") + len(resets)))
    zero_val = zero_action_returns(val_resets)

    out: dict = {
        "env_id": ENV,
        "policy": "zero action",
        "test": {
            "reset_seeds": resets,
            "returns": zero.tolist(),
            "return_mean": float(zero.mean()),
            "return_std": float(zero.std()),
            "normalized_score": float((zero.mean() - r_random) / (r_expert - r_random)),
        },
        "val": {
            "reset_seeds": val_resets,
            "returns": zero_val.tolist(),
            "return_mean": float(zero_val.mean()),
            "return_std": float(zero_val.std()),
        },
        "R_expert": r_expert,
        "R_random": r_random,
        "methods": {},
    }
    for method in ("gail", "spacil"):
        runs = {e["seed"]: e for k, e in evals.items() if k.startswith(f"reacher-{method}-")}
        seeds = sorted(runs)
        per_seed = np.asarray([float(np.mean(np.asarray(runs[s]["returns"]) - zero)) for s in seeds])
        out["methods"][method] = {
            "seeds": seeds,
            "minus_zero_per_seed": per_seed.tolist(),
            "minus_zero_mean": float(per_seed.mean()),
            "minus_zero_ci95": bootstrap_ci(per_seed, "task_error_mean"),  # a plain mean's interval
        }
    atomic_write_json(args.out, out)
    print(json.dumps({k: v for k, v in out.items() if k not in ("test", "val")}, indent=1))
    for split in ("test", "val"):
        print(
            f"zero action, {split}:",
            {k: v for k, v in out[split].items() if k not in ("returns", "reset_seeds")},
        )


if __name__ == "__main__":
    main()
