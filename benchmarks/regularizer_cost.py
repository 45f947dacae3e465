"""Seconds per epoch of behaviour cloning with each smoothness regularizer, as ratios to no regularizer.

Networks of VERONICA Appendix D: kuka3 (9 -> 64 -> 64 -> 3 MLP) and kuka7 (21 -> 256x3 residual -> 7).
For every regularizer kind (none, gaussian, ar K=1/3, sar K=1/3) one epoch of BC over ``--samples``
random samples is timed with ``smoothpolicy.smoothness.SmoothnessRegularizer``, and, for ar and sar, with
a straightforward reference a user would write (separate clean and perturbed forward passes; δ recomputed
with plain autograd each step). All ratios are against ``none`` measured in the same run.

    python benchmarks/regularizer_cost.py                  # 1.5M samples, as the issue asks
    python benchmarks/regularizer_cost.py --samples 100000 # a quick look
"""

from __future__ import annotations

import argparse
import platform
import time

import torch
from torch import nn

from smoothpolicy.policies import MLP, ResidualMLP
from smoothpolicy.smoothness import SmoothnessRegularizer, project

EPS, STEP, INIT = 5e-3, 5e-3, 1e-3


def reference_penalty(policy: nn.Module, x: torch.Tensor, steps: int, unroll: bool) -> torch.Tensor:
    """What a user would write: clean output recomputed, δ by plain autograd, no shared forward."""
    target = policy(x) if unroll else policy(x).detach()
    delta = torch.randn_like(x) * INIT
    delta = project(delta, EPS)
    for _ in range(steps):
        if not unroll:
            delta = delta.detach()
        delta.requires_grad_(True)
        r = (policy(x + delta) - target).pow(2).sum()
        (g,) = torch.autograd.grad(r, delta, create_graph=unroll)
        delta = project(delta + STEP * g, EPS)
    if not unroll:
        delta = delta.detach()
    return (policy(x + delta) - policy(x)).pow(2).sum(1).mean()


def run_epoch(policy, obs, act, batch, mode, kind, steps):
    opt = torch.optim.AdamW(policy.parameters(), lr=1e-3)
    reg = SmoothnessRegularizer(kind, eps=EPS, steps=steps, step_size=STEP, init_std=INIT)
    gen = torch.Generator().manual_seed(0)
    start = time.perf_counter()
    for i in range(0, obs.shape[0], batch):
        x, u = obs[i : i + batch], act[i : i + batch]
        if mode == "ours":
            out, r = reg.terms(policy, x, generator=gen)
            loss = (out - u).pow(2).sum(1).mean() + r
        else:
            loss = (policy(x) - u).pow(2).sum(1).mean() + reference_penalty(policy, x, steps, kind == "sar")
        opt.zero_grad(set_to_none=True)
        loss.backward()
        opt.step()
    return time.perf_counter() - start


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=1_500_000)
    ap.add_argument("--batch", type=int, default=1024)
    ap.add_argument("--threads", type=int, default=torch.get_num_threads())
    ap.add_argument("--nets", default="kuka3,kuka7")
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    nets = {
        "kuka3": lambda: MLP(9, 3, (64, 64), "tanh"),
        "kuka7": lambda: ResidualMLP(21, 7, 256, "tanh"),
    }
    cases = [("none", 0), ("gaussian", 0), ("ar", 1), ("ar", 3), ("sar", 1), ("sar", 3)]
    print(
        f"# torch {torch.__version__}, {args.threads} threads, {platform.processor() or platform.machine()}"
    )
    print(f"# samples/epoch {args.samples}, batch {args.batch}")
    print(
        "| network | regularizer | ours s/epoch | ours / none | reference s/epoch | reference / none | ours vs reference |"
    )
    print("|---|---|---|---|---|---|---|")
    for name in args.nets.split(","):
        torch.manual_seed(0)
        policy = nets[name]()
        obs = torch.randn(args.samples, policy.obs_dim)
        act = torch.randn(args.samples, policy.act_dim)
        for kind, steps in cases:  # warm-up: allocator, thread pool, autograd caches
            run_epoch(policy, obs[: 20 * args.batch], act[: 20 * args.batch], args.batch, "ours", kind, steps)
        base = run_epoch(policy, obs, act, args.batch, "ours", "none", 0)
        for kind, steps in cases:
            label = kind if kind in ("none", "gaussian") else f"{kind} K={steps}"
            ours = base if kind == "none" else run_epoch(policy, obs, act, args.batch, "ours", kind, steps)
            if kind in ("ar", "sar"):
                ref = run_epoch(policy, obs, act, args.batch, "reference", kind, steps)
                extra = f"{ref:.2f} | {ref / base:.2f} | {ref / ours:.2f}x faster"
            else:
                extra = "- | - | -"
            print(f"| {name} | {label} | {ours:.2f} | {ours / base:.2f} | {extra} |", flush=True)


if __name__ == "__main__":
    main()
