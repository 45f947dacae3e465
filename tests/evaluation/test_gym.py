"""The Gymnasium evaluation (SPaCIL): J in both spaces of the ε-ball against closed forms, a common state
set, and the val/test splits of the resets (against a direct Gymnasium roll-out)."""

from __future__ import annotations

import json

import gymnasium as gym
import numpy as np
import pytest
import torch

from smoothpolicy.evaluation import evaluate_gym_policy, gym_episode_seed, measure_j, perturb_check
from smoothpolicy.policies import make_policy

ENV = "InvertedPendulum-v5"
MEAN = np.array([0.1, -0.2, 0.05, 0.3])
STD = np.array([0.02, 0.5, 3.0, 40.0])  # widely different sensor spreads: the two spaces differ


def _linear_policy(seed: int = 0):
    """A Gaussian policy whose mean is linear: ``μ(s) = A (s − m) / σ + b = W s + c``, ``W = A diag(1/σ)``."""
    policy = make_policy("gaussian_mlp", 4, 1, (), generator_seed=seed)
    g = torch.Generator().manual_seed(seed)
    lin = [m for m in policy.net.mean_net.modules() if isinstance(m, torch.nn.Linear)]
    assert len(lin) == 1
    with torch.no_grad():
        lin[0].weight.copy_(torch.randn(1, 4, generator=g))
        policy.normalizer.mean.copy_(torch.as_tensor(MEAN))
        policy.normalizer.var.copy_(torch.as_tensor(STD**2 - policy.normalizer.eps))
    A = lin[0].weight.detach().double().numpy()
    return policy, A, A / STD


def _states(n: int = 12) -> np.ndarray:
    rng = np.random.default_rng(0)
    return (MEAN + STD * rng.uniform(-2, 2, size=(n, 4))).astype(np.float32)  # inside the normalizer's clip


def _smax(m: np.ndarray) -> float:
    return float(np.linalg.svd(m, compute_uv=False)[0])


def test_measure_j_in_each_space_matches_the_closed_form_of_a_linear_policy():
    policy, A, W = _linear_policy()
    kw = dict(eps=0.01, steps=100, step_size=5.0)
    x = _states()
    default = measure_j(policy, x, generator=torch.Generator().manual_seed(0), **kw)
    normalized = measure_j(policy, x, space="normalized", generator=torch.Generator().manual_seed(0), **kw)
    raw = measure_j(policy, x, space="raw", generator=torch.Generator().manual_seed(0), **kw)
    # raw ball: J = σ_max(W); normalized ball (s + σ ⊙ u, ratio over ||u||): J = σ_max(W diag σ) = σ_max(A)
    assert default == normalized == pytest.approx(_smax(W @ np.diag(STD)), rel=1e-4)
    assert normalized == pytest.approx(_smax(A), rel=1e-4)
    assert raw == pytest.approx(_smax(W), rel=1e-4)
    assert raw / normalized > 5  # the 0.02-std sensor dominates in raw units
    # the ball through the whole policy with the normalizer's std given = the default path
    given = measure_j(
        policy, x, space="normalized", std=STD, generator=torch.Generator().manual_seed(0), **kw
    )
    assert given == pytest.approx(normalized, rel=1e-4)
    # another std vector τ: σ_max(W diag τ)
    tau = np.array([1.0, 1.0, 0.1, 0.1])
    other = measure_j(
        policy, x, space="normalized", std=tau, generator=torch.Generator().manual_seed(0), **kw
    )
    assert other == pytest.approx(_smax(W @ np.diag(tau)), rel=1e-4)
    with pytest.raises(ValueError, match="space must be one of raw, normalized"):
        measure_j(policy, x, space="std", generator=torch.Generator(), **kw)


def test_gym_summary_reports_both_spaces_on_a_given_state_set():
    policy, A, W = _linear_policy(1)
    x = _states(20)
    res = evaluate_gym_policy(
        policy, ENV, episodes=1, j_trajectories=5, seed=gym_episode_seed("test"), eps=0.01, j_steps=100,
        step_size=5.0, states=x,
    )  # fmt: skip
    assert res["j_state_set"] == "given" and res["j_states"] == 20 and res["j_trajectories"] == 0
    assert res["j_space"] == "normalized" and "j_reset_seeds" not in res
    assert res["J"] == pytest.approx(_smax(A), rel=1e-4)
    assert res["J_raw"] == pytest.approx(_smax(W), rel=1e-4)
    own = evaluate_gym_policy(
        policy, ENV, episodes=1, j_trajectories=2, seed=gym_episode_seed("test"), eps=0.01, j_steps=5,
        step_size=0.02,
    )  # fmt: skip
    assert own["j_state_set"] == "own" and own["j_trajectories"] == 2 and own["J_raw"] > 0
    assert own["j_reset_seeds"] == [2_500_000, 2_500_001] and own["reset_seeds"] == [2_000_000]


def _direct_return(policy, reset_seed: int) -> float:
    """The mean-action return of one episode from ``reset(seed=reset_seed)``, stepped by Gymnasium itself."""
    env = gym.make(ENV)
    obs, _ = env.reset(seed=reset_seed)
    total, done = 0.0, False
    while not done:
        act = np.clip(policy(obs.astype(np.float32)), env.action_space.low, env.action_space.high)
        obs, r, term, trunc, _ = env.step(act)
        total, done = total + float(r), term or trunc
    env.close()
    return total


def test_perturb_check_uses_the_split_resets(tmp_path):
    policy = make_policy("gaussian_mlp", 4, 1, (8,), generator_seed=3)
    out = {}
    for split in ("val", "test"):
        (tmp_path / split).mkdir()
        rows = perturb_check(
            tmp_path / split, [0.05], policy=policy, env_id=ENV, eps=0.01, j_steps=2, step_size=0.02,
            episodes=3, j_trajectories=1, seed=0, split=split, progress=False,
        )  # fmt: skip
        name = "eval-perturb.json" if split == "test" else f"eval-{split}-perturb.json"
        assert [f.name for f in (tmp_path / split).iterdir()] == [name]  # one file, named by its split
        rec = json.loads((tmp_path / split / name).read_text())
        assert rec["split"] == split and rec["episode_seed"] == gym_episode_seed(split)
        assert all(r["reset_seeds"] == rows[0]["reset_seeds"] for r in rec["rows"])  # same starts per level
        out[split] = rec["rows"][0]
    val, test = out["val"], out["test"]
    assert val["reset_seeds"] == [3_000_000, 3_000_001, 3_000_002]
    assert test["reset_seeds"] == [2_000_000, 2_000_001, 2_000_002]
    assert not set(val["reset_seeds"] + val["j_reset_seeds"]) & set(
        test["reset_seeds"] + test["j_reset_seeds"]
    )
    for rec in (val, test):  # the recorded resets are the ones rolled out
        direct = [_direct_return(policy, s) for s in rec["reset_seeds"]]
        assert rec["return_mean"] == pytest.approx(float(np.mean(direct)), rel=1e-6)
    assert val["J"] != test["J"]  # different states


def test_protocol_smoothness_summary_takes_the_space():
    """VERONICA's protocol J (``SmoothnessSettings.space``): raw by default, normalized on request."""
    from smoothpolicy.evaluation.protocol import SmoothnessSettings, smoothness_summary
    from smoothpolicy.sim.rollout import Rollouts

    policy, A, W = _linear_policy(2)
    n, K = 3, 4
    obs = _states(n * K).reshape(n, K, 4).astype(np.float64)
    ro = Rollouts(
        X=np.zeros((n, K + 1, 4)), U=np.random.default_rng(0).normal(size=(n, K, 1)), obs=obs,
        goals=np.zeros((n, 1)), step_cost=np.zeros((n, K)), cost=np.zeros(n), task_error=np.zeros(n),
        diverged=np.zeros(n, dtype=bool),
    )  # fmt: skip
    base = dict(eps=0.01, steps=100, step_size=5.0)
    raw = smoothness_summary(policy, ro, SmoothnessSettings(**base), seed=0)["J"]
    normalized = smoothness_summary(policy, ro, SmoothnessSettings(**base, space="normalized"), seed=0)["J"]
    assert raw == pytest.approx(_smax(W), rel=1e-4)
    assert normalized == pytest.approx(_smax(A), rel=1e-4)
    with pytest.raises(ValueError, match="space must be one of raw, normalized"):
        SmoothnessSettings(space="whitened")
