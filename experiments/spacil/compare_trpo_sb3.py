"""Our TRPO vs sb3-contrib's TRPO at equal budget and hyperparameters (issue 6 reference check).

For each seed: train ours (``smoothpolicy.algorithms.trpo.train``) and sb3-contrib's ``TRPO`` with the
same batch, environment copies, γ, GAE λ, KL bound, CG iterations/damping, line search, critic
epochs/minibatch/learning rate, 400-300 / 100-100 tanh networks, log-std 0 and observation
normalization; then evaluate both policies' mean action on the same ``--eval-episodes`` seeded episodes.

    python experiments/spacil/compare_trpo_sb3.py --env Hopper-v5 --iterations 50 --seeds 0 1 --out runs/trpo-vs-sb3
"""

from __future__ import annotations

import argparse
import json
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch


def evaluate(act_fn, env_id: str, episodes: int) -> tuple[float, float]:
    from smoothpolicy.sim.gym_utils import run_episodes

    ep = run_episodes(act_fn, env_id, episodes, seed=10**7)
    return float(ep.returns.mean()), float(ep.returns.std())


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="Hopper-v5")
    ap.add_argument("--iterations", type=int, default=50)
    ap.add_argument("--batch-size", type=int, default=5000)
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1])
    ap.add_argument("--eval-episodes", type=int, default=10)
    ap.add_argument("--threads", type=int, default=1)
    ap.add_argument("--out", default="runs/trpo-vs-sb3")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    from smoothpolicy.algorithms.trpo import sb3_reference, train, trpo_preset
    from smoothpolicy.policies import load_policy_file

    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    rows = []
    for seed in args.seeds:
        tc = trpo_preset("quick", args.env, seed=seed)
        tc = replace(
            tc, iterations=args.iterations, batch_size=args.batch_size, eval_every=10**6, eval_episodes=1
        )
        t0 = time.perf_counter()
        run = train(
            tc,
            out / f"ours-seed{seed}",
            resume=(out / f"ours-seed{seed}" / "checkpoint.pt").exists(),
            progress=False,
        )
        t_ours = time.perf_counter() - t0
        ours = load_policy_file(run / "policy-last.pt")
        r_ours = evaluate(lambda o, p=ours: p(o), args.env, args.eval_episodes)

        model, env = sb3_reference(tc, seed=seed)
        t0 = time.perf_counter()
        model.learn(total_timesteps=tc.iterations * tc.batch_size)
        t_sb3 = time.perf_counter() - t0
        env.training = False

        def sb3_act(o: torch.Tensor, model=model, env=env) -> torch.Tensor:
            obs = env.normalize_obs(o.double().numpy())
            act, _ = model.predict(obs, deterministic=True)
            return torch.as_tensor(np.asarray(act), dtype=torch.float32)

        r_sb3 = evaluate(sb3_act, args.env, args.eval_episodes)
        row = {
            "seed": seed,
            "env_steps": tc.iterations * tc.batch_size,
            "ours_return": r_ours,
            "sb3_return": r_sb3,
            "ours_seconds": t_ours,
            "sb3_seconds": t_sb3,
        }
        print(json.dumps(row), flush=True)
        rows.append(row)
        (out / "summary.json").write_text(json.dumps({"env": args.env, "rows": rows}, indent=2) + "\n")


if __name__ == "__main__":
    main()
