"""The normalized score's references: the score on hand-made numbers, R_random (a uniformly random policy on
a split's resets) and the zero action's return against slow hand loops written with Gymnasium directly, and
the gain over a reference paired by reset on hand-made numbers."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from smoothpolicy.evaluation import (
    gain_over_reference,
    gym_episode_seed,
    normalized_score,
    random_policy_return,
    zero_action_return,
)

ENV = "Hopper-v5"  # a random Hopper falls within ~20 steps: 10 episodes take a fraction of a second
EPISODES = 10


def test_normalized_score_on_hand_made_numbers():
    expert, random = 3000.0, 20.0
    assert normalized_score(expert, expert, random) == 1.0
    assert normalized_score(random, expert, random) == 0.0
    assert normalized_score(1510.0, expert, random) == pytest.approx(0.5)  # halfway: (1510 − 20) / 2980
    assert normalized_score(-278.0, expert, random) == pytest.approx(-0.1)  # below random: negative
    # a negative-return task (Reacher): the expert is the less negative one, the scale still points up
    assert normalized_score(-23.0, -4.0, -42.0) == pytest.approx(0.5)
    got = normalized_score(np.array([20.0, 1510.0, 3000.0]), expert, random)
    assert isinstance(got, np.ndarray) and got.shape == (3,)
    np.testing.assert_allclose(got, [0.0, 0.5, 1.0])
    assert isinstance(normalized_score(100.0, expert, random), float)


def test_normalized_score_is_an_error_without_a_scale():
    with pytest.raises(ValueError, match="R_expert == R_random"):
        normalized_score(5.0, 12.5, 12.5)
    with pytest.raises(ValueError, match="finite"):
        normalized_score(5.0, math.nan, 1.0)
    with pytest.raises(ValueError, match="finite"):
        normalized_score(5.0, 10.0, -math.inf)


def _hand_loop(env_id: str, episodes: int, base: int, action_seed: int | None) -> list[float]:
    """Episode k from reset(seed=base + k), written with Gymnasium directly: actions from the env's own
    action space seeded with ``action_seed``, or the action 0 at every step (``action_seed=None``)."""
    env = gym.make(env_id)
    if action_seed is not None:
        env.action_space.seed(action_seed)
    zero = np.zeros(env.action_space.shape, dtype=env.action_space.dtype)
    returns = []
    try:
        for k in range(episodes):
            env.reset(seed=base + k)
            total, done = 0.0, False
            while not done:
                a = zero if action_seed is None else env.action_space.sample()
                _, r, terminated, truncated, _ = env.step(a)
                total += float(r)
                done = terminated or truncated
            returns.append(total)
    finally:
        env.close()
    return returns


def test_random_return_equals_a_hand_loop_with_gymnasium():
    rec = random_policy_return(ENV, episodes=EPISODES, split="test")
    base = gym_episode_seed("test")
    assert rec["reset_seeds"] == [base + k for k in range(EPISODES)]
    assert rec["action_seed"] == base and rec["episodes"] == EPISODES and rec["policy"] == "uniform"
    want = _hand_loop(ENV, EPISODES, base, base)
    np.testing.assert_allclose(rec["returns"], want, rtol=1e-12, atol=1e-12)
    assert rec["return_mean"] == pytest.approx(np.mean(want), rel=1e-12)
    assert rec["return_std"] == pytest.approx(np.std(want), rel=1e-12)
    assert len(set(rec["returns"])) > 1  # the episodes differ: the resets and the draws move on


def test_random_return_is_deterministic_for_a_seed_and_follows_split_and_seed():
    a = random_policy_return(ENV, episodes=EPISODES, split="test")
    assert random_policy_return(ENV, episodes=EPISODES, split="test") == a
    other_actions = random_policy_return(ENV, episodes=EPISODES, split="test", action_seed=7)
    assert other_actions["action_seed"] == 7 and other_actions["returns"] != a["returns"]
    assert other_actions["returns"] == pytest.approx(_hand_loop(ENV, EPISODES, gym_episode_seed("test"), 7))
    val = random_policy_return(ENV, episodes=EPISODES, split="val")
    assert val["reset_seeds"][0] == gym_episode_seed("val") != a["reset_seeds"][0]
    assert val["returns"] != a["returns"]


@pytest.mark.parametrize("env_id", ["Reacher-v5", "Hopper-v5"])
def test_zero_action_return_equals_a_hand_loop_with_gymnasium(env_id):
    rec = zero_action_return(env_id, episodes=4, split="val")
    base = gym_episode_seed("val")
    assert rec["policy"] == "zero" and rec["reset_seeds"] == [base + k for k in range(4)]
    np.testing.assert_allclose(rec["returns"], _hand_loop(env_id, 4, base, None), rtol=1e-12, atol=1e-12)
    assert rec["return_mean"] == pytest.approx(np.mean(rec["returns"]), rel=1e-12)
    assert rec["return_std"] == pytest.approx(np.std(rec["returns"]), rel=1e-12)


def test_zero_action_needs_zero_inside_the_action_box(monkeypatch):
    import smoothpolicy.sim.gym_utils as gu

    real = gu.env_info

    def shifted(env_id):
        info = real(env_id)
        return type(info)(**{**info.__dict__, "act_low": (0.5,) * info.act_dim})

    monkeypatch.setattr(gu, "env_info", shifted)
    with pytest.raises(ValueError, match="does not contain 0"):
        zero_action_return("Reacher-v5", episodes=1)


def test_gain_over_reference_pairs_by_reset_on_hand_made_numbers():
    ref = {"reset_seeds": [10, 11, 12], "returns": [-5.0, -7.0, -9.0]}
    records = {
        3: {"reset_seeds": [10, 11, 12], "returns": [-4.0, -6.0, -8.0]},  # +1 on each reset
        4: {"reset_seeds": [12, 10, 99], "returns": [-6.0, -5.0, 0.0]},  # +3, +0; reset 99 has no pair
        5: {"return_mean": -3.0},  # no per-episode returns: left out
    }
    got = gain_over_reference(records, ref)
    assert got["seeds"] == [3, 4] and got["episodes"] == [3, 2]
    assert got["values"] == pytest.approx([1.0, 1.5]) and got["mean"] == pytest.approx(1.25)
    lo, hi = got["ci95"]
    assert 1.0 <= lo <= 1.25 <= hi <= 1.5  # the percentile bootstrap over 2 seeds spans about the two values
    one = gain_over_reference({3: records[3]}, ref)
    assert one["mean"] == pytest.approx(1.0) and one["ci95"] is None
    assert gain_over_reference({5: records[5]}, ref) is None
