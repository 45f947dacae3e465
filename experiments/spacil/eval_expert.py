"""The paper's evaluation of an expert run (Table 1/2 "Expert" rows): mean-action return over 100 episodes
and J over 150 stochastic trajectories (``J`` in normalized units, ``J_raw`` in raw observation units),
written to RUN/eval-final.json (RUN/eval-val-final.json with --split val, as a training's) with its ``split``
(resets of ``gym_episode_seed(split)``; default test).

    python experiments/spacil/eval_expert.py runs/spacil/hopper/expert [EPISODES [J_TRAJECTORIES]] [--split val]
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

from smoothpolicy.algorithms.experts import load_run_policy, run_env_id
from smoothpolicy.algorithms.gail import GAILConfig, evaluate_policy
from smoothpolicy.evaluation import gym_episode_seed
from smoothpolicy.evaluation.splits import check_split
from smoothpolicy.runio import UsageError, atomic_write_json
from smoothpolicy.runs import eval_file_name


def main(run: str, episodes: int = 100, j_trajectories: int = 150, split: str = "test") -> dict:
    check_split(split)
    policy = load_run_policy(run)
    env_id = run_env_id(run)
    res = evaluate_policy(
        policy,
        env_id,
        episodes=episodes,
        j_trajectories=j_trajectories,
        seed=gym_episode_seed(split),
        cfg=GAILConfig(),
    )
    res.update(algorithm="trpo-expert", env_id=env_id, split=split)
    atomic_write_json(Path(run) / eval_file_name("final", split=split), res)
    return res


if __name__ == "__main__":
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("run")
    p.add_argument("episodes", nargs="?", type=int, default=100)
    p.add_argument("j_trajectories", nargs="?", type=int, default=150)
    p.add_argument("--split", default="test", help="test (reported numbers) or val (tuning)")
    a = p.parse_args()
    try:
        print(json.dumps(main(a.run, a.episodes, a.j_trajectories, a.split), indent=2))
    except UsageError as exc:
        raise SystemExit(f"error: {exc}") from None
