"""Batched MuJoCo rollouts: TO controls replayed in MuJoCo reproduce the TO trajectory; batch = single env."""

from __future__ import annotations

import gymnasium as gym
import numpy as np
import pytest

from smoothpolicy.sim.env import env_id
from smoothpolicy.sim.rollout import replay_controls, rollout_policy, running_cost, step_costs
from smoothpolicy.tasks import make_task
from smoothpolicy.trajopt import solve_many, trajectory_cost


@pytest.mark.parametrize("name", ["kuka3-reach", "cartpole-swingup"])
def test_replaying_the_to_controls_matches_the_to_trajectory(name):
    # Tolerance: the engines agree to ~1e-13 per step (tests/trajopt/test_engines.py); over the 300
    # open-loop steps the difference grows (measured: 8e-6 kuka3, 2e-8 cart-pole in state; cost 2e-7
    # relative), so states within 1e-4 and costs within 1e-5 relative.
    task = make_task(name)
    rng = np.random.default_rng(0)
    x0s, goals = task.sample_initial_states(2, rng), task.sample_goals(2, rng)
    sol = solve_many(task, x0s, goals, workers=0)
    assert sol.converged.all()
    ro = replay_controls(task, x0s, goals, sol.U)
    assert not ro.diverged.any()
    np.testing.assert_allclose(ro.X, sol.X, atol=1e-4, rtol=0)
    np.testing.assert_allclose(ro.U, sol.U)
    np.testing.assert_allclose(ro.cost, sol.costs, rtol=1e-5)
    assert ro.task_error.max() < 0.01


class _Linear:
    def __init__(self, task):
        self.K = np.random.default_rng(3).normal(size=(task.obs_dim, task.nu)) * 3.0
        self.calls = []

    def __call__(self, obs):
        self.calls.append(obs.shape[0])
        return obs @ self.K


def test_one_batched_policy_call_per_step_and_batch_equals_single_episodes():
    task = make_task("kuka3-reach")
    rng = np.random.default_rng(1)
    x0s, goals = task.sample_initial_states(3, rng), task.sample_goals(3, rng)
    ctrl = _Linear(task)
    ro = rollout_policy(task, ctrl, x0s, goals, T=40)
    assert ctrl.calls == [3] * 40
    env = gym.make(env_id("kuka3-reach"))
    for i in range(3):
        obs, _ = env.reset(options={"x0": x0s[i], "goal": goals[i]})
        total = 0.0
        for _t in range(40):
            obs, r, *_ = env.step((obs.astype(float) @ ctrl.K).astype(np.float32))
            total -= r
        np.testing.assert_allclose(env.unwrapped.state, ro.X[i, 40], rtol=1e-4, atol=1e-5)
        # T=40 < task.T: the batch puts a terminal cost into its step 40, the env (horizon 300) does not
        running = ro.step_cost[i, :39].sum() + running_cost(task, ro.X[i, 39], ro.U[i, 39], goals[i])
        np.testing.assert_allclose(total, running, rtol=1e-4)


def test_step_costs_sum_to_the_trajectory_cost():
    task = make_task("cartpole-swingup")
    rng = np.random.default_rng(4)
    X = rng.normal(size=(2, 11, task.nx))
    U = rng.normal(size=(2, 10, task.nu))
    goals = task.sample_goals(2, rng)
    c = step_costs(task, X, U, goals)
    for i in range(2):
        np.testing.assert_allclose(c[i].sum(), trajectory_cost(task, X[i], U[i], goals[i]), rtol=1e-12)


def test_controls_are_clipped_to_the_limits():
    task = make_task("kuka3-reach")
    ro = rollout_policy(
        task, lambda obs: np.full((obs.shape[0], task.nu), 1e9), np.zeros((1, 6)), np.zeros(3), T=3
    )
    np.testing.assert_array_equal(ro.U[0], np.broadcast_to(task.u_ub, (3, task.nu)))


def test_a_diverging_episode_is_flagged_and_the_others_continue():
    from smoothpolicy.sim.disturbances import Disturbance

    task = make_task("kuka3-reach")
    rng = np.random.default_rng(5)
    x0s, goals = task.sample_initial_states(2, rng), task.sample_goals(2, rng)
    noise = np.zeros((2, 10, task.nx))
    noise[1, 4, task.nq] = 1e9  # a velocity kick beyond any sane state in episode 1 after step 4
    d = Disturbance("transition", 1.0)
    ro = rollout_policy(
        task, lambda obs: np.zeros((obs.shape[0], task.nu)), x0s, goals, disturbance=d, noise=noise, T=10
    )
    clean = rollout_policy(task, lambda obs: np.zeros((obs.shape[0], task.nu)), x0s, goals, T=10)
    assert ro.diverged.tolist() == [False, True]
    assert np.isinf(ro.cost[1]) and np.isnan(ro.task_error[1]) and np.isfinite(ro.cost[0])
    np.testing.assert_array_equal(ro.X[0], clean.X[0])
    np.testing.assert_array_equal(ro.X[1, :5], clean.X[1, :5])
    assert np.isnan(ro.X[1, 5:]).all() and np.isnan(ro.U[1, 4:]).all()


def test_batched_stepping_equals_one_mjdata_per_episode():
    # equal up to floating-point rounding (measured <= 1e-15: the state is re-set from the array each step)
    import mujoco

    from smoothpolicy.sim.model import build_model
    from smoothpolicy.sim.rollout import set_state

    task = make_task("kuka3-reach")
    model = build_model(task)
    rng = np.random.default_rng(6)
    x0s, goals = task.sample_initial_states(3, rng), task.sample_goals(3, rng)
    U = rng.uniform(*task.control_limits, size=(3, 20, task.nu))
    ro = replay_controls(task, x0s, goals, U, model=model)
    for i in range(3):
        d = mujoco.MjData(model)
        set_state(d, task, x0s[i])
        for t in range(20):
            d.ctrl[:] = U[i, t]
            mujoco.mj_step(model, d)
            np.testing.assert_allclose(ro.X[i, t + 1], np.concatenate([d.qpos, d.qvel]), rtol=0, atol=1e-12)
