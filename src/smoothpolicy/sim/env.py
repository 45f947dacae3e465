"""Every task as a Gymnasium environment ``smoothpolicy/<Name>-v0``, simulated in MuJoCo.

``import smoothpolicy.sim`` registers one id per task of :data:`smoothpolicy.tasks.TASKS`:
``kuka3-reach`` -> ``smoothpolicy/Kuka3Reach-v0``, ``cartpole-swingup`` -> ``smoothpolicy/CartpoleSwingup-v0``.

The contract (DESIGN.md):

* observation: ``task.observation(x, goal)`` as float32 (the policy's input);
* action: ``Box(u_lb, u_ub)``; the control is clipped to it before ``mj_step``;
* reward: ``-(step cost)``; ``info["cost"]`` is the step cost ``l(x_k, u_k) dt``, and the last step
  (``k = T - 1``) also carries the terminal cost ``l_T(x_T)``, so the undiscounted return is minus the
  trajectory optimizer's objective;
* the episode is truncated after ``task.T`` steps (never terminated); then ``info["task_error"]`` is the
  end-effector distance (m) to the goal's end-effector position;
* ``reset(seed=..., options={"x0": ..., "goal": ...})`` draws the initial state and the goal from the
  task's samplers with the environment's ``np_random`` unless given (paired evaluations pass both).

A ``disturbance`` (see :mod:`smoothpolicy.sim.disturbances`) may be given at construction: sensor
noise on the observed state, transition noise on the state, or the lighter-links model. A diverged
simulation (MuJoCo's bad-state warning or a non-finite state) terminates the episode with
``info["diverged"] = True`` and the cost of the last finite state.
"""

from __future__ import annotations

from typing import Any, ClassVar

import gymnasium as gym
import mujoco
import numpy as np

from smoothpolicy.sim.disturbances import Disturbance, parse_disturbance, uniform_linf_noise
from smoothpolicy.sim.model import build_model, task_error
from smoothpolicy.sim.rollout import bad_warnings, get_state, running_cost, set_state, terminal_cost
from smoothpolicy.tasks import TASKS, Task, make_task

NAMESPACE = "smoothpolicy"


def env_id(task_name: str) -> str:
    """Gymnasium id of a task: ``kuka3-reach`` -> ``smoothpolicy/Kuka3Reach-v0``."""
    camel = "".join(part[:1].upper() + part[1:] for part in task_name.split("-"))
    return f"{NAMESPACE}/{camel}-v0"


class TaskEnv(gym.Env):
    """A task simulated in MuJoCo (see the module docstring for the contract).

    Args:
        task: a registered task name or a :class:`Task`.
        disturbance: ``none`` (default), ``sensor:ζ``, ``transition:ζ`` or ``mass:Δ`` (or a
            :class:`Disturbance`).
        render_mode: not supported (``None`` only).
    """

    metadata: ClassVar[dict[str, Any]] = {"render_modes": []}

    def __init__(
        self,
        task: str | Task = "kuka3-reach",
        disturbance: str | Disturbance = "none",
        render_mode=None,
        holding: bool | None = None,
    ):
        if render_mode is not None:
            raise ValueError(f"render_mode {render_mode!r} is not supported; use None.")
        self.task: Task = make_task(task) if isinstance(task, str) else task
        if holding is not None:  # pick-and-place: simulate (and observe) the chosen grasp mode
            self.task = self.task.with_object(bool(holding))
        self.disturbance = parse_disturbance(disturbance)
        self.model = build_model(self.disturbance.sim_task(self.task))
        self.data = mujoco.MjData(self.model)
        lb, ub = self.task.control_limits
        self.action_space = gym.spaces.Box(lb.astype(np.float32), ub.astype(np.float32), dtype=np.float32)
        self.observation_space = gym.spaces.Box(-np.inf, np.inf, shape=(self.task.obs_dim,), dtype=np.float32)
        self._lb, self._ub = lb, ub
        self._x = np.zeros(self.task.nx)
        self._goal = np.asarray(self.task.goal_nominal, dtype=float)
        self._t = 0

    # ---------------------------------------------------------------------------------------- helpers
    def _observe(self) -> np.ndarray:
        x = self._x
        if self.disturbance.kind == "sensor":
            x = x + uniform_linf_noise(self.np_random, x.shape, self.disturbance.value)
        return self.task.observation(x, self._goal).astype(np.float32)

    @property
    def state(self) -> np.ndarray:
        """The true state ``[q, v]`` (a copy)."""
        return self._x.copy()

    @property
    def goal(self) -> np.ndarray:
        """The goal configuration of the current episode (a copy)."""
        return self._goal.copy()

    # ------------------------------------------------------------------------------------------- API
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        super().reset(seed=seed)
        options = options or {}
        task = self.task
        if options.get("x0") is not None:
            x0 = np.asarray(options["x0"], dtype=float).reshape(-1)
            if x0.shape != (task.nx,):
                raise ValueError(f"options['x0'] must have {task.nx} entries, got {x0.shape}.")
        else:
            x0 = task.sample_initial_states(1, self.np_random)[0]
        if options.get("goal") is not None:
            goal = np.asarray(options["goal"], dtype=float).reshape(-1)
            if goal.shape != (task.nq,):
                raise ValueError(f"options['goal'] must have {task.nq} entries, got {goal.shape}.")
        else:
            goal = task.sample_goals(1, self.np_random)[0]
        mujoco.mj_resetData(self.model, self.data)
        set_state(self.data, task, x0)
        self._x, self._goal, self._t = x0.copy(), goal.copy(), 0
        return self._observe(), {"x": self.state, "goal": self.goal}

    def step(self, action):
        task = self.task
        u = np.clip(np.asarray(action, dtype=float).reshape(task.nu), self._lb, self._ub)
        cost = float(running_cost(task, self._x, u, self._goal))
        before = bad_warnings(self.data)
        self.data.ctrl[:] = u
        for _ in range(task.sim_substeps):  # one control step of task.dt
            mujoco.mj_step(self.model, self.data)
        if self.disturbance.kind == "transition":
            noise = uniform_linf_noise(self.np_random, (task.nx,), self.disturbance.value)
            self.data.qpos[:] += noise[: task.nq]
            self.data.qvel[:] += noise[task.nq :]
        x = get_state(self.data)
        self._t += 1
        info: dict[str, Any] = {}
        diverged = bad_warnings(self.data) > before or not np.all(np.isfinite(x))
        if not diverged:
            self._x = x
        truncated = self._t >= task.T
        if truncated or diverged:
            cost += float(terminal_cost(task, self._x, self._goal))
            info["task_error"] = float(task_error(task, self._x[None, : task.nq], self._goal[None])[0])
        info["cost"] = cost
        if diverged:
            info["diverged"] = True
        return self._observe(), -cost, bool(diverged), bool(truncated and not diverged), info


def register_envs() -> list[str]:
    """Register ``smoothpolicy/<Name>-v0`` for every task (idempotent); return the ids."""
    ids = []
    for name in TASKS:
        eid = env_id(name)
        if eid not in gym.registry:
            gym.register(
                id=eid,
                entry_point="smoothpolicy.sim.env:TaskEnv",
                kwargs={"task": name},
                max_episode_steps=make_task(name).T,
                disable_env_checker=False,
            )
        ids.append(eid)
    return ids


__all__ = ["NAMESPACE", "TaskEnv", "env_id", "register_envs"]
