"""Environment steps per second of GAIL and SPaCIL training vs sb3-contrib TRPO's own training.

All three train on the same environment in the same process, one after another, with the same
TRPO hyperparameters (batch, environment copies, γ, GAE λ, KL bound, CG iterations and damping,
critic epochs / minibatch / learning rate, 400-300 policy and 100-100 value networks, tanh,
observation normalization). Steps per second = environment steps / wall-clock seconds of the whole
training call (sampling + all updates; our runs' periodic evaluation is switched off).

    python benchmarks/imitation_throughput.py --env Hopper-v5 --iterations 6 --threads 1

Targets (issue 6): SPaCIL >= 0.8x and GAIL >= 1.0x sb3-contrib TRPO's steps per second.
Without --demos, six episodes of a random policy stand in for demonstrations (the cost of an
iteration does not depend on who produced them).
"""

from __future__ import annotations

import argparse
import json
import platform
import shutil
import tempfile
import time
from dataclasses import replace
from pathlib import Path

import numpy as np
import torch


def _random_demos(env_id: str, path: Path) -> str:
    from smoothpolicy.datasets import DemonstrationDataset
    from smoothpolicy.sim.gym_utils import env_info, run_episodes

    info = env_info(env_id)
    gen = torch.Generator().manual_seed(0)
    ep = run_episodes(
        lambda o: torch.zeros(o.shape[0], info.act_dim),
        env_id,
        6,
        0,
        noise_std=torch.full((info.act_dim,), 0.3),
        generator=gen,
    )
    DemonstrationDataset(
        observations=np.concatenate(ep.obs),
        actions=np.concatenate(ep.act),
        returns=ep.returns,
        lengths=ep.lengths,
        env_id=env_id,
        env_version={},
        seed=0,
        source="random policy (benchmark stand-in)",
    ).save(path)
    return str(path)


def _ours(cfg, out: Path) -> float:
    from smoothpolicy.algorithms.gail import train

    t0 = time.perf_counter()
    train(cfg, out, progress=False)
    return cfg.trpo.iterations * cfg.trpo.batch_size / (time.perf_counter() - t0)


def _sb3(tc, steps: int) -> float:
    from smoothpolicy.algorithms.trpo import sb3_reference

    model, _ = sb3_reference(tc)
    t0 = time.perf_counter()
    model.learn(total_timesteps=steps)
    return model.num_timesteps / (time.perf_counter() - t0)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--env", default="Hopper-v5")
    ap.add_argument("--demos", default=None, help="demonstration file (default: random-policy stand-in)")
    ap.add_argument("--iterations", type=int, default=6, help="iterations of each run")
    ap.add_argument("--batch-size", type=int, default=5000)
    ap.add_argument("--threads", type=int, default=1, help="torch threads for all three")
    ap.add_argument("--json", default=None, help="also write the results here")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)

    from smoothpolicy.algorithms.gail import gail_preset

    tmp = Path(tempfile.mkdtemp(prefix="imitation-throughput-"))
    try:
        demos = args.demos or _random_demos(args.env, tmp / "demos.npz")
        results = {}
        for name, smooth in (("gail", False), ("spacil", True)):
            cfg = gail_preset("quick", args.env, smooth=smooth, demos=demos)
            cfg = replace(
                cfg,
                trpo=replace(
                    cfg.trpo, iterations=args.iterations, batch_size=args.batch_size, eval_every=10**6
                ),
                final_eval_episodes=0,
            )
            # eval_every > iterations still evaluates once at the last iteration; it is part of the cost.
            results[name] = _ours(cfg, tmp / name)
            tc = cfg.trpo
        results["sb3_trpo"] = _sb3(tc, args.iterations * args.batch_size)
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    report = {
        "env": args.env,
        "iterations": args.iterations,
        "batch_size": args.batch_size,
        "threads": args.threads,
        "machine": f"{platform.processor() or platform.machine()}, {torch.get_num_threads()} torch thread(s)",
        "steps_per_second": results,
        "gail_over_sb3": results["gail"] / results["sb3_trpo"],
        "spacil_over_sb3": results["spacil"] / results["sb3_trpo"],
    }
    print(json.dumps(report, indent=2))
    if args.json:
        Path(args.json).write_text(json.dumps(report, indent=2) + "\n")


if __name__ == "__main__":
    main()
