"""Disturbances do what they say: bounded noise, lighter links in the compiled model, zero noise = none."""

from __future__ import annotations

import numpy as np
import pytest

from smoothpolicy.runio import UsageError
from smoothpolicy.sim import model as sim_model
from smoothpolicy.sim.disturbances import Disturbance, draw_noise, parse_disturbance, uniform_linf_noise
from smoothpolicy.sim.env import TaskEnv
from smoothpolicy.sim.rollout import rollout_policy
from smoothpolicy.tasks import link_masses, make_task


def test_parse_accepts_the_documented_forms():
    assert parse_disturbance("none") == Disturbance()
    assert parse_disturbance("sensor:0.01") == Disturbance("sensor", 0.01)
    assert parse_disturbance(" Transition:0.05 ") == Disturbance("transition", 0.05)
    assert parse_disturbance("mass:-0.25") == Disturbance("mass", -0.25)
    assert parse_disturbance("sensor:0.01").slug == "sensor_0.01"
    assert parse_disturbance("mass:-0.25").label == "mass:-0.25"


@pytest.mark.parametrize(
    "text, match",
    [
        ("", "empty"),
        ("gaussian:0.1", "unknown kind 'gaussian'"),
        ("sensor", "needs a value"),
        ("sensor:", "needs a value"),
        ("sensor:abc", "not a number"),
        ("sensor:-0.1", ">= 0"),
        ("transition:nan", "finite"),
        ("mass:inf", "finite"),
    ],
)
def test_parse_rejects_bad_strings_with_a_clear_error(text, match):
    with pytest.raises(UsageError, match=match):
        parse_disturbance(text)


def test_uniform_noise_is_inside_the_linf_ball_and_fills_it():
    e = uniform_linf_noise(np.random.default_rng(0), (20000, 6), 0.01)
    assert np.abs(e).max() <= 0.01 and np.abs(e).max() > 0.0099
    assert abs(e.mean()) < 1e-4
    assert not uniform_linf_noise(np.random.default_rng(0), (3, 2), 0.0).any()


def test_noise_draws_are_paired_by_seed():
    task = make_task("kuka3-reach")
    a = draw_noise(Disturbance("sensor", 0.01), task, 4, seed=3, T=10)
    b = draw_noise(Disturbance("sensor", 0.01), task, 4, seed=3, T=10)
    c = draw_noise(Disturbance("sensor", 0.01), task, 4, seed=4, T=10)
    np.testing.assert_array_equal(a, b)
    assert a.shape == (4, 10, task.nx) and not np.array_equal(a, c)
    assert draw_noise(Disturbance("sensor", 0.0), task, 4, seed=3) is None
    assert draw_noise(Disturbance("mass", -0.25), task, 4, seed=3) is None


def _linear_controller(task):
    rng = np.random.default_rng(1)
    K = rng.normal(size=(task.obs_dim, task.nu)) * 5.0
    return lambda obs: obs @ K


def test_sensor_noise_moves_only_the_observed_state_and_by_at_most_zeta():
    task = make_task("kuka3-reach")
    rng = np.random.default_rng(0)
    x0s, goals = task.sample_initial_states(3, rng), task.sample_goals(3, rng)
    d = Disturbance("sensor", 0.01)
    noise = draw_noise(d, task, 3, seed=0, T=20)
    ro = rollout_policy(task, _linear_controller(task), x0s, goals, disturbance=d, noise=noise, T=20)
    clean_obs = task.observation(ro.X[:, :-1], goals[:, None, :])
    diff = ro.obs - clean_obs
    assert np.abs(diff[..., : task.nx]).max() <= 0.01 + 1e-12 and np.abs(diff[..., : task.nx]).max() > 0.005
    assert np.abs(diff[..., task.nx :]).max() == 0.0  # the goal is observed exactly
    # the env draws the same kind of noise
    env = TaskEnv("kuka3-reach", disturbance="sensor:0.01")
    obs, info = env.reset(seed=0)
    assert 0 < np.abs(obs[: task.nx] - info["x"]).max() <= 0.01 + 1e-6


def test_transition_noise_is_added_to_the_state_after_each_step():
    task = make_task("kuka3-reach")
    rng = np.random.default_rng(0)
    x0s, goals = task.sample_initial_states(2, rng), task.sample_goals(2, rng)
    d = Disturbance("transition", 0.01)
    noise = draw_noise(d, task, 2, seed=0, T=15)
    ctrl = _linear_controller(task)
    ro = rollout_policy(task, ctrl, x0s, goals, disturbance=d, noise=noise, T=15)
    for t in range(15):  # one clean step from the disturbed state, then the noise
        clean = rollout_policy(task, lambda obs, t=t: ro.U[:, t], ro.X[:, t], goals, T=1)
        np.testing.assert_allclose(ro.X[:, t + 1] - clean.X[:, 1], noise[:, t], atol=1e-12)
    assert np.abs(noise).max() <= 0.01


def test_mass_mismatch_is_visible_in_the_compiled_model():
    task = make_task("kuka3-reach")
    d = parse_disturbance("mass:-0.25")
    nominal, light = sim_model.build_model(task), sim_model.build_model(d.sim_task(task))
    urdf = link_masses(task.robot_description())
    changed = 0
    for b in range(1, nominal.nbody):
        m0, m1 = nominal.body_mass[b], light.body_mass[b]
        name = nominal.body(b).name
        if name in urdf and urdf[name] > 0:
            assert m1 == pytest.approx(max(m0 - 0.25, task.min_link_mass), abs=1e-9), name
            np.testing.assert_allclose(light.body_inertia[b], nominal.body_inertia[b] * m1 / m0, rtol=1e-9)
            changed += m1 < m0
    assert changed >= 7
    # the dynamics change accordingly (gravity torques of a lighter arm are smaller)
    x = np.concatenate([task.goal_nominal, np.zeros(3)])[None]
    a0 = sim_model.forward_dynamics(task, x, np.zeros((1, 3)))
    a1 = sim_model.forward_dynamics(d.sim_task(task), x, np.zeros((1, 3)))
    assert np.abs(a0 - a1).max() > 1e-3
    env = TaskEnv("kuka3-reach", disturbance="mass:-0.25")
    np.testing.assert_allclose(env.model.body_mass, light.body_mass)


@pytest.mark.parametrize("kind", ["sensor", "transition"])
def test_zero_noise_equals_none_bitwise(kind):
    task = make_task("cartpole-swingup")
    rng = np.random.default_rng(2)
    x0s, goals = task.sample_initial_states(2, rng), task.sample_goals(2, rng)
    ctrl = _linear_controller(task)
    d = parse_disturbance(f"{kind}:0")
    a = rollout_policy(task, ctrl, x0s, goals, T=50)
    b = rollout_policy(
        task, ctrl, x0s, goals, disturbance=d, noise=draw_noise(d, task, 2, seed=0, T=50), T=50
    )
    c = rollout_policy(task, ctrl, x0s, goals, disturbance=d, noise=np.zeros((2, 50, task.nx)), T=50)
    for r in (b, c):
        np.testing.assert_array_equal(a.X, r.X)
        np.testing.assert_array_equal(a.U, r.U)
        np.testing.assert_array_equal(a.cost, r.cost)
