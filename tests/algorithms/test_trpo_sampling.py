"""The next observations' features of a ``normalizer_update="while_sampling"`` batch (issue 17, TRPO parity).

sb3's rollout bootstraps V(s_{t+1}) with the value stored at step t + 1, i.e. of s_{t+1} normalized with the
statistics the policy acted with then; a time limit's final observation is normalized by ``VecNormalize``
after the step's fold; the last value is the new observations' after their fold. Until this was fixed our
loop normalized every next observation with the end-of-batch statistics, so inside an episode the TD
residual r + γ V(s_{t+1}) − V(s_t) compared two differently normalized states (docs/BENCHMARKS.md, "TRPO
parity": on Hopper the two GAE advantages correlated 0.24–0.88, median 0.67). Checked against a slow loop,
inside the training loop, and against sb3-contrib's own ``VecNormalize`` rollout.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import torch

from smoothpolicy.algorithms import trpo
from smoothpolicy.algorithms.trpo import (
    build_actor_critic,
    sample_actions,
    sb3_matching,
    seen_features,
    seen_next_features,
)
from smoothpolicy.policies import RunningNormalizer
from smoothpolicy.sim.gym_utils import VecSampler


def test_next_features_are_normalized_as_the_policy_sees_them_one_step_later(tiny_trpo):
    """Against a slow loop: a fresh normalizer folded step by step; step t's next observation normalized
    with the statistics after step t + 1's fold (the last step's: after folding the next batch's start)."""
    gen = torch.Generator().manual_seed(0)
    policy, _ = build_actor_critic(tiny_trpo, 4, 1, -3 * np.ones(1), 3 * np.ones(1), gen, {})
    seen, stats = [], []
    sampler = VecSampler(tiny_trpo.env_id, 3, seed=5)
    try:
        sampler.sample(sample_actions(policy, gen, seen, stats), 30)  # one batch before: stats not fresh
        seen.clear()
        stats.clear()
        batch = sampler.sample(sample_actions(policy, gen, seen, stats), 120)
        last_obs = sampler.obs.copy()
    finally:
        sampler.close()
    assert batch.terminated.any() and (batch.end & ~batch.terminated).sum() == 3  # falls, and the cut
    got = seen_next_features(policy, stats, batch.next_obs, last_obs)

    after = RunningNormalizer(4)
    after.load_state_dict(policy.normalizer.state_dict())  # the statistics at the end of the batch,
    after.update(torch.as_tensor(last_obs))  # then the next batch's first fold
    steps = len(seen)
    slow = RunningNormalizer(4)
    expected = torch.empty(3, steps, 4)
    next_obs = batch.next_obs.reshape(3, steps, 4)
    for t in range(steps):
        mean, var = stats[t + 1] if t + 1 < steps else (after.mean, after.var)
        slow.mean.copy_(mean)
        slow.var.copy_(var)
        for e in range(3):
            expected[e, t] = slow(torch.as_tensor(next_obs[e, t], dtype=torch.float32)[None])[0]
    torch.testing.assert_close(got, expected.reshape(-1, 4), rtol=0, atol=1e-6)
    # inside an episode: exactly the features the policy acted on at the next step
    feats = seen_features(seen, batch.obs)
    inside = np.nonzero(~batch.end)[0]
    assert torch.equal(got[inside], feats[inside + 1])
    # and not what the end-of-batch statistics give (the old behaviour)
    old = policy.features(torch.as_tensor(batch.next_obs, dtype=torch.float32))
    assert float((old[inside] - feats[inside + 1]).abs().max()) > 1e-3


def test_while_sampling_bootstraps_with_the_next_steps_value(tiny_trpo, tmp_path, monkeypatch):
    """In the loop, GAE's V(s_{t+1}) inside an episode is the value of step t + 1 (sb3's), not the value of
    s_{t+1} re-normalized with the end-of-batch statistics; the default path is unchanged (end-of-batch
    statistics for both)."""
    calls = []
    real_gae = trpo.gae

    def spy(reward, value, next_value, terminated, end, gamma, lam):
        calls.append((value.copy(), next_value.copy(), end.copy()))
        return real_gae(reward, value, next_value, terminated, end, gamma, lam)

    monkeypatch.setattr(trpo, "gae", spy)
    cfg = replace(tiny_trpo, iterations=3, value_epochs=3)
    for opts in (sb3_matching(cfg), cfg):
        calls.clear()
        trpo.train(opts, tmp_path / opts.normalizer_update, progress=False)
        assert len(calls) == 3
        for value, next_value, end in calls:
            inside = np.nonzero(~end)[0]
            np.testing.assert_allclose(next_value[inside], value[inside + 1], rtol=1e-5, atol=1e-5)


def test_features_equal_sb3_vecnormalize_rollout(tiny_trpo):
    """sb3-contrib collects a rollout (2 copies × 150 steps of InvertedPendulum-v5, which falls) behind
    ``VecNormalize``; its raw observations, fed to our step-by-step normalizer (with SB3's 1e-4 prior count),
    give the observations its buffer stored and, by :func:`seen_next_features`, the next observations it
    bootstraps from: the next step's stored observation inside an episode, ``VecNormalize``'s normalized
    ``terminal_observation`` at an episode end, the normalized new observation after the last step (to
    float32 round-off, 5e-7)."""
    import pytest

    pytest.importorskip("sb3_contrib")
    from sb3_contrib import TRPO
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecEnvWrapper, VecNormalize

    steps, n_env = 150, 2

    class Raw(VecEnvWrapper):
        """Records the raw observations under ``VecNormalize`` (reset, each step's, terminal ones)."""

        def __init__(self, venv):
            super().__init__(venv)
            self.reset_obs, self.new, self.terminal = None, [], []

        def reset(self):
            self.reset_obs = self.venv.reset().copy()
            return self.reset_obs

        def step_wait(self):
            obs, rew, done, infos = self.venv.step_wait()
            self.new.append(obs.copy())
            self.terminal.append(
                {i: inf["terminal_observation"].copy() for i, inf in enumerate(infos) if done[i]}
            )
            return obs, rew, done, infos

    class Infos(BaseCallback):
        def __init__(self):
            super().__init__()
            self.terminal = []

        def _on_step(self) -> bool:
            infos, dones = self.locals["infos"], self.locals["dones"]
            self.terminal.append(
                {i: infos[i]["terminal_observation"].copy() for i in range(n_env) if dones[i]}
            )
            return True

    raw = Raw(make_vec_env("InvertedPendulum-v5", n_envs=n_env, seed=4))
    env = VecNormalize(raw, norm_reward=False)
    model = TRPO(
        "MlpPolicy",
        env,
        n_steps=steps,
        batch_size=100,
        policy_kwargs=dict(net_arch=[8]),
        seed=4,
        device="cpu",
    )
    infos = Infos()
    _, callback = model._setup_learn(steps * n_env, infos)
    callback.on_training_start(locals(), globals())
    assert model.collect_rollouts(env, callback, model.rollout_buffer, n_rollout_steps=steps)
    buf = model.rollout_buffer
    stored = buf.observations.copy()  # (T, E, obs_dim) as the policy saw them
    dones = np.stack([np.asarray([i in t for i in range(n_env)]) for t in infos.terminal])
    assert dones.sum() >= 2

    gen = torch.Generator().manual_seed(0)
    policy, _ = build_actor_critic(tiny_trpo, 4, 1, -3 * np.ones(1), 3 * np.ones(1), gen, {})
    policy.normalizer.count.fill_(1e-4)  # RunningMeanStd's prior: mean 0, var 1, count 1e-4
    seen, stats = [], []
    act_fn = sample_actions(policy, gen, seen, stats)
    seen_raw = [raw.reset_obs, *raw.new[:-1]]
    for obs in seen_raw:
        act_fn(obs)
    next_raw = np.stack([[raw.terminal[t].get(i, raw.new[t][i]) for i in range(n_env)] for t in range(steps)])

    def env_major(a):
        return np.swapaxes(np.asarray(a), 0, 1).reshape(steps * n_env, -1)

    feats = seen_features(seen, env_major(seen_raw))
    np.testing.assert_allclose(feats.numpy(), env_major(stored), rtol=0, atol=1e-6)
    got = seen_next_features(policy, stats, env_major(next_raw), raw.new[-1])
    sb3_next = np.concatenate([stored[1:], model._last_obs[None]], axis=0)  # the next stored observation
    for t, term in enumerate(infos.terminal):  # an episode end: the normalized terminal observation
        for i, obs in term.items():
            sb3_next[t, i] = obs
    np.testing.assert_allclose(got.numpy(), env_major(sb3_next), rtol=0, atol=1e-6)
    old = policy.features(torch.as_tensor(env_major(next_raw), dtype=torch.float32))  # before the fix
    assert float((old - torch.as_tensor(env_major(sb3_next))).abs().max()) > 0.1
