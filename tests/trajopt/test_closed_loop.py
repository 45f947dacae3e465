"""The closed-loop integrator on the TO model reproduces Crocoddyl's own trajectories."""

from __future__ import annotations

import numpy as np

from smoothpolicy.tasks import make_task
from smoothpolicy.trajopt import solve_one
from smoothpolicy.trajopt.closed_loop import rollout_controller


def test_replaying_the_optimal_controls_reproduces_the_optimal_trajectory():
    task = make_task("kuka3-reach")
    rng = np.random.default_rng(3)
    x0, goal = task.sample_initial_states(1, rng)[0], task.sample_goals(1, rng)[0]
    sol = solve_one(task, x0, goal)
    step = iter(range(task.T))

    def replay(obs: np.ndarray) -> np.ndarray:
        return sol.U[next(step)][None]

    out = rollout_controller(task, x0[None], goal[None], replay)
    np.testing.assert_allclose(out["X"][0], sol.X, atol=1e-8)
    np.testing.assert_allclose(out["U"][0], sol.U)
    assert out["task_error"][0] < 0.01


def test_a_diverging_rollout_is_reported_as_nan_not_as_data():
    task = make_task("kuka3-reach")
    rng = np.random.default_rng(0)
    x0, goal = task.sample_initial_states(2, rng), task.sample_goals(2, rng)

    def wild(obs: np.ndarray) -> np.ndarray:
        u = np.zeros((obs.shape[0], task.nu))
        u[1] = np.nan
        return u

    out = rollout_controller(task, x0, goal, wild, T=5)
    assert np.isfinite(out["task_error"][0]) and np.isnan(out["task_error"][1])
