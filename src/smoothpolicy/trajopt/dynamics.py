"""Pinocchio adapter: the task's robot as a Pinocchio model, forward dynamics, kinematics, task error.

All functions take and return plain float64 numpy arrays with a leading batch axis; Pinocchio's
types never leave this module. Models are built once per process and per task (cached).
"""

from __future__ import annotations

import functools

import numpy as np
import pinocchio

from smoothpolicy.tasks import Task


@functools.lru_cache(maxsize=32)
def pinocchio_model(task: Task) -> pinocchio.Model:
    """The Pinocchio model of ``task`` (locked joints fixed, masses of its variant), cached per task.

    Raises:
        RuntimeError: the model's joints do not match ``task.joint_names``.
    """
    model = pinocchio.buildModelFromXML(task.robot_description())
    names = tuple(model.names[i] for i in range(1, model.njoints))
    if names != task.joint_names or model.nq != task.nq or model.nv != task.nv:
        raise RuntimeError(
            f"task {task.name!r}: the robot description has joints {names}; the task expects {task.joint_names}."
        )
    if not model.existFrame(task.ee_frame):
        raise RuntimeError(f"task {task.name!r}: the robot description has no frame {task.ee_frame!r}.")
    return model


@functools.lru_cache(maxsize=32)
def _data(task: Task) -> pinocchio.Data:
    return pinocchio_model(task).createData()


def joint_torques(task: Task, u: np.ndarray) -> np.ndarray:
    """Generalized forces from controls: ``u (..., nu) -> tau (..., nv)`` (passive joints get 0)."""
    u = np.asarray(u, dtype=float)
    tau = np.zeros((*u.shape[:-1], task.nv))
    tau[..., list(task.actuated_indices)] = u
    return tau


def forward_dynamics(task: Task, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Joint accelerations by Pinocchio's ABA.

    Args:
        task: the task.
        x: ``(n, nx)`` states ``[q, v]``.
        u: ``(n, nu)`` controls.

    Returns:
        ``(n, nv)`` accelerations ``a = M(q)^-1 (tau - h(q, v))``.
    """
    model, data = pinocchio_model(task), _data(task)
    x = np.atleast_2d(np.asarray(x, dtype=float))
    tau = joint_torques(task, np.atleast_2d(u))
    out = np.empty((x.shape[0], task.nv))
    for i in range(x.shape[0]):
        out[i] = pinocchio.aba(model, data, x[i, : task.nq], x[i, task.nq :], tau[i])
    return out


def end_effector_position(task: Task, q: np.ndarray) -> np.ndarray:
    """World position of the task's end-effector point (``task.ee_frame``) by forward kinematics.

    Args:
        q: ``(n, nq)`` joint configurations (a single ``(nq,)`` is treated as ``n = 1``).

    Returns:
        ``(n, 3)`` positions in metres.
    """
    model, data = pinocchio_model(task), _data(task)
    fid = model.getFrameId(task.ee_frame)
    q = np.atleast_2d(np.asarray(q, dtype=float))
    out = np.empty((q.shape[0], 3))
    for i in range(q.shape[0]):
        pinocchio.forwardKinematics(model, data, q[i])
        out[i] = pinocchio.updateFramePlacement(model, data, fid).translation
    return out


def task_error(task: Task, q: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """End-effector distance to the goal's end-effector position, in metres.

    ``||ee(q) - ee(goal)||``: ``q (n, nq)``, ``goal (n, nq)`` -> ``(n,)``. This is the definition used
    everywhere; ``smoothpolicy.sim.model.task_error`` computes the same quantity with MuJoCo (a test
    checks that the two agree to 1e-9 m).
    """
    return np.linalg.norm(end_effector_position(task, q) - end_effector_position(task, goal), axis=-1)


def gravity_torques(task: Task, q: np.ndarray) -> np.ndarray:
    """Generalized gravity ``g(q)``: ``(n, nq) -> (n, nv)``."""
    model, data = pinocchio_model(task), _data(task)
    q = np.atleast_2d(np.asarray(q, dtype=float))
    return np.stack([pinocchio.computeGeneralizedGravity(model, data, qi).copy() for qi in q])


def total_mass(task: Task) -> float:
    """Sum of the link masses of the Pinocchio model (moving and fixed bodies)."""
    model = pinocchio_model(task)
    return float(sum(model.inertias[i].mass for i in range(model.njoints)))
