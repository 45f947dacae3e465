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
        assert rec["returns"] == pytest.approx(direct, rel=1e-6)  # per episode, in reset order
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


# --- parameter noise: absolute (the paper's) and relative to each tensor's RMS ---------------------------
def _old_perturb_parameters(policy, std, generator):
    """The perturbation as it was before ``noise_scale`` existed (the reference of the absolute mode)."""
    import copy

    noisy = copy.deepcopy(policy)
    with torch.no_grad():
        for p in noisy.net.mean_net.parameters():
            p.add_(torch.randn(p.shape, generator=generator) * float(std))
    return noisy


def _rms(t: torch.Tensor) -> float:
    return float(torch.linalg.vector_norm(t.detach().double())) / np.sqrt(t.numel())


def _hand_made_policy():
    """50 -> 200 -> 3, with a first weight of RMS 0.3, an all-zero first bias and an output weight of RMS 2."""
    policy = make_policy("gaussian_mlp", 50, 3, (200,), generator_seed=0)
    g = torch.Generator().manual_seed(1)
    w0, b0, w1, b1 = policy.net.mean_net.parameters()
    with torch.no_grad():
        w0.copy_(torch.randn(w0.shape, generator=g))
        w0.mul_(0.3 / _rms(w0))
        b0.zero_()
        w1.copy_(torch.randn(w1.shape, generator=g))
        w1.mul_(2.0 / _rms(w1))
        b1.copy_(torch.tensor([1.0, -2.0, 0.5]))
    return policy


def _assert_std(delta: torch.Tensor, sigma: float):
    """``delta`` looks like ``N(0, sigma²)`` i.i.d.: its sample std within 5 standard errors
    (σ / sqrt(2n), the normal sample std's) of ``sigma``, its mean within 5 · σ / sqrt(n) of 0."""
    d = delta.double().flatten()
    n = d.numel()
    assert abs(float(d.std()) - sigma) < 5 * sigma / np.sqrt(2 * n)
    assert abs(float(d.mean())) < 5 * sigma / np.sqrt(n)


def test_relative_noise_has_each_tensors_rms_times_the_level_as_std():
    from smoothpolicy.evaluation import parameter_noise_stds, perturb_parameters

    policy = _hand_made_policy()
    before = [p.detach().clone() for p in policy.net.mean_net.parameters()]
    level = 0.1
    noisy = perturb_parameters(policy, level, torch.Generator().manual_seed(7), "relative")
    delta = [q.detach() - p for q, p in zip(noisy.net.mean_net.parameters(), before)]
    _assert_std(delta[0], level * 0.3)  # 10,000 entries of the 50 -> 200 weight
    assert torch.count_nonzero(delta[1]) == 0  # the all-zero bias stays exactly zero
    _assert_std(delta[2], level * 2.0)  # 600 entries of the output weight
    assert torch.count_nonzero(delta[3]) == 3  # a non-zero bias is perturbed
    stds = parameter_noise_stds(policy, level, "relative")
    assert list(stds) == ["net.0.weight", "net.0.bias", "net.2.weight", "net.2.bias"]
    assert stds["net.0.weight"] == pytest.approx(0.03) and stds["net.0.bias"] == 0.0
    assert stds["net.2.bias"] == pytest.approx(level * np.sqrt((1 + 4 + 0.25) / 3))
    # the same standard normals as the absolute mode, rescaled tensor by tensor
    unit = perturb_parameters(policy, 1.0, torch.Generator().manual_seed(7), "absolute")
    for q, u, p, name in zip(noisy.net.mean_net.parameters(), unit.net.mean_net.parameters(), before, stds):
        torch.testing.assert_close(q - p, (u - p) * stds[name], rtol=1e-5, atol=1e-7)
    # the absolute mode puts the same std on every tensor, whatever its size
    absolute = perturb_parameters(policy, level, torch.Generator().manual_seed(7))
    _assert_std(absolute.net.mean_net.net[0].weight.detach() - before[0], level)
    _assert_std(absolute.net.mean_net.net[2].weight.detach() - before[2], level)
    assert torch.equal(noisy.net.log_std, policy.net.log_std)
    assert torch.equal(noisy.normalizer.mean, policy.normalizer.mean)
    with pytest.raises(ValueError, match="--noise-scale 'layer' is not a noise scale; accepted: absolute"):
        perturb_parameters(policy, level, torch.Generator(), "layer")


def test_absolute_noise_is_bit_for_bit_the_perturbation_of_before(tmp_path):
    from smoothpolicy.evaluation import perturb_parameters

    policy = _hand_made_policy()
    for std in (0.001, 0.1):
        old = _old_perturb_parameters(policy, std, torch.Generator().manual_seed(3))
        for new in (
            perturb_parameters(policy, std, torch.Generator().manual_seed(3)),
            perturb_parameters(policy, std, torch.Generator().manual_seed(3), "absolute"),
        ):
            for a, b in zip(old.state_dict().values(), new.state_dict().values(), strict=True):
                assert torch.equal(a, b)
    # perturb-check's rows: those of the old perturbation evaluated the same way; its own file name
    small = make_policy("gaussian_mlp", 4, 1, (8,), generator_seed=3)
    kw = dict(env_id=ENV, eps=0.01, j_steps=2, step_size=0.02, episodes=2, j_trajectories=1)
    rows = perturb_check(tmp_path, [0.05], policy=small, seed=4, progress=False, **kw)
    rec = json.loads((tmp_path / "eval-perturb.json").read_text())
    assert rec["noise_scale"] == "absolute" and "zero_tensors" not in rec and rec["rows"] == rows
    kw.pop("env_id")
    for row, noisy in zip(
        rows, (small, _old_perturb_parameters(small, 0.05, torch.Generator().manual_seed(4)))
    ):
        ref = evaluate_gym_policy(noisy, ENV, seed=gym_episode_seed("test"), progress=False, **kw)
        assert row == {"noise_std": row["noise_std"], **ref}
    rel = perturb_check(tmp_path, [0.05], policy=small, seed=4, progress=False, noise_scale="relative",
                        env_id=ENV, **kw)  # fmt: skip
    assert sorted(f.name for f in tmp_path.iterdir()) == ["eval-perturb-relative.json", "eval-perturb.json"]
    rrec = json.loads((tmp_path / "eval-perturb-relative.json").read_text())
    assert rrec["noise_scale"] == "relative" and rrec["zero_tensors"].startswith("unperturbed")
    assert rrec["rows"] == rel and rel[0]["param_noise_std"]["net.0.weight"] == 0.0  # level 0
    assert rel[1]["param_noise_std"]["net.0.weight"] == pytest.approx(
        0.05 * _rms(small.net.mean_net.net[0].weight)
    )
    assert rel[0]["return_mean"] == rows[0]["return_mean"] and rel[1]["J"] != rows[1]["J"]


def test_j_of_a_noisy_linear_policy_matches_the_closed_form():
    """A linear policy with one action: J (normalized space) is ``||a||``, ``a`` the weight row in the
    network's input, whatever the bias. Under relative noise ``a' = a + r · RMS(a) · z`` with ``z`` the
    generator's standard normals, so J of each noisy copy is ``||a'||`` and ``E[J²] = ||a||² (1 + r²)`` for
    any scale of ``a``; under absolute noise ``E[J²] = ||a||² + d σ²``."""
    from smoothpolicy.evaluation import perturb_parameters

    d, r, sigma = 64, 0.5, 0.1
    policy = make_policy("gaussian_mlp", d, 1, (), generator_seed=0)
    (lin,) = [m for m in policy.net.mean_net.modules() if isinstance(m, torch.nn.Linear)]
    with torch.no_grad():
        lin.weight.copy_(torch.randn(1, d, generator=torch.Generator().manual_seed(5)) * 0.7)
        lin.bias.fill_(0.3)
    a = lin.weight.detach().double().numpy()[0]
    x = np.random.default_rng(0).normal(size=(6, d)).astype(np.float32)
    kw = dict(eps=0.01, steps=30, step_size=5.0)
    for seed in range(3):  # each draw: J measured by PGD on the noisy policy = ||a'|| in closed form
        noisy = perturb_parameters(policy, r, torch.Generator().manual_seed(seed), "relative")
        z = torch.randn(1, d, generator=torch.Generator().manual_seed(seed)).double().numpy()[0]
        j = measure_j(noisy, x, generator=torch.Generator().manual_seed(0), **kw)
        assert j == pytest.approx(np.linalg.norm(a + r * _rms(lin.weight) * z), rel=1e-4)
    m = 2000  # the mean over draws against the expectation, 5 standard errors
    for scale, want in (("relative", (a @ a) * (1 + r**2)), ("absolute", a @ a + d * sigma**2)):
        level = r if scale == "relative" else sigma
        j2 = []
        for seed in range(m):
            w = perturb_parameters(policy, level, torch.Generator().manual_seed(seed), scale).net.mean_net
            j2.append(float(torch.linalg.vector_norm(w.net[0].weight.detach().double())) ** 2)
        s = level * (_rms(lin.weight) if scale == "relative" else 1.0)
        se = np.sqrt((4 * s**2 * (a @ a) + 2 * d * s**4) / m)  # Var ||a + s z||² = 4 s² ||a||² + 2 d s⁴
        assert abs(np.mean(j2) - want) < 5 * se


# --- the state set of perturb-check's J: own (each noisy policy's), clean (the unperturbed policy's), given ---
def _recording_measure_j(monkeypatch):
    """Replace the ``measure_j`` the Gymnasium evaluation calls by one that records every state set it is
    given (then computes J as before): what J was actually scored on, level by level."""
    from smoothpolicy.evaluation import gym as gym_eval

    seen: list[np.ndarray] = []
    real = gym_eval.measure_j

    def spy(policy, states, **kw):
        seen.append(np.array(states, dtype=np.float32, copy=True))
        return real(policy, states, **kw)

    monkeypatch.setattr(gym_eval, "measure_j", spy)
    return seen


def _old_evaluate_j(policy, seed, j_trajectories, **kw):
    """J and J_raw of the policy's own J trajectories as the evaluation computed them before
    ``j_trajectory_states`` existed: one generator (seed + 1) draws the action noise, then the normalized
    PGD start; J_raw's PGD a generator of seed + 2."""
    from smoothpolicy.evaluation.splits import GYM_J_OFFSET
    from smoothpolicy.sim.gym_utils import run_episodes

    gen = torch.Generator().manual_seed(seed + 1)
    traj = run_episodes(lambda o: policy.unclamped(o), ENV, j_trajectories, seed + GYM_J_OFFSET,
                        noise_std=policy.net.std().detach(), generator=gen)  # fmt: skip
    x = np.concatenate(traj.obs)
    raw = measure_j(policy, x, space="raw", generator=torch.Generator().manual_seed(seed + 2), **kw)
    return measure_j(policy, x, generator=gen, **kw), raw, len(x)


def test_perturb_check_clean_scores_every_level_on_the_unperturbed_policys_states(tmp_path, monkeypatch):
    from smoothpolicy.evaluation import states_digest

    policy = make_policy("gaussian_mlp", 4, 1, (8,), generator_seed=3)
    kw = dict(env_id=ENV, eps=0.01, j_steps=2, step_size=0.02, episodes=2, j_trajectories=3, seed=1,
              progress=False)  # fmt: skip
    levels = [0.3, 3.0]  # 3.0: the noisy policy falls at once, so its own J trajectories are other states
    seen = _recording_measure_j(monkeypatch)
    own = perturb_check(tmp_path, levels, policy=policy, **kw)
    own_states = seen[::2]  # J then J_raw per level, on the same states
    assert all(np.array_equal(a, b) for a, b in zip(seen[::2], seen[1::2], strict=True))
    assert len({len(s) for s in own_states}) > 1  # own: the state count changes with the noise
    own_file = (tmp_path / "eval-perturb.json").read_bytes()
    seen.clear()
    clean = perturb_check(tmp_path, levels, policy=policy, j_states="clean", **kw)
    assert len(seen) == 2 * len(clean) == 6
    for s in seen:  # every level, both spaces: exactly the noise-0 policy's own J-trajectory states
        np.testing.assert_array_equal(s, own_states[0])
    digest = states_digest(own_states[0])
    assert {r["j_states_sha256"] for r in clean} == {digest} and {r["j_states"] for r in clean} == {
        len(own_states[0])
    }
    assert all(r["j_state_set"] == "clean" and r["j_trajectories"] == 0 for r in clean)
    assert clean[0]["return_mean"] == own[0]["return_mean"] and clean[0]["J"] > 0
    # its own file, recording the state set; the default file is untouched
    assert sorted(f.name for f in tmp_path.iterdir()) == ["eval-perturb-clean.json", "eval-perturb.json"]
    assert (tmp_path / "eval-perturb.json").read_bytes() == own_file
    rec = json.loads((tmp_path / "eval-perturb-clean.json").read_text())
    assert rec["rows"] == clean and rec["j_states"] == "clean" and rec["j_states_sha256"] == digest
    assert rec["j_state_count"] == len(own_states[0]) and rec["j_reset_seeds"] == [
        2_500_000 + k for k in range(3)
    ]
    # relative noise names its clean file the same way
    perturb_check(tmp_path, [0.1], policy=policy, j_states="clean", noise_scale="relative", **kw)
    assert (tmp_path / "eval-perturb-relative-clean.json").is_file()
    with pytest.raises(ValueError, match="--j-states 'common' is not a state set; accepted: own, clean"):
        perturb_check(tmp_path, levels, policy=policy, j_states="common", **kw)


def test_perturb_check_own_is_the_evaluation_of_before(tmp_path):
    """The default state set: the record holds exactly the keys of before the option (and the per-episode
    ``returns`` added since), and each row's J and
    J_raw are those of the noisy policy's own J trajectories computed the old way."""
    policy = make_policy("gaussian_mlp", 4, 1, (8,), generator_seed=3)
    kw = dict(eps=0.01, j_steps=2, step_size=0.02)
    rows = perturb_check(tmp_path, [0.3, 3.0], policy=policy, env_id=ENV, episodes=2, j_trajectories=3,
                         seed=1, progress=False, **kw)  # fmt: skip
    rec = json.loads((tmp_path / "eval-perturb.json").read_text())
    assert sorted(rec) == sorted(["env_id", "seed", "split", "episode_seed", "noise_scale", "rows"])
    old_row_keys = ["noise_std", "return_mean", "return_std", "length_mean", "episodes", "reset_seeds", "returns",
                    "j_state_set", "j_trajectories", "j_reset_seeds", "J", "J_raw", "j_space", "j_states"]  # fmt: skip
    for row, level in zip(rec["rows"], [0.0, 0.3, 3.0], strict=True):
        assert sorted(row) == sorted(old_row_keys) and row["j_state_set"] == "own"
        noisy = policy
        if level:
            noisy = _old_perturb_parameters(policy, level, torch.Generator().manual_seed(1))
        j, j_raw, n = _old_evaluate_j(noisy, gym_episode_seed("test"), 3, steps=2, eps=0.01, step_size=0.02)
        assert (row["J"], row["J_raw"], row["j_states"]) == (j, j_raw, n)
    assert rec["rows"] == rows


def test_perturb_check_on_given_states_matches_the_closed_form_of_a_noisy_linear_policy(tmp_path):
    """A linear policy ``μ(s) = a · (s − m) / σ + b`` under relative noise ``a' = a + r · RMS(a) · z`` (``z``
    the generator's first standard normals): on a fixed state set J (normalized) is ``||a'||`` and J_raw is
    ``||a' / σ||`` at every level, whatever the states; the file is named by the states' digest."""
    from smoothpolicy.evaluation import perturb_file_name, states_digest

    policy, A, _ = _linear_policy(4)
    x = _states(15)
    levels = [0.2, 1.0]
    rows = perturb_check(tmp_path, levels, policy=policy, env_id=ENV, eps=0.01, j_steps=100, step_size=5.0,
                         episodes=1, j_trajectories=1, seed=6, progress=False, noise_scale="relative",
                         states=x, states_source="hand-made")  # fmt: skip
    (lin,) = [m for m in policy.net.mean_net.modules() if isinstance(m, torch.nn.Linear)]
    z = torch.randn(1, 4, generator=torch.Generator().manual_seed(6)).double().numpy()
    for row, r in zip(rows, [0.0, *levels], strict=True):
        a = A + r * _rms(lin.weight) * z
        assert row["J"] == pytest.approx(_smax(a), rel=1e-4)
        assert row["J_raw"] == pytest.approx(_smax(a / STD), rel=1e-4)
        assert row["j_states"] == 15 and row["j_state_set"] == "given"
    name = perturb_file_name("test", "relative", "given", states_digest(x))
    assert name == f"eval-perturb-relative-states-{states_digest(x)[:12]}.json"
    assert [f.name for f in tmp_path.iterdir()] == [name]
    rec = json.loads((tmp_path / name).read_text())
    assert rec["j_states"] == "given" and rec["j_states_source"] == "hand-made" and rec["j_state_count"] == 15
