"""The normalized score's references: the score on hand-made numbers, and R_random (a uniformly random
policy on a split's resets) against a slow hand loop written with Gymnasium directly."""

from __future__ import annotations

import math

import gymnasium as gym
import numpy as np
import pytest

from smoothpolicy.evaluation import gym_episode_seed, normalized_score, random_policy_return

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


def _hand_loop(env_id: str, episodes: int, base: int, action_seed: int) -> list[float]:
    """Episode k from reset(seed=base + k), actions from the env's own seeded action space."""
    env = gym.make(env_id)
    env.action_space.seed(action_seed)
    returns = []
    try:
        for k in range(episodes):
            env.reset(seed=base + k)
            total, done = 0.0, False
            while not done:
                _, r, terminated, truncated, _ = env.step(env.action_space.sample())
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
