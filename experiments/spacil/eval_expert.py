"""The paper's evaluation of an expert run (Table 1/2 "Expert" rows): mean-action return over 100 episodes
and J over 150 stochastic trajectories, written to RUN/eval-final.json.

    python experiments/spacil/eval_expert.py runs/spacil/hopper/expert
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

from smoothpolicy.algorithms.experts import load_run_policy, run_env_id
from smoothpolicy.algorithms.gail import GAILConfig, evaluate_policy
from smoothpolicy.runio import atomic_write_json


def main(run: str, episodes: int = 100, j_trajectories: int = 150) -> None:
    policy = load_run_policy(run)
    env_id = run_env_id(run)
    res = evaluate_policy(
        policy, env_id, episodes=episodes, j_trajectories=j_trajectories, seed=2 * 10**6, cfg=GAILConfig()
    )
    res.update(algorithm="trpo-expert", env_id=env_id)
    atomic_write_json(Path(run) / "eval-final.json", res)
    print(json.dumps(res, indent=2))


if __name__ == "__main__":
    main(sys.argv[1], *[int(a) for a in sys.argv[2:]])
