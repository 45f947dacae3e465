"""Trajectory optimization: the tasks are solved, ADMM terms act, the parallel backends agree."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from smoothpolicy.tasks import make_task
from smoothpolicy.trajopt import (
    AdmmRefs,
    SolverSettings,
    TrajoptPool,
    rollout,
    solve_many,
    solve_one,
    task_error,
    trajectory_cost,
)


def _draw(task, n, seed):
    rng = np.random.default_rng(seed)
    return task.sample_initial_states(n, rng), task.sample_goals(n, rng)


# ------------------------------------------------------------------------------------ task solves
def test_cartpole_swings_up_from_hanging():
    task = make_task("cartpole-swingup")
    x0s, goals = _draw(task, 2, 0)
    x0s[0] = 0.0  # exactly hanging, at rest
    res = solve_many(task, x0s, goals, workers=1)
    assert list(res.status) == ["converged", "converged"]
    xT = res.X[:, -1]
    # upright within 0.01 rad, at rest within 0.05 rad/s, cart back near the origin
    np.testing.assert_array_less(np.abs(xT[:, 1] - np.pi), 0.01)
    np.testing.assert_array_less(np.abs(xT[:, 3]), 0.05)
    np.testing.assert_array_less(np.abs(xT[:, 0]), 0.05)
    # it really swung: the pole went round from hanging (|theta| < 0.1) and the force is bounded
    assert np.all(np.abs(res.X[:, 0, 1]) <= 0.1)
    assert np.all(np.abs(res.U) <= 20.0 + 1e-9) and np.abs(res.U).max() > 5.0
    # the optimizer's trajectory obeys the dynamics with the passive hinge
    np.testing.assert_allclose(rollout(task, res.X[:, 0], res.U), res.X, atol=1e-8)
    assert task_error(task, xT[:, :2], goals).max() < 0.01


@pytest.mark.parametrize("name", ["kuka3-reach", "kuka5-reach", "kuka7-reach"])
def test_kuka_reaches_random_goals_within_1cm(name):
    task = make_task(name)
    x0s, goals = _draw(task, 3, 1)
    res = solve_many(task, x0s, goals, workers=1)
    assert res.X.shape == (3, task.T + 1, task.nx) and res.U.shape == (3, task.T, task.nu)
    assert list(res.status) == ["converged"] * 3
    err = task_error(task, res.X[:, -1, : task.nq], goals)
    np.testing.assert_array_less(err, 0.01)
    start_err = task_error(task, x0s[:, : task.nq], goals)
    assert start_err.min() > 0.02  # the goals are not trivially at the start
    lb, ub = task.control_limits
    assert np.all(res.U >= lb - 1e-9) and np.all(res.U <= ub + 1e-9)
    np.testing.assert_allclose(rollout(task, x0s, res.U), res.X, atol=1e-8)
    np.testing.assert_array_equal(res.X[:, 0], x0s)


def test_solver_cost_equals_the_numpy_objective_including_admm_terms():
    task = make_task("kuka3-reach")
    x0s, goals = _draw(task, 2, 2)
    ref = solve_one(task, x0s[1], goals[1])
    sol = solve_one(task, x0s[0], goals[0], X_ref=ref.X, U_ref=ref.U, rho_x=3.0, rho_u=0.5)
    c = trajectory_cost(task, sol.X, sol.U, goals[0], X_ref=ref.X, U_ref=ref.U, rho_x=3.0, rho_u=0.5)
    assert sol.cost == pytest.approx(c, rel=1e-9)
    plain = solve_one(task, x0s[0], goals[0])
    assert plain.cost == pytest.approx(trajectory_cost(task, plain.X, plain.U, goals[0]), rel=1e-9)
    assert sol.cost != pytest.approx(plain.cost, rel=1e-3)


def test_admm_state_term_pulls_toward_the_reference_as_rho_grows():
    task = make_task("kuka3-reach")
    x0s, goals = _draw(task, 2, 3)
    ref = solve_one(task, x0s[1], goals[1])  # another goal's optimal trajectory
    dists = []
    for rho in [0.0, 0.1, 1.0, 10.0, 100.0]:
        sol = solve_one(task, x0s[0], goals[0], X_ref=ref.X, U_ref=ref.U, rho_x=rho, rho_u=0.0)
        assert sol.status == "converged"
        dists.append(np.linalg.norm(sol.X - ref.X))
    assert all(a > b for a, b in itertools.pairwise(dists)), dists
    assert dists[-1] < 0.5 * dists[0]


def test_admm_control_term_pulls_toward_the_reference_as_rho_grows():
    task = make_task("kuka3-reach")
    x0s, goals = _draw(task, 2, 4)
    ref = solve_one(task, x0s[1], goals[1])
    dists = []
    for rho in [0.0, 0.01, 0.1, 1.0]:
        sol = solve_one(task, x0s[0], goals[0], X_ref=ref.X, U_ref=ref.U, rho_x=0.0, rho_u=rho)
        dists.append(np.linalg.norm(sol.U - ref.U))
    assert all(a > b for a, b in itertools.pairwise(dists)), dists


def test_rho_zero_is_off_and_solves_are_independent_of_history():
    task = make_task("kuka5-reach")
    x0s, goals = _draw(task, 2, 5)
    first = solve_one(task, x0s[0], goals[0])
    other = solve_one(task, x0s[1], goals[1])
    solve_one(task, x0s[0], goals[0], X_ref=other.X, U_ref=other.U, rho_x=50.0, rho_u=1.0)
    again = solve_one(task, x0s[0], goals[0], X_ref=other.X, U_ref=other.U, rho_x=0.0, rho_u=0.0)
    np.testing.assert_array_equal(again.X, first.X)
    np.testing.assert_array_equal(again.U, first.U)
    assert again.cost == first.cost and again.iterations == first.iterations


def test_warm_start_from_the_solution_converges_immediately():
    task = make_task("kuka7-reach")
    x0s, goals = _draw(task, 3, 6)
    cold = solve_many(task, x0s, goals, workers=1)
    warm = solve_many(task, x0s, goals, workers=1, warm_start=cold)
    assert np.all(warm.converged)
    assert np.all(warm.iterations <= 2) and np.all(warm.iterations < cold.iterations)
    np.testing.assert_allclose(warm.costs, cold.costs, rtol=1e-6)
    np.testing.assert_allclose(warm.X, cold.X, atol=1e-3)


def test_diverged_solves_are_reported_with_nan_not_returned_as_data():
    task = make_task("kuka3-reach")
    x0s, goals = _draw(task, 3, 7)
    x0s[1, 0] = np.nan
    res = solve_many(task, x0s, goals, workers=1)
    assert list(res.status) == ["converged", "diverged", "converged"]
    assert np.isnan(res.X[1]).all() and np.isnan(res.U[1]).all() and np.isnan(res.costs[1])
    assert np.isfinite(res.X[[0, 2]]).all()
    assert list(res.finite) == [True, False, True]


def test_not_converged_when_the_iteration_cap_is_hit():
    task = make_task("kuka3-reach")
    x0s, goals = _draw(task, 1, 8)
    res = solve_many(task, x0s, goals, workers=1, max_iter=1)
    assert list(res.status) == ["not_converged"] and res.iterations[0] == 1
    assert res.settings == SolverSettings(max_iter=1)


def test_bad_inputs_get_clear_errors():
    task = make_task("kuka3-reach")
    x0s, goals = _draw(task, 2, 9)
    with pytest.raises(ValueError, match=r"x0s has shape \(2, 5\); expected \(N, 6\)"):
        solve_many(task, x0s[:, :5], goals, workers=1)
    with pytest.raises(ValueError, match="goals has shape"):
        solve_many(task, x0s, goals[:1], workers=1)
    refs = AdmmRefs(np.zeros((2, task.T, task.nx)), np.zeros((2, task.T, task.nu)), 1.0, 1.0)
    with pytest.raises(ValueError, match=r"refs.X_ref has shape \(2, 300, 6\); expected \(2, 301, 6\)"):
        solve_many(task, x0s, goals, workers=1, refs=refs)
    refs = AdmmRefs(np.zeros((2, task.T + 1, task.nx)), np.zeros((2, task.T, task.nu)), -1.0, 1.0)
    with pytest.raises(ValueError, match="rho_x must be finite and >= 0"):
        solve_many(task, x0s, goals, workers=1, refs=refs)
    with pytest.raises(ValueError, match="backend 'dask' is not known"):
        solve_many(task, x0s, goals, backend="dask")


# ------------------------------------------------------------------------------- parallel backends
def test_pool_matches_in_process_reuses_workers_and_retries_a_killed_one(tmp_path):
    task = make_task("kuka3-reach")
    x0s, goals = _draw(task, 6, 10)
    ref = solve_many(task, x0s, goals, workers=1)
    ref_x = solve_one(task, x0s[0], goals[0], X_ref=ref.X[1], U_ref=ref.U[1], rho_x=5.0, rho_u=0.1)
    with TrajoptPool(2) as pool:
        a = solve_many(task, x0s, goals, pool=pool, chunk_size=2)
        pids = {w.proc.pid for w in pool._workers}
        # ADMM references go through the pool too
        refs = AdmmRefs(np.repeat(ref.X[1:2], 6, 0), np.repeat(ref.U[1:2], 6, 0), 5.0, 0.1)
        b = solve_many(task, x0s, goals, pool=pool, refs=refs)
        assert {w.proc.pid for w in pool._workers} == pids  # same processes ...
        assert set(pool.builds.values()) == {1}  # ... each built the problem once
        # a worker dies abruptly on problem 3 (once): its problems are retried on a new worker
        flag = tmp_path / "crashed"
        c = pool.solve(task, x0s, goals, _crash_once=(3, str(flag)))
        assert flag.exists() and pool.restarts == 1
    for r in (a, c):
        np.testing.assert_array_equal(r.X, ref.X)
        np.testing.assert_array_equal(r.U, ref.U)
        np.testing.assert_array_equal(r.costs, ref.costs)
        np.testing.assert_array_equal(r.status, ref.status)
    np.testing.assert_array_equal(b.X[0], ref_x.X)


def test_a_problem_that_always_kills_its_worker_is_reported_diverged(tmp_path):
    task = make_task("kuka3-reach")
    x0s, goals = _draw(task, 3, 11)
    with TrajoptPool(2, max_attempts=2) as pool:
        # a flag path that can never be created: the worker dies on every attempt at problem 1
        with pytest.warns(RuntimeWarning, match="problem 1 killed 2 workers"):
            res = pool.solve(task, x0s, goals, chunk_size=3, _crash_once=(1, str(tmp_path / "no" / "f")))
        assert pool.restarts >= 2
    assert list(res.status) == ["converged", "diverged", "converged"]
    assert np.isnan(res.X[1]).all()


def test_ray_backend_returns_the_same_arrays_as_local():
    ray = pytest.importorskip("ray")
    task = make_task("kuka3-reach")
    x0s, goals = _draw(task, 4, 12)
    local = solve_many(task, x0s, goals, workers=1)
    try:
        remote = solve_many(task, x0s, goals, backend="ray", workers=2)
    finally:
        ray.shutdown()
    np.testing.assert_array_equal(remote.X, local.X)
    np.testing.assert_array_equal(remote.U, local.U)
    np.testing.assert_array_equal(remote.costs, local.costs)
    np.testing.assert_array_equal(remote.iterations, local.iterations)
    np.testing.assert_array_equal(remote.status, local.status)
