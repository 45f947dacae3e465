"""TRPO's sb3-contrib-matching options (issue 17) against references: the initializations' closed forms,
the step-by-step normalizer against a slow loop, the conjugate gradient from a start point against a dense
solve, the averaged KL against the joint one, and resuming runs saved before the options existed."""

from __future__ import annotations

import json
import math
from dataclasses import asdict, replace

import numpy as np
import pytest
import torch

from smoothpolicy.algorithms.trpo import (
    SB3_MATCHING,
    TRPOConfig,
    build_actor_critic,
    conjugate_gradient,
    fisher_vector_product,
    resume_check,
    sample_actions,
    sb3_matching,
    seen_features,
    train,
)
from smoothpolicy.policies import GaussianMLP, RunningNormalizer


def _linears(module: torch.nn.Module) -> list[torch.nn.Linear]:
    return [m for m in module.modules() if isinstance(m, torch.nn.Linear)]


def _build(base: TRPOConfig, init: str):
    cfg = replace(base, init=init, policy_hidden=(64, 32), value_hidden=(48,))
    gen = torch.Generator().manual_seed(0)
    policy, value = build_actor_critic(cfg, 11, 3, -np.ones(3), np.ones(3), gen, {})
    return policy.net.mean_net, value


def test_uniform_init_is_pytorch_default_linear_distribution(tiny_trpo):
    mean_net, value = _build(tiny_trpo, "uniform")
    for layer in _linears(mean_net) + _linears(value):
        k = 1 / math.sqrt(layer.in_features)
        for w in (layer.weight.detach(), layer.bias.detach()):
            assert float(w.abs().max()) <= k  # U(-k, k): bound k, std k/√3 (PyTorch's nn.Linear default)
        assert float(layer.weight.detach().std()) == pytest.approx(k / math.sqrt(3), rel=0.1)
    # unlike "paper", the output layer is not shrunk
    paper_out, uniform_out = _linears(_build(tiny_trpo, "paper")[0])[-1], _linears(mean_net)[-1]
    paper_out, uniform_out = paper_out.requires_grad_(False), uniform_out.requires_grad_(False)
    assert float(paper_out.bias.abs().max()) == 0 and float(uniform_out.bias.abs().max()) > 0
    assert float(uniform_out.weight.std()) > 5 * float(paper_out.weight.std())


def test_orthogonal_init_has_sb3_gains(tiny_trpo):
    mean_net, value = _build(tiny_trpo, "orthogonal")
    for net, out_gain in ((mean_net, 0.01), (value, 1.0)):
        layers = _linears(net)
        for i, layer in enumerate(layers):
            gain = out_gain if i == len(layers) - 1 else math.sqrt(2)
            w = layer.weight.detach().double()
            small = w @ w.T if w.shape[0] <= w.shape[1] else w.T @ w  # orthonormal rows or columns × gain
            eye = torch.eye(small.shape[0], dtype=torch.float64)
            torch.testing.assert_close(small, gain**2 * eye, rtol=0, atol=1e-5 * gain**2)  # float32 weights
            assert float(layer.bias.detach().abs().max()) == 0


def test_while_sampling_normalizes_each_step_as_the_policy_saw_it(tiny_trpo):
    """The recorded features equal a slow loop that folds step t into a fresh normalizer and then
    normalizes step t, in the batch's (environment by environment) order."""
    from smoothpolicy.sim.gym_utils import VecSampler

    gen = torch.Generator().manual_seed(0)
    policy, _ = build_actor_critic(tiny_trpo, 4, 1, -3 * np.ones(1), 3 * np.ones(1), gen, {})
    seen: list = []
    sampler = VecSampler(tiny_trpo.env_id, 3, seed=5)
    try:
        batch = sampler.sample(sample_actions(policy, gen, seen), 60)
    finally:
        sampler.close()
    feats = seen_features(seen, batch.obs)
    ref, rows = RunningNormalizer(4), []
    for obs_t, _ in seen:
        ref.update(torch.as_tensor(obs_t))
        rows.append(ref(torch.as_tensor(obs_t, dtype=torch.float32)))
    expected = torch.stack(rows).transpose(0, 1).reshape(60, 4)
    torch.testing.assert_close(feats, expected, rtol=0, atol=0)
    assert int(policy.normalizer.count) == 60
    with pytest.raises(RuntimeError, match="not the batch's"):
        seen_features(seen, batch.obs[::-1])


def test_conjugate_gradient_from_a_start_point_matches_dense_solve():
    gen = torch.Generator().manual_seed(1)
    m = torch.randn(6, 6, generator=gen, dtype=torch.float64)
    a = m @ m.T + 0.5 * torch.eye(6, dtype=torch.float64)
    b = torch.randn(6, generator=gen, dtype=torch.float64)
    x0 = 1e-4 * torch.randn(6, generator=gen, dtype=torch.float64)
    x = conjugate_gradient(lambda v: a @ v, b, iters=6, x0=x0)
    torch.testing.assert_close(x, torch.linalg.solve(a, b), rtol=1e-8, atol=1e-10)
    one = conjugate_gradient(lambda v: a @ v, b, iters=1, x0=x0)  # one step from x0: x0 + α r0
    r0 = b - a @ x0
    torch.testing.assert_close(one, x0 + (r0 @ r0) / (r0 @ a @ r0) * r0)


def test_averaged_kl_fisher_is_the_joint_one_over_act_dim():
    torch.manual_seed(0)
    net = GaussianMLP(3, 4, (5,), "tanh").double()
    feats = torch.randn(10, 3, dtype=torch.float64)
    v = torch.randn(sum(p.numel() for p in net.parameters()), dtype=torch.float64)
    joint = fisher_vector_product(net, feats, v, 0.0)
    mean = fisher_vector_product(net, feats, v, 0.0, kl_over_actions="mean")
    torch.testing.assert_close(mean, joint / 4)


def test_sb3_matching_options_train_and_record(tmp_path, tiny_trpo):
    cfg = sb3_matching(tiny_trpo)
    assert {k: getattr(cfg, k) for k in SB3_MATCHING} == SB3_MATCHING
    run = train(cfg, tmp_path / "m", progress=False)
    state = torch.load(run / "checkpoint.pt", weights_only=True)
    assert int(state["policy"]["normalizer.count"]) == cfg.iterations * cfg.batch_size
    assert state["value_opt"]["param_groups"][0]["eps"] == 1e-5
    saved = json.loads((run / "config.json").read_text())["config"]
    assert saved["kl_over_actions"] == "mean" and saved["normalizer_update"] == "while_sampling"


def test_runs_saved_before_the_options_resume_with_their_old_behaviour(tiny_trpo):
    now = asdict(tiny_trpo)
    old = {k: v for k, v in now.items() if k not in SB3_MATCHING}
    assert resume_check(old, now) == []
    assert resume_check(old, asdict(sb3_matching(tiny_trpo))) == sorted(SB3_MATCHING)
    nested_old, nested_now = {"lambda1": 1.0, "trpo": old}, {"lambda1": 1.0, "trpo": now}
    assert resume_check(nested_old, nested_now) == []
    assert resume_check(nested_old, {"lambda1": 1.0, "trpo": asdict(sb3_matching(tiny_trpo))}) == ["trpo"]
