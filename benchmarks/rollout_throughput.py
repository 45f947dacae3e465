"""Closed-loop rollout throughput: batched episodes with a policy in the loop vs raw MuJoCo stepping.

For one task (default kuka3-reach, T = 300) and ``--episodes`` episodes (default 100), in the same
process and run:

(a) ``smoothpolicy.sim.rollout.rollout_policy`` with a 64x64 tanh ``ControlPolicy`` (the quick preset's
    network) in the loop: one batched policy call and one ``mujoco.rollout(nstep=1)`` call per step,
    observation building, clipping, divergence checks and cost bookkeeping included;
(b) raw MuJoCo: the same model, one ``MjData`` per episode, a Python loop of ``mj_step`` with fixed
    controls (what (a) does minus the policy and the bookkeeping);
(c) raw MuJoCo in C: ``mujoco.rollout.rollout`` of the same episodes with fixed controls (no Python per step).

Throughput is episode-steps per second; each figure is the best of ``--repeats`` runs (the machine may
be shared). Target: (a) >= 50% of (b).

    python benchmarks/rollout_throughput.py [--task kuka3-reach] [--episodes 100] [--repeats 3]
"""

from __future__ import annotations

import argparse
import os
import platform
import time

import mujoco
import numpy as np
import torch
from mujoco import rollout as mj_rollout

from smoothpolicy.evaluation import numpy_controller
from smoothpolicy.policies import make_policy
from smoothpolicy.sim.model import build_model
from smoothpolicy.sim.rollout import rollout_policy, set_state
from smoothpolicy.tasks import make_task


def raw_python_loop(model, x0s, u, task) -> float:
    datas = [mujoco.MjData(model) for _ in range(len(x0s))]
    for d, x0 in zip(datas, x0s):
        set_state(d, task, x0)
    t0 = time.perf_counter()
    for _ in range(task.T):
        for d in datas:
            d.ctrl[:] = u
            mujoco.mj_step(model, d)
    return time.perf_counter() - t0


def raw_c_rollout(model, x0s, u, task) -> float:
    spec = mujoco.mjtState.mjSTATE_FULLPHYSICS
    d = mujoco.MjData(model)
    states = np.empty((len(x0s), mujoco.mj_stateSize(model, spec)))
    for i, x0 in enumerate(x0s):
        set_state(d, task, x0)
        mujoco.mj_getState(model, d, states[i], spec)
    control = np.broadcast_to(u, (len(x0s), task.T, task.nu)).copy()
    t0 = time.perf_counter()
    mj_rollout.rollout(model, d, states, control)
    return time.perf_counter() - t0


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--task", default="kuka3-reach")
    ap.add_argument("--episodes", type=int, default=100)
    ap.add_argument("--repeats", type=int, default=3)
    args = ap.parse_args()
    torch.set_num_threads(1)
    task = make_task(args.task)
    model = build_model(task)
    rng = np.random.default_rng(0)
    x0s, goals = task.sample_initial_states(args.episodes, rng), task.sample_goals(args.episodes, rng)
    lb, ub = task.control_limits
    policy = make_policy(
        "mlp", task.obs_dim, task.nu, (64, 64), act_low=lb, act_high=ub, generator_seed=0
    ).eval()
    ctrl = numpy_controller(policy)
    u_fixed = 0.1 * ub
    steps = args.episodes * task.T
    best = {"policy": np.inf, "raw_loop": np.inf, "raw_c": np.inf}
    for _ in range(args.repeats):
        t0 = time.perf_counter()
        rollout_policy(task, ctrl, x0s, goals, model=model)
        best["policy"] = min(best["policy"], time.perf_counter() - t0)
        best["raw_loop"] = min(best["raw_loop"], raw_python_loop(model, x0s, u_fixed, task))
        best["raw_c"] = min(best["raw_c"], raw_c_rollout(model, x0s, u_fixed, task))
    rate = {k: steps / v for k, v in best.items()}
    print(f"machine: {platform.processor() or platform.machine()}, {os.cpu_count()} CPUs, load average "
          f"{' '.join(f'{v:.2f}' for v in os.getloadavg())}; mujoco {mujoco.__version__}, torch {torch.__version__}")  # fmt: skip
    print(
        f"task {task.name}, {args.episodes} episodes x T={task.T} = {steps} episode-steps, best of {args.repeats}"
    )
    print(
        f"(a) policy in the loop (rollout_policy): {rate['policy']:>10.0f} steps/s  ({best['policy']:.3f} s)"
    )
    print(
        f"(b) raw mj_step loop, fixed controls:    {rate['raw_loop']:>10.0f} steps/s  ({best['raw_loop']:.3f} s)"
    )
    print(f"(c) raw mujoco.rollout (C), fixed ctrl:  {rate['raw_c']:>10.0f} steps/s  ({best['raw_c']:.3f} s)")
    print(
        f"(a)/(b) = {rate['policy'] / rate['raw_loop']:.0%}   (a)/(c) = {rate['policy'] / rate['raw_c']:.0%}   (target (a)/(b) >= 50%)"
    )


if __name__ == "__main__":
    main()
