"""Seconds per epoch of the VERONICA policy update with 1 and 2 torch threads (same run, same data).

The papers' policies are tiny (2x8 to 3x256); on a small CPU, intra-op threading costs more in
synchronization than it gains, which is why ``VeronicaConfig.torch_threads`` defaults to 1.

    python benchmarks/policy_fit_threads.py --task cartpole-swingup --hidden 8,8 --points 18000
    python benchmarks/policy_fit_threads.py --task kuka3-reach --hidden 64,64 --points 60000
"""

from __future__ import annotations

import argparse
import os
import time

import torch

from smoothpolicy.algorithms.policy_fit import FitConfig, fit_policy
from smoothpolicy.policies import make_policy
from smoothpolicy.tasks import make_task


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--task", default="cartpole-swingup")
    ap.add_argument("--hidden", default="8,8")
    ap.add_argument("--points", type=int, default=18000)
    ap.add_argument("--epochs", type=int, default=2)
    ap.add_argument("--regs", default="none,sar")
    args = ap.parse_args()
    task = make_task(args.task)
    hidden = tuple(int(h) for h in args.hidden.split(","))
    gen = torch.Generator().manual_seed(0)
    X = torch.randn(args.points, task.nx, generator=gen)
    U = torch.randn(args.points, task.nu, generator=gen)
    G = torch.randn(args.points, task.nq, generator=gen)
    print(
        f"# {args.task}, hidden {hidden}, {args.points} points, batch 256, load average {os.getloadavg()[0]:.1f}"
    )
    print("| regularizer | 1 thread s/epoch | 2 threads s/epoch | 2 threads / 1 thread |")
    print("|---|---|---|---|")
    for reg in args.regs.split(","):
        times = {}
        for threads in (1, 2, 1, 2):  # alternate, keep the second measurement of each (warm)
            torch.set_num_threads(threads)
            policy = make_policy("mlp", task.obs_dim, task.nu, hidden, generator_seed=0)
            start = time.perf_counter()
            fit_policy(task, policy, X, U, G, FitConfig(reg=reg, epochs=args.epochs), generator=gen)
            times[threads] = (time.perf_counter() - start) / args.epochs
        print(f"| {reg} | {times[1]:.2f} | {times[2]:.2f} | {times[2] / times[1]:.1f}x |", flush=True)


if __name__ == "__main__":
    main()
