"""Gymnasium environments smoothpolicy/<Name>-v0: registration, contract, costs, seeding."""

from __future__ import annotations

import warnings

import gymnasium as gym
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import smoothpolicy.sim  # noqa: F401  (registers the ids)
from smoothpolicy.sim.env import TaskEnv, env_id
from smoothpolicy.tasks import TASKS, make_task
from smoothpolicy.trajopt import task_error as pin_task_error
from smoothpolicy.trajopt import trajectory_cost


def test_every_task_is_registered_under_the_documented_id():
    assert env_id("kuka3-reach") == "smoothpolicy/Kuka3Reach-v0"
    assert env_id("cartpole-swingup") == "smoothpolicy/CartpoleSwingup-v0"
    for name in TASKS:
        assert env_id(name) in gym.registry
        assert gym.spec(env_id(name)).max_episode_steps == make_task(name).T


@pytest.mark.parametrize("name", ["kuka3-reach", "cartpole-swingup", "kuka7-reach"])
def test_gymnasium_env_checker_passes(name):
    env = gym.make(env_id(name)).unwrapped
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # advisory warnings (unbounded obs, non-normalized actions)
        check_env(env, skip_render_check=True)
    task = make_task(name)
    assert env.observation_space.shape == (task.obs_dim,) and env.observation_space.dtype == np.float32
    np.testing.assert_array_equal(env.action_space.low, np.float32(task.u_lb))
    np.testing.assert_array_equal(env.action_space.high, np.float32(task.u_ub))


def _episode(env, actions, **reset_kw):
    _obs, info = env.reset(**reset_kw)
    X, rewards, costs, infos = [info["x"]], [], [], []
    for a in actions:
        _obs, r, terminated, truncated, info = env.step(a)
        X.append(env.unwrapped.state)
        rewards.append(r)
        costs.append(info["cost"])
        infos.append(info)
        if terminated or truncated:
            break
    return np.array(X), np.array(rewards), np.array(costs), infos, terminated, truncated


@pytest.mark.parametrize("name", ["kuka3-reach", "cartpole-swingup"])
def test_reward_is_minus_cost_and_the_return_is_the_trajectory_cost(name):
    task = make_task(name)
    env = gym.make(env_id(name))
    rng = np.random.default_rng(0)
    lb, ub = task.control_limits
    U = rng.uniform(lb, ub, (task.T, task.nu)) * 0.2
    X, rewards, costs, infos, terminated, truncated = _episode(env, U, seed=3)
    assert len(costs) == task.T and truncated and not terminated  # truncated exactly at T
    np.testing.assert_array_equal(rewards, -costs)
    goal = env.unwrapped.goal
    np.testing.assert_allclose(costs.sum(), trajectory_cost(task, X, U, goal), rtol=1e-12)
    assert "task_error" in infos[-1] and all("task_error" not in i for i in infos[:-1])
    ref = pin_task_error(task, X[-1:, : task.nq], goal[None])[0]
    np.testing.assert_allclose(infos[-1]["task_error"], ref, atol=1e-9)


def test_reset_draws_from_the_task_samplers_with_the_seed_and_accepts_options():
    task = make_task("kuka3-reach")
    env = TaskEnv("kuka3-reach")
    obs1, info1 = env.reset(seed=5)
    obs2, _info2 = env.reset(seed=5)
    np.testing.assert_array_equal(obs1, obs2)
    rng = np.random.default_rng(5)  # gymnasium's np_random for seed 5 is default_rng(5)
    np.testing.assert_allclose(info1["x"], task.sample_initial_states(1, rng)[0])
    np.testing.assert_allclose(info1["goal"], task.sample_goals(1, rng)[0])
    x0 = np.array([0.1, 0.2, -0.3, 0.0, 0.5, 0.0])
    goal = np.array([0.5, -1.0, 0.2])
    obs, _info = env.reset(seed=1, options={"x0": x0, "goal": goal})
    np.testing.assert_allclose(obs, np.concatenate([x0, goal]).astype(np.float32))
    with pytest.raises(ValueError, match="x0"):
        env.reset(options={"x0": np.zeros(3)})


def test_cartpole_force_acts_on_the_cart_only():
    env = TaskEnv("cartpole-swingup")
    env.reset(options={"x0": np.zeros(4), "goal": np.array([0.0, np.pi])})
    env.step(np.array([20.0]))
    x = env.state
    assert x[2] > 0  # cart accelerates along the force
    assert env.model.nu == 1 and env.model.actuator_trnid[0, 0] == env.model.joint("slider").id
    env.reset(options={"x0": np.zeros(4)})
    env.step(np.array([1e6]))  # clipped to the 20 N limit
    np.testing.assert_allclose(env.state, x)


def test_gym_make_passes_the_disturbance():
    nominal = gym.make(env_id("kuka3-reach")).unwrapped
    light = gym.make(env_id("kuka3-reach"), disturbance="mass:-0.25").unwrapped
    assert light.disturbance.kind == "mass"
    assert light.model.body_mass.sum() < nominal.model.body_mass.sum() - 7 * 0.25 + 1e-9
    with pytest.raises(ValueError, match="unknown kind"):
        gym.make(env_id("kuka3-reach"), disturbance="wind:3")
