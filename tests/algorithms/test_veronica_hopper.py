"""VERONICA on the hopper (contact TO behind the unchanged trajopt interface): a tiny run completes."""

from __future__ import annotations

import numpy as np

from smoothpolicy.algorithms.veronica import preset, train
from smoothpolicy.policies import load_policy
from smoothpolicy.runio import read_jsonl


def test_hopper_preset_is_the_papers_3x24_mlp():
    cfg = preset("hopper-hop", "quick")
    assert cfg.hidden == (24, 24, 24) and cfg.network == "mlp"
    assert preset("hopper-hop", "paper").hidden == (24, 24, 24)


def test_tiny_veronica_run_on_the_hopper_completes(tmp_path):
    cfg = preset("hopper-hop", "quick", num_trajectories=3, admm_iterations=2, patience=5, epochs=2,
                 augment=1, eval_episodes=2, workers=0, solver_max_iter=40)  # fmt: skip
    result = train(cfg, tmp_path / "run", progress=False, verbose=False)
    records = read_jsonl(tmp_path / "run" / "metrics.jsonl")
    assert [r["iteration"] for r in records] == [0, 1]
    assert all(np.isfinite(r["q_bc"]) for r in records) and records[0]["trajectories_used"] >= 1
    policy = load_policy(tmp_path / "run")
    assert policy.spec.obs_dim == 15 and policy.spec.act_dim == 2
    assert result.evaluation["episodes"] == 2  # the closed loop on the TO model (schedule followed) ran
