"""Batched closed-loop rollouts in MuJoCo: many episodes stepped together, one batched policy call per step.

All episodes share one ``MjModel`` (compiled by :func:`sim.model.build_model` from the task's robot
description: semi-implicit Euler with ``timestep = task.dt``, as the trajectory optimizer's model). At
every step the observations of all episodes are built at once, the controller is called once on the
``(n, obs_dim)`` batch, the controls are clipped to the task's limits, and one ``mujoco.rollout`` call
with ``nstep=1`` advances every episode's state by one ``mj_step`` in C (no per-episode Python work;
the result equals stepping one ``MjData`` per episode up to rounding, <= 1e-15).

Costs follow the task's convention (``tasks/base.py``): step ``k`` costs ``l(x_k, u_k) dt``, and the
terminal cost ``l_T(x_T)`` is added to the last step; the episode cost is their sum, the same number as
the trajectory optimizer's objective of that trajectory.

An episode whose state becomes non-finite or larger than :data:`DIVERGENCE_LIMIT` (or that MuJoCo flags
with a bad ``qpos/qvel/qacc`` warning, after which it silently resets the data) is *diverged*: its
remaining states and controls are NaN, its cost is ``inf`` and its task error NaN. Controllers are numpy callables, so this module needs
no torch.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import mujoco
import numpy as np
from mujoco import rollout as mj_rollout

from smoothpolicy.sim.disturbances import NONE, Disturbance
from smoothpolicy.sim.model import build_model, task_error
from smoothpolicy.tasks import Task

Controller = Callable[[np.ndarray], np.ndarray]
"""``obs: (n, obs_dim) float64 -> u: (n, nu)``, one call for the whole batch."""

DIVERGENCE_LIMIT = 1e8
"""A state entry beyond this magnitude (or NaN) marks the episode as diverged."""

_BAD = (mujoco.mjtWarning.mjWARN_BADQACC, mujoco.mjtWarning.mjWARN_BADQPOS, mujoco.mjtWarning.mjWARN_BADQVEL)


# -------------------------------------------------------------------------------------------- costs
def _weights(task: Task) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return (
        np.asarray(task.state_weights, dtype=float),
        np.asarray(task.control_weights, dtype=float),
        np.asarray(task.terminal_state_weights, dtype=float),
    )


def running_cost(task: Task, x: np.ndarray, u: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """``l(x, u) dt``: ``x (..., nx), u (..., nu), goal (..., nq) -> (...)``."""
    W, R, _ = _weights(task)
    dx = np.asarray(x, dtype=float) - task.goal_states(goal).reshape(np.shape(x))
    u = np.asarray(u, dtype=float)
    return 0.5 * task.dt * (np.sum(W * dx**2, axis=-1) + np.sum(R * u**2, axis=-1))


def terminal_cost(task: Task, x: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """``l_T(x)``: ``x (..., nx), goal (..., nq) -> (...)``."""
    _, _, WT = _weights(task)
    dx = np.asarray(x, dtype=float) - task.goal_states(goal).reshape(np.shape(x))
    return 0.5 * np.sum(WT * dx**2, axis=-1)


def step_costs(task: Task, X: np.ndarray, U: np.ndarray, goals: np.ndarray) -> np.ndarray:
    """Per-step costs with the terminal cost in the last step: ``X (n, K+1, nx), U (n, K, nu), goals (n, nq) -> (n, K)``."""
    X, U = np.asarray(X, dtype=float), np.asarray(U, dtype=float)
    G = np.broadcast_to(np.asarray(goals, dtype=float)[:, None, :], (X.shape[0], U.shape[1], task.nq))
    c = running_cost(task, X[:, :-1], U, G)
    c[:, -1] += terminal_cost(task, X[:, -1], np.asarray(goals, dtype=float))
    return c


# -------------------------------------------------------------------------------------------- state
def set_state(data: mujoco.MjData, task: Task, x: np.ndarray) -> None:
    """Write ``x = [q, v]`` into ``data`` (time reset to 0, controls to 0)."""
    data.qpos[:] = x[: task.nq]
    data.qvel[:] = x[task.nq :]
    data.ctrl[:] = 0.0
    data.time = 0.0


def get_state(data: mujoco.MjData) -> np.ndarray:
    """``[q, v]`` of ``data`` as a new float64 array."""
    return np.concatenate([data.qpos, data.qvel])


def bad_warnings(data: mujoco.MjData) -> int:
    """Count of MuJoCo's bad-state warnings (after one of them MuJoCo resets the data)."""
    return int(sum(data.warning[w].number for w in _BAD))


@dataclass(frozen=True)
class Rollouts:
    """A batch of ``n`` episodes of ``K`` steps.

    Attributes:
        X: ``(n, K+1, nx)`` true states (after transition noise; NaN after a divergence).
        U: ``(n, K, nu)`` controls applied (clipped to the limits).
        obs: ``(n, K, obs_dim)`` what the controller saw (with sensor noise).
        goals: ``(n, nq)`` goal configurations.
        step_cost: ``(n, K)`` per-step costs (terminal cost in the last column).
        cost: ``(n,)`` episode costs (``inf`` for a diverged episode).
        task_error: ``(n,)`` final end-effector distance to the goal (m; NaN if diverged).
        diverged: ``(n,)`` bool.
    """

    X: np.ndarray
    U: np.ndarray
    obs: np.ndarray
    goals: np.ndarray
    step_cost: np.ndarray
    cost: np.ndarray
    task_error: np.ndarray
    diverged: np.ndarray

    def __len__(self) -> int:
        return int(self.cost.shape[0])


class _BatchStepper:
    """One ``mj_step`` of every episode of a batch in a single call (``mujoco.rollout``, ``nstep=1``).

    The episodes' MuJoCo states (``mjSTATE_FULLPHYSICS``: time, qpos, qvel, ...) live in one
    ``(n, nstate)`` array; each call advances them by one step with the given controls, in C, through
    one persistent ``MjData`` (so there is no per-episode Python work).
    """

    SPEC = mujoco.mjtState.mjSTATE_FULLPHYSICS

    def __init__(self, model: mujoco.MjModel, task: Task):
        self.model, self.task = model, task
        self.substeps = int(task.sim_substeps)  # physics steps per control step
        self.data = mujoco.MjData(model)
        self.nstate = mujoco.mj_stateSize(model, self.SPEC)
        self.x_slice = slice(1, 1 + task.nx)  # qpos, qvel follow the time entry
        self.runner = mj_rollout.Rollout(nthread=0)
        self._models: list[mujoco.MjModel] = []
        probe = np.empty(self.nstate)
        set_state(self.data, task, np.arange(1.0, task.nx + 1.0))
        self.data.time = 0.5
        mujoco.mj_getState(model, self.data, probe, self.SPEC)
        if probe[0] != 0.5 or not np.array_equal(probe[self.x_slice], np.arange(1.0, task.nx + 1.0)):
            raise RuntimeError("unexpected MuJoCo state layout (time, qpos, qvel expected first).")

    def states(self, x0s: np.ndarray) -> np.ndarray:
        """``(n, nstate)`` states at time 0 for initial states ``x0s (n, nx)``."""
        S = np.empty((x0s.shape[0], self.nstate))
        for i, x0 in enumerate(x0s):
            mujoco.mj_resetData(self.model, self.data)
            set_state(self.data, self.task, x0)
            mujoco.mj_getState(self.model, self.data, S[i], self.SPEC)
        return S

    def step(self, S: np.ndarray, u: np.ndarray) -> np.ndarray:
        """States ``S (m, nstate)`` after one control step (``task.sim_substeps`` physics steps, the
        control held) with controls ``u (m, nu)``: a new ``(m, nstate)`` array."""
        m, n = S.shape[0], self.substeps
        if len(self._models) < m:
            self._models = [self.model] * m
        out = np.empty((m, n, self.nstate))
        ctrl = np.ascontiguousarray(u, dtype=np.float64).reshape(m, 1, -1)
        self.runner.rollout(
            self._models[:m],
            [self.data],
            np.ascontiguousarray(S, dtype=np.float64),
            ctrl if n == 1 else np.ascontiguousarray(np.repeat(ctrl, n, axis=1)),
            nstep=n,
            state=out,
            sensordata=np.empty((m, n, 0)),
            skip_checks=True,
        )
        return out[:, -1]


def _simulate(
    task: Task,
    x0s: np.ndarray,
    goals: np.ndarray,
    act: Callable[[int, np.ndarray], np.ndarray],
    *,
    disturbance: Disturbance,
    noise: np.ndarray | None,
    T: int,
    model: mujoco.MjModel | None,
) -> Rollouts:
    x0s = np.atleast_2d(np.asarray(x0s, dtype=float))
    n = x0s.shape[0]
    goals = np.broadcast_to(np.atleast_2d(np.asarray(goals, dtype=float)), (n, task.nq)).copy()
    if x0s.shape[1] != task.nx:
        raise ValueError(f"x0s must have shape (n, {task.nx}), got {x0s.shape}.")
    if noise is not None and noise.shape != (n, T, task.nx):
        raise ValueError(f"noise must have shape {(n, T, task.nx)}, got {noise.shape}.")
    if model is None:
        model = build_model(disturbance.sim_task(task))
    stepper = _BatchStepper(model, task)
    S = stepper.states(x0s)  # (n, nstate) MuJoCo states: time, qpos, qvel, ...
    lb, ub = task.control_limits
    X = np.full((n, T + 1, task.nx), np.nan)
    U = np.full((n, T, task.nu), np.nan)
    O = np.full((n, T, task.obs_dim), np.nan)
    X[:, 0] = x0s
    x = x0s.copy()  # last finite state of every episode (what a diverged episode keeps showing)
    with np.errstate(invalid="ignore"):
        alive = (np.abs(x0s) <= DIVERGENCE_LIMIT).all(axis=1)
    live = np.flatnonzero(alive)
    sensor = noise if disturbance.kind == "sensor" else None
    transition = noise if disturbance.kind == "transition" else None
    for t in range(T):
        seen = x if sensor is None else x + sensor[:, t]
        obs = task.observation(seen, goals)
        u = np.clip(np.asarray(act(t, obs), dtype=float).reshape(n, task.nu), lb, ub)
        every = live.size == n
        S_live = stepper.step(S if every else S[live], u if every else u[live])
        if transition is not None:
            S_live[:, stepper.x_slice] += transition[live, t]
        x_live = S_live[:, stepper.x_slice]
        with np.errstate(invalid="ignore"):
            ok = (np.abs(x_live) <= DIVERGENCE_LIMIT).all(axis=1)  # NaN compares False
        # MuJoCo resets the data of a bad qpos/qvel/qacc (> 1e10 or NaN); its clock then restarts
        ok &= np.abs(S_live[:, 0] - (t + 1) * task.dt) < 0.5 * task.dt
        if not ok.all():
            alive[live[~ok]] = False
            S_live, x_live, live = S_live[ok], x_live[ok], live[ok]
        if live.size == n:
            S[:] = S_live
        else:
            S[live] = S_live
        x[live] = x_live
        X[live, t + 1] = x_live
        U[live, t] = u[live]
        O[live, t] = obs[live]
        if live.size == 0:
            break
    with np.errstate(invalid="ignore", over="ignore"):
        c = step_costs(task, X, U, goals)
    cost = np.where(alive, c.sum(axis=1), np.inf)
    err = np.full(n, np.nan)
    if alive.any():
        err[alive] = task_error(task, X[alive, -1, : task.nq], goals[alive])
    return Rollouts(X=X, U=U, obs=O, goals=goals, step_cost=c, cost=cost, task_error=err, diverged=~alive)


def rollout_policy(
    task: Task,
    controller: Controller,
    x0s: np.ndarray,
    goals: np.ndarray,
    *,
    disturbance: Disturbance = NONE,
    noise: np.ndarray | None = None,
    T: int | None = None,
    model: mujoco.MjModel | None = None,
) -> Rollouts:
    """Closed-loop rollouts of ``controller`` from every initial state, all episodes stepped together.

    Args:
        task: the nominal task (observation, cost, limits, task error).
        controller: ``obs (n, obs_dim) -> u (n, nu)``, called once per step on the whole batch.
        x0s: ``(n, nx)`` initial states.
        goals: ``(n, nq)`` goals (or one ``(nq,)`` for all).
        disturbance: what to disturb (``mass`` simulates ``disturbance.sim_task(task)``).
        noise: ``(n, T, nx)`` noise of a ``sensor``/``transition`` disturbance
            (:func:`sim.disturbances.draw_noise`); ``None`` adds none.
        T: steps (default ``task.T``).
        model: a prebuilt ``MjModel`` to simulate (default: built for ``disturbance.sim_task(task)``).
    """
    return _simulate(
        task,
        x0s,
        goals,
        lambda t, obs: controller(obs),
        disturbance=disturbance,
        noise=noise,
        T=task.T if T is None else int(T),
        model=model,
    )


def replay_controls(
    task: Task,
    x0s: np.ndarray,
    goals: np.ndarray,
    U: np.ndarray,
    *,
    disturbance: Disturbance = NONE,
    noise: np.ndarray | None = None,
    model: mujoco.MjModel | None = None,
) -> Rollouts:
    """Open-loop replay of controls ``U (n, K, nu)`` (e.g. the trajectory optimizer's) from ``x0s (n, nx)``."""
    U = np.asarray(U, dtype=float)
    return _simulate(
        task,
        x0s,
        goals,
        lambda t, obs: U[:, t],
        disturbance=disturbance,
        noise=noise,
        T=U.shape[1],
        model=model,
    )


__all__ = [
    "Controller",
    "Rollouts",
    "bad_warnings",
    "get_state",
    "replay_controls",
    "rollout_policy",
    "running_cost",
    "set_state",
    "step_costs",
    "terminal_cost",
]
