"""kuka3-pickplace: the grasp flag and the object's mass reach both engines and the TO."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from smoothpolicy.algorithms.policy_fit import observation_torch
from smoothpolicy.sim import model as mj
from smoothpolicy.tasks import make_task
from smoothpolicy.trajopt import forward_dynamics, gravity_torques, solve_one, task_error, total_mass


def test_grasp_flag_is_the_last_observation_entry_in_numpy_and_torch():
    free = make_task("kuka3-pickplace")
    held = free.with_object(True)
    assert free.obs_dim == 10 and free.obs_names[-1] == "grasp"
    rng = np.random.default_rng(0)
    x, g = free.sample_initial_states(4, rng), free.sample_goals(4, rng)
    for task, flag in ((free, 0.0), (held, 1.0)):
        obs = task.observation(x, g)
        np.testing.assert_array_equal(obs[:, -1], flag)
        np.testing.assert_array_equal(obs[:, :9], np.concatenate([x, g], axis=1))
        torch.testing.assert_close(observation_torch(task, torch.as_tensor(x), torch.as_tensor(g)),
                                   torch.as_tensor(obs))  # fmt: skip
    assert held.key == "kuka3-pickplace+holding" and free.key == "kuka3-pickplace"


def test_object_mass_reaches_pinocchio_and_mujoco_and_their_dynamics_agree():
    free = make_task("kuka3-pickplace")
    held = free.with_object(True)
    assert total_mass(held) - total_mass(free) == pytest.approx(5.0)
    assert sum(mj.build_model(held).body_mass) - sum(mj.build_model(free).body_mass) == pytest.approx(5.0)
    rng = np.random.default_rng(1)
    x = held.sample_initial_states(5, rng) + rng.normal(size=(5, held.nx)) * 0.3
    u = rng.normal(size=(5, held.nu)) * 20
    a_pin, a_mj = forward_dynamics(held, x, u), mj.forward_dynamics(held, x, u)
    np.testing.assert_allclose(a_pin, a_mj, rtol=1e-8, atol=1e-8)
    assert not np.allclose(forward_dynamics(free, x, u), a_pin)  # the object changes the dynamics
    # Holding a 5 kg object takes more torque against gravity at the shoulder.
    q = x[:, : held.nq]
    assert np.all(np.abs(gravity_torques(held, q)[:, 0]) > np.abs(gravity_torques(free, q)[:, 0]))


@pytest.mark.parametrize("holding", [False, True])
def test_trajectory_optimization_reaches_the_goal_in_both_modes(holding):
    task = make_task("kuka3-pickplace").with_object(holding)
    rng = np.random.default_rng(2)
    x0, goal = task.sample_initial_states(1, rng)[0], task.sample_goals(1, rng)[0]
    sol = solve_one(task, x0, goal)
    assert sol.status == "converged"
    assert task_error(task, sol.X[-1:, : task.nq], goal[None])[0] < 0.01


def test_only_a_task_with_an_object_can_hold_it():
    with pytest.raises(ValueError, match="has no object to hold"):
        make_task("kuka3-reach").with_object(True)


def test_gymnasium_env_simulates_and_observes_the_chosen_mode():
    import gymnasium as gym

    import smoothpolicy.sim  # noqa: F401 - registers the environments

    free = gym.make("smoothpolicy/Kuka3Pickplace-v0")
    held = gym.make("smoothpolicy/Kuka3Pickplace-v0", holding=True)
    o_free, _ = free.reset(seed=0)
    o_held, _ = held.reset(seed=0)
    assert o_free[-1] == 0.0 and o_held[-1] == 1.0
    np.testing.assert_array_equal(o_free[:-1], o_held[:-1])
    assert sum(held.unwrapped.model.body_mass) - sum(free.unwrapped.model.body_mass) == pytest.approx(5.0)
    with pytest.raises(ValueError, match="has no object to hold"):
        gym.make("smoothpolicy/Kuka3Reach-v0", holding=True)
