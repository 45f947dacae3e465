"""TRPO's reward scaling (``normalize_reward``) and the ``zoo`` preset (issue 17, TRPO against rl-zoo).

rl-baselines3-zoo's tuned TRPO normalizes rewards (``normalize: true``: sb3's ``VecNormalize`` divides each
reward by the running standard deviation of each copy's discounted return). :class:`RewardScaler` is that
rule on our batches; it is checked against ``VecNormalize`` itself, inside the training loop, and across a
resume.
"""

from __future__ import annotations

import json
from dataclasses import replace

import numpy as np
import pytest
import torch

from smoothpolicy.algorithms import trpo
from smoothpolicy.algorithms.trpo import RewardScaler, TRPOHooks, train, trpo_preset


def _env_major(steps: list[np.ndarray]) -> np.ndarray:
    """``T`` arrays of ``(num_envs,)`` -> ``(num_envs * T,)`` copy by copy (our batches' order)."""
    return np.ascontiguousarray(np.swapaxes(np.asarray(steps), 0, 1)).reshape(-1)


@pytest.mark.parametrize("env_id", ["InvertedPendulum-v5", "Pendulum-v1"])
def test_reward_scaler_equals_sb3_vecnormalize(env_id):
    """3 copies × 260 random-action steps through ``VecNormalize(norm_obs=False, gamma=0.95)``: our scaler,
    fed the raw rewards and episode ends in two batches (100 + 160 steps), returns the rewards
    ``VecNormalize`` returned, to its float32 round-off (1e-6 relative). InvertedPendulum ends episodes by termination at
    different times per copy, Pendulum by its 200-step time limit."""
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    n_env, steps, gamma = 3, 260, 0.95
    venv = VecNormalize(make_vec_env(env_id, n_envs=n_env, seed=1), norm_obs=False, gamma=gamma)
    venv.reset()
    rng = np.random.default_rng(0)
    low, high = venv.action_space.low, venv.action_space.high
    raw, scaled, dones = [], [], []
    try:
        for _ in range(steps):
            _, r, d, _ = venv.step(rng.uniform(low, high, size=(n_env, *low.shape)))
            scaled.append(np.asarray(r, dtype=np.float64))
            raw.append(venv.get_original_reward().copy())
            dones.append(d.copy())
    finally:
        venv.close()
    assert np.asarray(dones).sum() >= n_env  # episodes end inside the stream
    ours = RewardScaler(n_env, gamma)
    got = [
        ours.scale(_env_major(raw[a:b]), _env_major(dones[a:b])).reshape(n_env, -1)
        for a, b in ((0, 100), (100, steps))
    ]
    want = np.asarray(scaled).T  # (num_envs, T)
    np.testing.assert_allclose(np.concatenate(got, axis=1), want, rtol=1e-6, atol=1e-7)
    assert not np.allclose(want, np.asarray(raw, dtype=np.float64).T)  # the scaling is not the identity


def test_reward_scaler_clips_and_keeps_its_statistics():
    """Closed form: one copy, a constant reward 1 with no episode end gives returns 1, 1 + γ, ...; the
    statistics after the batch are those of those returns (with the 1e-4 prior); after 1000 rewards of 1e-3 a
    reward of 1 is 30 standard deviations and is clipped to 10. The state dict restores the statistics."""
    gamma = 0.5
    s = RewardScaler(1, gamma)
    s.scale(np.ones(4), np.zeros(4, dtype=bool))
    g = np.array([1.0, 1.5, 1.75, 1.875])
    prior, n = 1e-4, len(g)
    mean = g.mean() * n / (prior + n)
    var = (1.0 * prior + g.var() * n + g.mean() ** 2 * prior * n / (prior + n)) / (prior + n)
    assert s.mean == pytest.approx(mean, rel=1e-12) and s.var == pytest.approx(var, rel=1e-12)
    assert s.scale(np.array([1.0]), np.array([True]))[0] < 10.0  # 3σ of the returns so far: not clipped
    assert s.returns[0] == 0.0  # zeroed at the episode's end
    c = RewardScaler(1, 0.0)
    c.scale(np.full(1000, 1e-3), np.zeros(1000, dtype=bool))
    assert c.scale(np.array([1.0]), np.array([False]))[0] == 10.0
    other = RewardScaler(1, gamma)
    other.load_state_dict(s.state_dict())
    assert (other.mean, other.var, other.count) == (s.mean, s.var, s.count)


def test_training_loop_learns_from_the_scaled_reward_and_resumes_its_statistics(
    tmp_path, monkeypatch, tiny_trpo
):
    """With ``normalize_reward`` GAE receives exactly the scaler's output for the hooks' reward (replayed
    from the recorded raw rewards and episode ends), and the checkpoint carries the statistics: a run
    resumed for a third iteration has folded in 3 batches (count 1e-4 + 3 × batch), not 1."""
    cfg = replace(tiny_trpo, normalize_reward=True, gamma=0.9)
    seen_raw, seen_gae = [], []

    class Record(TRPOHooks):
        def reward(self, batch, obs):
            seen_raw.append((batch.reward.copy(), batch.done.copy()))
            return batch.reward

    real_gae = trpo.gae

    def spy(reward, *args, **kwargs):
        seen_gae.append(np.asarray(reward).copy())
        return real_gae(reward, *args, **kwargs)

    monkeypatch.setattr(trpo, "gae", spy)
    from smoothpolicy.runs import RunFolder

    run = RunFolder(tmp_path / "r", "trpo", {"cfg": 1}, resume=False)
    trpo.train_with_hooks(cfg, run, Record(), progress=False)
    replay = RewardScaler(cfg.num_envs, cfg.gamma)
    for (raw, done), got in zip(seen_raw, seen_gae, strict=True):
        np.testing.assert_array_equal(got, replay.scale(raw, done))
    assert any(d.any() for _, d in seen_raw)
    state = torch.load(tmp_path / "r" / "checkpoint.pt", weights_only=True)
    assert float(state["reward_scaler"][2]) == pytest.approx(1e-4 + cfg.iterations * cfg.batch_size)

    out = train(cfg, tmp_path / "t", progress=False)
    longer = replace(cfg, iterations=cfg.iterations + 1)
    train(longer, out, resume=True, progress=False)
    state = torch.load(out / "checkpoint.pt", weights_only=True)
    assert float(state["reward_scaler"][2]) == pytest.approx(1e-4 + longer.iterations * cfg.batch_size)
    assert json.loads((out / "config.json").read_text())["config"]["normalize_reward"] is True


def test_default_runs_do_not_scale_rewards(tmp_path, tiny_trpo):
    run = train(tiny_trpo, tmp_path / "d", progress=False)
    assert "reward_scaler" not in torch.load(run / "checkpoint.pt", weights_only=True)


@pytest.mark.parametrize("env_id", ["Hopper-v5", "HalfCheetah-v5", "Pendulum-v1"])
def test_zoo_preset_builds_the_same_sb3_contrib_trpo(env_id):
    """The ``zoo`` preset handed to :func:`sb3_reference` is sb3-contrib's TRPO as rl-zoo's ``trpo.yml``
    builds it: SB3's ``MlpPolicy`` defaults (64-64 tanh, orthogonal init, log-std 0) and a
    ``VecNormalize`` that scales rewards with the algorithm's γ; and our loop runs the update that equals
    sb3-contrib's (``SB3_MATCHING``, tests/algorithms/test_trpo_parity.py)."""
    from sb3_contrib import TRPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    cfg = trpo_preset("zoo", env_id, seed=2)
    assert {k: getattr(cfg, k) for k in trpo.SB3_MATCHING if k != "init"} == {
        k: v for k, v in trpo.SB3_MATCHING.items() if k != "init"
    }
    ours, env = trpo.sb3_reference(cfg)
    default = TRPO("MlpPolicy", VecNormalize(make_vec_env(env_id, n_envs=2, seed=2)), device="cpu")
    try:
        assert env.norm_reward and env.gamma == cfg.gamma and env.num_envs == cfg.num_envs
        assert ours.policy.ortho_init and ours.policy.ortho_init == default.policy.ortho_init
        assert ours.n_steps * cfg.num_envs == cfg.batch_size
        for a, b in zip(ours.policy.state_dict().values(), default.policy.state_dict().values(), strict=True):
            assert a.shape == b.shape  # the same networks as SB3's MlpPolicy defaults
        assert str(ours.policy.mlp_extractor) == str(default.policy.mlp_extractor)
    finally:
        env.close()
        default.env.close()


def test_zoo_is_the_experts_preset_only():
    from smoothpolicy.algorithms.gail import gail_preset
    from smoothpolicy.runio import UsageError

    with pytest.raises(UsageError, match=r"^--preset must be one of quick, paper, got 'zoo'\.$"):
        gail_preset("zoo", "Hopper-v5", smooth=True)


def test_zoo_is_the_experts_default_everywhere_an_expert_is_built(tmp_path):
    """``smoothpolicy expert`` without ``--preset``, ``experts.expert_config`` without ``preset`` and the
    reproduction call ``Expert`` without ``preset`` all build the ``zoo`` row (trpo.EXPERT_PRESET), while
    GAIL's and SPaCIL's generator keeps ``quick``'s (zoo is refused there: it normalizes the reward GAIL
    replaces)."""
    from smoothpolicy.algorithms import trpo
    from smoothpolicy.algorithms.experts import expert_config
    from smoothpolicy.algorithms.gail import gail_preset
    from smoothpolicy.cli import build_parser
    from smoothpolicy.reproduce.calls import Expert

    assert trpo.EXPERT_PRESET == "zoo"
    zoo = trpo.trpo_preset("zoo", "Walker2d-v5")
    assert expert_config("Walker2d-v5") == zoo
    assert Expert(env="Walker2d-v5", out=str(tmp_path / "e")).config() == zoo
    args = build_parser().parse_args(["expert", "--env", "Walker2d-v5", "--out", str(tmp_path / "e")])
    assert args.preset == "zoo" and args.config(args) == zoo
    # the named presets stay reachable, and the generator's default is quick's update (joint KL, no scaling)
    quick = expert_config("Walker2d-v5", preset="quick")
    assert quick == trpo.trpo_preset("quick", "Walker2d-v5") and quick != zoo
    generator = gail_preset("quick", "Walker2d-v5", smooth=False).trpo
    assert not generator.normalize_reward and generator.kl_over_actions == quick.kl_over_actions
