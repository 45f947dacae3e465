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


class Trainer:
    """One BC set-up (policy, optimizer, regularizer) that can be advanced a few batches at a time."""

    def __init__(self, make_net, obs, act, batch, mode, kind, steps):
        torch.manual_seed(0)
        self.policy = make_net()
        self.opt = torch.optim.AdamW(self.policy.parameters(), lr=1e-3)
        self.reg = SmoothnessRegularizer(kind, eps=EPS, steps=steps, step_size=STEP, init_std=INIT)
        self.gen = torch.Generator().manual_seed(0)
        self.obs, self.act, self.batch, self.mode, self.kind, self.steps = obs, act, batch, mode, kind, steps
        self.seconds = 0.0

    def run(self, start: int, stop: int) -> None:
        """Train on samples ``[start, stop)`` and add the time taken to ``self.seconds``."""
        t0 = time.perf_counter()
        for i in range(start, stop, self.batch):
            x, u = self.obs[i : min(i + self.batch, stop)], self.act[i : min(i + self.batch, stop)]
            if self.mode == "ours":
                out, r = self.reg.terms(self.policy, x, generator=self.gen)
                loss = (out - u).pow(2).sum(1).mean() + r
            else:
                loss = (self.policy(x) - u).pow(2).sum(1).mean() + reference_penalty(
                    self.policy, x, self.steps, self.kind == "sar"
                )
            self.opt.zero_grad(set_to_none=True)
            loss.backward()
            self.opt.step()
        self.seconds += time.perf_counter() - t0


def epoch_times(trainers, n: int, chunk: int) -> list[float]:
    """Seconds per epoch of each trainer, measured in interleaved chunks so that load from other
    processes on the machine falls on all of them alike (the ratios are paired)."""
    for t in trainers:  # warm-up: allocator, thread pool, autograd caches
        t.run(0, min(n, 20 * t.batch))
        t.seconds = 0.0
    for start in range(0, n, chunk):
        for t in trainers:
            t.run(start, min(n, start + chunk))
    return [t.seconds for t in trainers]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--samples", type=int, default=1_500_000)
    ap.add_argument("--batch", type=int, default=1024)
    ap.add_argument("--threads", type=int, default=torch.get_num_threads())
    ap.add_argument("--nets", default="kuka3,kuka7")
    ap.add_argument(
        "--cases", default="none,gaussian,ar1,ar3,sar1,sar3", help="subset of the regularizer cases"
    )
    args = ap.parse_args()
    torch.set_num_threads(args.threads)
    nets = {
        "kuka3": lambda: MLP(9, 3, (64, 64), "tanh"),
        "kuka7": lambda: ResidualMLP(21, 7, 256, "tanh"),
    }
    all_cases = {"none": ("none", 0), "gaussian": ("gaussian", 0), "ar1": ("ar", 1), "ar3": ("ar", 3),
                 "sar1": ("sar", 1), "sar3": ("sar", 3)}  # fmt: skip
    cases = [all_cases[c] for c in args.cases.split(",")]
    print(
        f"# torch {torch.__version__}, {args.threads} threads, {platform.processor() or platform.machine()}"
    )
    print(f"# samples/epoch {args.samples}, batch {args.batch}")
    print(
        "| network | regularizer | ours s/epoch | ours / none | reference s/epoch | reference / none | ours vs reference |"
    )
    print("|---|---|---|---|---|---|---|")
    for name in args.nets.split(","):
        make_net = nets[name]
        probe = make_net()
        gen = torch.Generator().manual_seed(1)
        obs = torch.randn(args.samples, probe.obs_dim, generator=gen)
        act = torch.randn(args.samples, probe.act_dim, generator=gen)
        chunk = 50 * args.batch
        for kind, steps in cases:
            label = kind if kind in ("none", "gaussian") else f"{kind} K={steps}"
            if kind == "none":
                (base,) = epoch_times(
                    [Trainer(make_net, obs, act, args.batch, "ours", "none", 0)], args.samples, chunk
                )
                print(f"| {name} | {label} | {base:.2f} | 1.00 | - | - | - |", flush=True)
                continue
            group = [Trainer(make_net, obs, act, args.batch, "ours", "none", 0),
                     Trainer(make_net, obs, act, args.batch, "ours", kind, steps)]  # fmt: skip
            if kind in ("ar", "sar"):
                group.append(Trainer(make_net, obs, act, args.batch, "reference", kind, steps))
            times = epoch_times(group, args.samples, chunk)
            none_t, ours = times[0], times[1]
            if kind in ("ar", "sar"):
                ref = times[2]
                extra = f"{ref:.2f} | {ref / none_t:.2f} | {ref / ours:.2f}x faster"
            else:
                extra = "- | - | -"
            print(f"| {name} | {label} | {ours:.2f} | {ours / none_t:.2f} | {extra} |", flush=True)


if __name__ == "__main__":
    main()
