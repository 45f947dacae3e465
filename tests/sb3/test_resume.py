"""sb3/resume.py: the reset recorder is transparent and replays a reset; a checkpoint is weights_only-loadable."""

from __future__ import annotations

import io

import gymnasium as gym
import numpy as np
import torch
from stable_baselines3 import PPO
from stable_baselines3.common.monitor import Monitor

from smoothpolicy.sb3 import SmoothSAC
from smoothpolicy.sb3.resume import ResetRecorder, load_model, restore_training_state, training_state
from smoothpolicy.smoothness import SmoothnessRegularizer


def test_the_recorder_changes_nothing_for_sb3():
    kw = dict(n_steps=64, batch_size=32, n_epochs=1, seed=3, device="cpu")
    a = PPO("MlpPolicy", Monitor(gym.make("Pendulum-v1")), **kw).learn(256)  # 1 episode end inside
    b = PPO("MlpPolicy", Monitor(ResetRecorder(gym.make("Pendulum-v1"))), **kw).learn(256)
    sa, sb = a.policy.state_dict(), b.policy.state_dict()
    assert all(torch.equal(sa[k], sb[k]) for k in sa)


def test_a_recorded_reset_replays_seeded_and_unseeded():
    env = ResetRecorder(gym.make("Pendulum-v1"))
    first, _ = env.reset(seed=5)
    seeded = env.last_reset
    env.step(env.action_space.sample())
    second, _ = env.reset()  # unseeded: continues the generator seed 5 left
    unseeded = env.last_reset
    after, _ = env.reset()
    fresh = ResetRecorder(gym.make("Pendulum-v1"))
    fresh.replay_next_reset(unseeded)
    assert np.array_equal(fresh.reset(seed=123)[0], second)  # the replay wins over SB3's re-seeding
    assert np.array_equal(fresh.reset()[0], after)  # and the generator continues as it did
    fresh.replay_next_reset(seeded)
    assert np.array_equal(fresh.reset()[0], first)
    assert not np.array_equal(first, second)


def test_a_checkpoint_loads_weights_only_and_restores_the_generators():
    rec = ResetRecorder(gym.make("Pendulum-v1"))
    model = SmoothSAC("MlpPolicy", Monitor(rec), learning_starts=20, batch_size=16, seed=1, device="cpu",
                      policy_kwargs=dict(net_arch=[8]), smoothness=SmoothnessRegularizer("caps-spatial"),
                      smoothness_coef=0.1).learn(40)  # fmt: skip
    buf = io.BytesIO()
    torch.save(training_state(model, rec, metrics_records=0), buf)
    buf.seek(0)
    state = torch.load(buf, weights_only=True)
    draws = torch.rand(3), np.random.rand(3)  # noqa: NPY002
    rec2 = ResetRecorder(gym.make("Pendulum-v1"))
    back = load_model(SmoothSAC, state, Monitor(rec2))
    restore_training_state(back, state, rec2)
    gen = back._generator().get_state()  # the Gaussian neighbours' generator: advanced by training, restored
    assert torch.equal(gen, model._generator().get_state())
    assert not torch.equal(gen, torch.Generator().manual_seed(model._generator().initial_seed()).get_state())
    assert torch.equal(torch.rand(3), draws[0]) and np.array_equal(np.random.rand(3), draws[1])  # noqa: NPY002
    rb, rb2 = model.replay_buffer, back.replay_buffer
    assert rb2.pos == rb.pos == 40 and np.array_equal(rb2.observations[:40], rb.observations[:40])
    assert np.array_equal(rb2.next_observations[:40], rb.next_observations[:40])
