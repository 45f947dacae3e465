"""How far an Ant-v5 policy walks: the torso's forward (x) displacement and the episode length of its mean
action on the test split's first resets (2·10⁶ + k), for run folders of ``reproduce spacil-ant``.

The return alone cannot tell an Ant that walks from one that stands still (Ant-v5 pays 1 per step for staying
healthy), so the Ant page of docs/RESULTS.md reports this beside it. Writes one JSON (per run: displacements,
lengths, their means) and prints a line per run::

    OMP_NUM_THREADS=1 python experiments/spacil/ant_displacement.py RUN [RUN ...] --episodes 20 --out FILE.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np


def displacement(run: str, episodes: int) -> dict:
    import gymnasium as gym
    import torch

    from smoothpolicy.evaluation.splits import gym_episode_seed
    from smoothpolicy.policies import load_policy

    # not sim.gym_utils.run_episodes: Ant-v5's observation leaves out the torso's x, and run_episodes keeps
    # observations, not the simulator state this needs
    policy = load_policy(run)  # forward = the mean action clipped to the limits (the evaluation action)
    env = gym.make("Ant-v5")
    xs, lengths = [], []
    for k in range(episodes):
        obs, _ = env.reset(seed=gym_episode_seed("test") + k)
        x0, n = float(env.unwrapped.data.qpos[0]), 0
        while True:
            with torch.no_grad():
                act = policy(torch.as_tensor(obs, dtype=torch.float32)[None])[0].numpy()
            obs, _, terminated, truncated, _ = env.step(act)
            n += 1
            if terminated or truncated:
                break
        xs.append(float(env.unwrapped.data.qpos[0]) - x0)
        lengths.append(n)
    env.close()
    return {"run": run, "x_displacement": xs, "lengths": lengths,
            "x_displacement_mean": float(np.mean(xs)), "length_mean": float(np.mean(lengths))}  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+")
    ap.add_argument("--episodes", type=int, default=20)
    ap.add_argument("--out", required=True)
    args = ap.parse_args()
    rows = []
    for run in args.runs:
        row = displacement(run, args.episodes)
        rows.append(row)
        print(f"{run}: x displacement {row['x_displacement_mean']:.2f} m, length {row['length_mean']:.0f}")
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    Path(args.out).write_text(json.dumps({"episodes": args.episodes, "rows": rows}, indent=1))


if __name__ == "__main__":
    main()
