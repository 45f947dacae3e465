"""The behaviour-cloning warm start alone: the policy a warm-started GAIL/SPaCIL run starts from (its
iteration 0), evaluated as the run's final policy is (return over 100 episodes, J over 150 trajectories) on a
split, so a warm-started run can be set beside the imitation it began with (docs/TUNING.md, "GAIL's warm start
on Reacher").

    python experiments/spacil/bc_only.py RUN [RUN ...] --split val --out DIR

Each RUN is a finished warm-started run folder: its ``config.json`` gives the generator (environment, seed,
networks, ``log_std_init``) and the warm start (``bc_epochs``, ``bc_lr``, ``bc_batch``); the policy is built
with the run's seed as training builds it and warmed on the run's demonstrations, and the run's first
``metrics.jsonl`` record is checked to hold the same errors (``bc_mse_before``, ``bc_mse_after``), so the
policy evaluated is the run's own iteration 0. Writes ``DIR/<run>-bc.json`` per run and ``DIR/summary.json``:
each run's final evaluation on the split (``eval-final.json`` or ``eval-val-final.json``) against its warm
start, and the pooled difference run − warm start paired by reset (95 % percentile-bootstrap interval).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np
import torch

from smoothpolicy.algorithms.gail import GAILConfig, bc_warm_start, evaluate_policy, load_demonstrations
from smoothpolicy.algorithms.trpo import TRPOConfig, build_actor_critic
from smoothpolicy.evaluation.splits import check_split, gym_episode_seed
from smoothpolicy.evaluation.stats import paired_difference
from smoothpolicy.runio import atomic_write_json
from smoothpolicy.runs import eval_file_name
from smoothpolicy.sim.gym_utils import env_info


def _tuples(d: dict) -> dict:
    return {k: tuple(v) if isinstance(v, list) else v for k, v in d.items()}


def run_config(run: Path) -> GAILConfig:
    """The GAIL/SPaCIL config of a run folder's ``config.json`` (JSON lists back to tuples)."""
    d = json.loads((run / "config.json").read_text())["config"]
    return GAILConfig(
        trpo=TRPOConfig(**_tuples(d["trpo"])), **_tuples({k: v for k, v in d.items() if k != "trpo"})
    )


def bc_policy(run: Path):
    cfg = run_config(run)
    if cfg.bc_epochs < 1:
        raise SystemExit(f"{run}: not a warm-started run (bc_epochs {cfg.bc_epochs})")
    tc, info = cfg.trpo, env_info(cfg.trpo.env_id)
    gen = torch.Generator().manual_seed(tc.seed)
    meta = {"algorithm": cfg.algorithm, "env_id": tc.env_id, "gymnasium": info.gymnasium_version}
    policy, _ = build_actor_critic(tc, info.obs_dim, info.act_dim, info.act_low, info.act_high, gen, meta)
    demos = load_demonstrations(cfg)
    obs = torch.as_tensor(demos.observations, dtype=torch.float32)
    act = torch.as_tensor(demos.actions, dtype=torch.float32)
    before, after = bc_warm_start(policy, obs, act, cfg)
    first = json.loads((run / "metrics.jsonl").read_text().splitlines()[0])
    if (first.get("bc_mse_before"), first.get("bc_mse_after")) != (before, after):
        raise SystemExit(f"{run}: the warm start here is not the run's ({before}, {after} against {first})")
    policy.eval()
    return cfg, policy


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, nargs="+")
    ap.add_argument("--split", default="val")
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    torch.set_num_threads(1)
    split = check_split(args.split)
    args.out.mkdir(parents=True, exist_ok=True)
    rows, runs_r, bc_r = [], [], []
    for run in args.runs:
        cfg, policy = bc_policy(run)
        tc = cfg.trpo
        summary = evaluate_policy(policy, tc.env_id, episodes=cfg.final_eval_episodes,
                                  j_trajectories=cfg.j_trajectories, seed=gym_episode_seed(split), cfg=cfg)  # fmt: skip
        summary.update(algorithm="bc-warm-start", env_id=tc.env_id, seed=tc.seed, iterations=0, split=split,
                       run=str(run), bc_epochs=cfg.bc_epochs)  # fmt: skip
        atomic_write_json(args.out / f"{run.name}-bc.json", summary)
        final = json.loads((run / eval_file_name("final", split=split)).read_text())
        if final["reset_seeds"] != summary["reset_seeds"]:
            raise SystemExit(f"{run}: its final evaluation is not on the resets of the warm start's")
        runs_r.append(np.asarray(final["returns"], float))
        bc_r.append(np.asarray(summary["returns"], float))
        rows.append({"run": run.name, "seed": tc.seed, "return_run": final["return_mean"],
                     "return_bc": summary["return_mean"], "J_run": final["J"], "J_bc": summary["J"]})  # fmt: skip
        print(f"{run.name}: warm start alone return {summary['return_mean']:.2f}, J {summary['J']:.4g}; "
              f"the run {final['return_mean']:.2f}, J {final['J']:.4g}")  # fmt: skip
    d = paired_difference(np.concatenate(runs_r), np.concatenate(bc_r), "task_error_mean")  # a plain mean
    out = {"split": split, "rows": rows, "run_minus_bc": d["difference"], "ci95": d["ci95"]}
    atomic_write_json(args.out / "summary.json", out)
    print(f"pooled run − warm start {d['difference']:+.3f} [{d['ci95'][0]:+.3f}, {d['ci95'][1]:+.3f}]")


if __name__ == "__main__":
    main()
