"""TRPO's hooks: plain TRPO through :func:`train_with_hooks` is bitwise the loop it replaced (kept here as a
slow reference written against the pure functions), and the hooks are called in the documented order."""

from __future__ import annotations

import math
from dataclasses import asdict

import numpy as np
import torch

from smoothpolicy.algorithms.trpo import (
    TRPOConfig,
    TRPOHooks,
    build_actor_critic,
    evaluate_mean_action,
    fit_value,
    gae,
    sample_actions,
    train,
    train_with_hooks,
    trpo_step,
)
from smoothpolicy.runio import read_jsonl
from smoothpolicy.runs import RunFolder


def _reference_trpo(cfg: TRPOConfig) -> tuple[dict, dict, list[float]]:
    """The TRPO loop as it was before the hooks (no run folder): ``(policy state, value state, evals)``."""
    from smoothpolicy.sim.gym_utils import VecSampler, env_info

    info = env_info(cfg.env_id)
    gen = torch.Generator().manual_seed(cfg.seed)
    policy, value = build_actor_critic(cfg, info.obs_dim, info.act_dim, info.act_low, info.act_high, gen, {})
    net = policy.net
    value_opt = torch.optim.Adam(value.parameters(), lr=cfg.value_lr)
    sampler = VecSampler(cfg.env_id, cfg.num_envs, seed=cfg.seed * 100_003)
    act_fn = sample_actions(policy, gen)
    evals = []
    try:
        for it in range(cfg.iterations):
            batch = sampler.sample(act_fn, cfg.batch_size)
            policy.normalizer.update(torch.as_tensor(batch.obs))
            with torch.no_grad():
                feats = policy.features(torch.as_tensor(batch.obs, dtype=torch.float32))
                nxt = policy.features(torch.as_tensor(batch.next_obs, dtype=torch.float32))
                v = value(feats).squeeze(-1).double().numpy()
                v_next = value(nxt).squeeze(-1).double().numpy()
            adv, target = gae(batch.reward, v, v_next, batch.terminated, batch.end, cfg.gamma, cfg.gae_lambda)
            adv_t = torch.as_tensor(adv, dtype=torch.float32)
            adv_t = (adv_t - adv_t.mean()) / (adv_t.std() + 1e-8)
            trpo_step(
                net, feats, torch.as_tensor(batch.act, dtype=torch.float32), adv_t, max_kl=cfg.max_kl,
                damping=cfg.damping, cg_iters=cfg.cg_iters, line_search_steps=cfg.line_search_steps,
                line_search_shrink=cfg.line_search_shrink,
            )  # fmt: skip
            fit_value(
                value, value_opt, feats, torch.as_tensor(target, dtype=torch.float32),
                epochs=cfg.value_epochs, minibatch=cfg.value_minibatch, generator=gen,
            )  # fmt: skip
            evals.append(evaluate_mean_action(policy, cfg.env_id, cfg.eval_episodes, 10**6 + it * 1000))
    finally:
        sampler.close()
    return policy.state_dict(), value.state_dict(), evals


def test_trpo_through_the_hooks_is_bitwise_the_reference_loop(tmp_path, tiny_trpo):
    run = train(tiny_trpo, tmp_path / "r", progress=False)
    state = torch.load(run / "checkpoint.pt", weights_only=True)
    ref_policy, ref_value, ref_evals = _reference_trpo(tiny_trpo)
    assert state["policy"].keys() == ref_policy.keys()
    for key in ref_policy:
        assert torch.equal(state["policy"][key], ref_policy[key]), key
    for key in ref_value:
        assert torch.equal(state["value"][key], ref_value[key]), key
    assert [r["eval_return"] for r in read_jsonl(run / "metrics.jsonl")] == ref_evals


class _Recorder(TRPOHooks):
    """Plain TRPO that records which hook ran when and adds a metric."""

    def __init__(self) -> None:
        self.calls: list[str] = []

    def setup(self, policy, value, generator) -> None:
        self.calls.append("setup")

    def reward(self, batch, obs):
        assert obs.shape == (batch.size, 4)
        self.calls.append("reward")
        return batch.reward

    def extra_loss(self, net, feats):
        self.calls.append("extra_loss")
        return None

    def after_update(self, batch, obs, step):
        self.calls.append("after_update")
        return {"hook_metric": float(len(self.calls))}

    def state_dict(self):
        return {"hook_state": torch.tensor(len(self.calls))}


def test_hooks_run_in_order_add_metrics_and_checkpoint_state_without_changing_trpo(tmp_path, tiny_trpo):
    hooks = _Recorder()
    run = RunFolder(tmp_path / "h", "trpo", asdict(tiny_trpo), resume=False)
    train_with_hooks(tiny_trpo, run, hooks, progress=False)
    assert hooks.calls == ["setup"] + ["reward", "extra_loss", "after_update"] * tiny_trpo.iterations
    rows = read_jsonl(tmp_path / "h" / "metrics.jsonl")
    assert [r["hook_metric"] for r in rows] == [4.0, 7.0]
    state = torch.load(tmp_path / "h" / "checkpoint.pt", weights_only=True)
    assert int(state["hook_state"]) == 7
    plain = torch.load(train(tiny_trpo, tmp_path / "p", progress=False) / "checkpoint.pt", weights_only=True)
    assert all(torch.equal(state["policy"][k], v) for k, v in plain["policy"].items())
    assert math.isfinite(rows[-1]["best_eval_return"]) and np.isfinite(rows[-1]["kl"])
