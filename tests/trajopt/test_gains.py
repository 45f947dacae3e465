"""The DDP feedback gains returned with ``SolverSettings(gains=True)`` are the optimal policy's derivative."""

from __future__ import annotations

import numpy as np

from smoothpolicy.tasks import make_task
from smoothpolicy.trajopt import SolverSettings, solve_many, solve_one


def test_first_gain_equals_finite_difference_of_the_optimal_first_control():
    task = make_task("kuka3-reach")
    rng = np.random.default_rng(1)
    x0, goal = task.sample_initial_states(1, rng)[0], task.sample_goals(1, rng)[0]
    settings = SolverSettings(gains=True, th_stop=1e-12)
    sol = solve_one(task, x0, goal, settings=settings)
    assert sol.K.shape == (task.T, task.nu, task.nx)
    h = 1e-5
    fd = np.empty((task.nu, task.nx))
    for j in range(task.nx):
        e = np.zeros(task.nx)
        e[j] = h
        up = solve_one(task, x0 + e, goal, X_init=sol.X, U_init=sol.U, settings=settings).U[0]
        dn = solve_one(task, x0 - e, goal, X_init=sol.X, U_init=sol.U, settings=settings).U[0]
        fd[:, j] = (up - dn) / (2 * h)
    # u*(x0) ≈ u*_0 − K_0 (x0 − x*_0): the gain is minus the derivative of the optimal first control.
    # Crocoddyl's backward pass is Gauss-Newton (no second derivatives of the dynamics), so the gain
    # approximates the exact derivative; measured here: 17% relative (Frobenius) error.
    rel = np.linalg.norm(-sol.K[0] - fd) / np.linalg.norm(fd)
    assert rel < 0.25, rel


def test_gains_come_back_through_solve_many_only_when_asked():
    task = make_task("kuka3-reach")
    rng = np.random.default_rng(2)
    x0s, goals = task.sample_initial_states(2, rng), task.sample_goals(2, rng)
    plain = solve_many(task, x0s, goals, workers=0)
    assert plain.K is None
    with_k = solve_many(task, x0s, goals, workers=0, settings=SolverSettings(gains=True))
    assert with_k.K.shape == (2, task.T, task.nu, task.nx) and np.all(np.isfinite(with_k.K))
    np.testing.assert_array_equal(with_k.X, plain.X)
    single = solve_one(task, x0s[1], goals[1], settings=SolverSettings(gains=True))
    np.testing.assert_array_equal(with_k.K[1], single.K)
