"""The hopper in MuJoCo: the same URDF plus a floor and heel/toe contact spheres, substeps per control
step, the Gymnasium environment, and the open-loop replay of a TO solution (the TO-vs-simulator mismatch)."""

from __future__ import annotations

import warnings

import gymnasium as gym
import mujoco
import numpy as np
import pytest
from gymnasium.utils.env_checker import check_env

import smoothpolicy.sim  # noqa: F401  (registers the ids)
from smoothpolicy.sim import model as sim_model
from smoothpolicy.sim.env import env_id
from smoothpolicy.sim.rollout import replay_controls
from smoothpolicy.tasks import make_task
from smoothpolicy.trajopt import solve_one, total_mass
from smoothpolicy.trajopt.contact import static_stance_torques

TASK = make_task("hopper-hop")


def test_mujoco_hopper_has_the_urdf_masses_a_floor_and_contact_spheres():
    m = sim_model.load_model(TASK)
    assert m.opt.timestep == pytest.approx(TASK.dt / TASK.sim_substeps)
    assert float(m.body_mass.sum()) == pytest.approx(total_mass(TASK), abs=1e-12)  # spheres are massless
    geoms = {m.geom(i).name: m.geom(i) for i in range(m.ngeom)}
    assert set(geoms) == {"floor", "heel_sphere", "toe_sphere"}
    assert geoms["floor"].pos[2] == pytest.approx(-sim_model.CONTACT_RADIUS)
    # tasks without contact frames keep their model: no geometry, timestep dt
    k = sim_model.load_model(make_task("kuka3-reach"))
    assert k.ngeom == 0 and k.opt.timestep == 0.01


def test_standing_state_touches_the_floor_at_both_points_and_the_contact_free_dynamics_match_pinocchio():
    from smoothpolicy.trajopt import forward_dynamics

    x0 = TASK.sample_initial_states(1, np.random.default_rng(0))[0]
    m = sim_model.load_model(TASK)
    d = mujoco.MjData(m)
    d.qpos[:] = x0[:5]
    u = static_stance_torques(TASK, x0[:5])
    d.ctrl[:] = u
    for _ in range(TASK.sim_substeps):
        mujoco.mj_step(m, d)
    assert d.ncon == 2  # heel and toe spheres pressed on the floor
    assert np.abs(d.qpos - x0[:5]).max() < 5e-3  # and nearly still after one control step
    a_mj = sim_model.forward_dynamics(TASK, x0[None], u[None])  # contacts disabled
    np.testing.assert_allclose(a_mj, forward_dynamics(TASK, x0[None], u[None]), atol=1e-8)


def test_gymnasium_hopper_env_passes_the_checker_and_steps_dt_per_action():
    env = gym.make(env_id("hopper-hop")).unwrapped
    assert env_id("hopper-hop") == "smoothpolicy/HopperHop-v0"
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        check_env(env, skip_render_check=True)
    env.reset(seed=0)
    _, _, _, _, _ = env.step(np.zeros(2, dtype=np.float32))
    assert env.data.time == pytest.approx(TASK.dt)


def test_open_loop_replay_of_a_to_solution_runs_in_mujoco_and_departs_from_the_to_model():
    rng = np.random.default_rng(0)
    x0, goal = TASK.sample_initial_states(1, rng), TASK.sample_goals(1, rng)
    sol = solve_one(TASK, x0[0], goal[0])
    ro = replay_controls(TASK, x0, goal, sol.U[None])
    assert ro.X.shape == (1, TASK.T + 1, TASK.nx) and not ro.diverged[0]
    # the first steps agree (same robot, feet held by the floor) ...
    np.testing.assert_allclose(ro.X[0, 1, :5], sol.X[1, :5], atol=1e-2)
    # ... but soft contacts and no feedback make the open-loop replay drift away (the paper's mismatch)
    assert np.abs(ro.X[0, -1, :3] - sol.X[-1, :3]).max() > 0.05
