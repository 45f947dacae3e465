"""MuJoCo adapter: a task's robot as an ``mujoco.MjModel`` (the base the sim/ environments build on).

The model is compiled from the same URDF text that Pinocchio loads (``Task.robot_description()``:
locked joints are fixed joints at their lock angle, the mismatch variant has lighter links), so the
two engines describe the same robot. On top of the URDF this adds only:

* one motor actuator per actuated joint (gear 1, ``ctrlrange`` = the task's control limits), so
  ``data.ctrl = u`` applies the task's control;
* a site ``"ee"`` at the end-effector link's origin (the task-error point);
* ``opt.timestep = task.dt`` with the default semi-implicit Euler integrator
  (``v' = v + a dt``, ``q' = q + v' dt``: the same step as the trajectory optimizer's model).

Gravity is MuJoCo's default (0, 0, -9.81), as Pinocchio's. The URDF has no damping, friction,
armature or contacts, so ``mj_forward`` accelerations match Pinocchio's ABA.

A task with contact frames (the hopper) also gets a floor and a contact sphere per contact frame:

* a sphere of radius :data:`CONTACT_RADIUS` (massless, friction :data:`FLOOR_FRICTION`) centred on each
  contact frame (``heel``, ``toe``), and a floor plane at ``z = -CONTACT_RADIUS``, so a sphere touches
  the floor exactly when its frame is at ``z = 0``, the ground of the trajectory optimizer; only these
  spheres collide (the links have no collision geometry: a fallen hopper's links pass through the floor);
* ``opt.timestep = dt / task.sim_substeps`` (``sim_substeps`` physics steps per control step of ``dt``).

MuJoCo's contacts are soft (they penetrate a few millimetres under load and slip beyond the friction
cone) while the trajectory optimizer's are rigid and follow a fixed schedule: that difference is the
TO-vs-simulator mismatch of VERONICA §4's hopper (docs/TASKS.md).
"""

from __future__ import annotations

import functools

import mujoco
import numpy as np

from smoothpolicy.tasks import Task

EE_SITE = "ee"
CONTACT_RADIUS = 0.02  # m, the contact spheres of a contact task
FLOOR_FRICTION = 1.0  # sliding friction coefficient of the floor and the contact spheres


def build_model(task: Task) -> mujoco.MjModel:
    """A new ``MjModel`` of ``task`` (use :func:`load_model` for the cached, read-only one).

    Use ``task.mismatch_variant()`` for the model-mismatch robot.
    """
    spec = mujoco.MjSpec.from_string(task.robot_description())
    spec.option.timestep = task.dt / task.sim_substeps
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_EULER
    if task.contact_frames:
        floor = spec.worldbody.add_geom()
        floor.name = "floor"
        floor.type = mujoco.mjtGeom.mjGEOM_PLANE
        floor.size = [0.0, 0.0, 1.0]  # infinite
        floor.pos = [0.0, 0.0, -CONTACT_RADIUS]
        floor.friction = [FLOOR_FRICTION, 0.005, 0.0001]
        for frame in task.contact_frames:
            sphere = spec.body(frame).add_geom()
            sphere.name = f"{frame}_sphere"
            sphere.type = mujoco.mjtGeom.mjGEOM_SPHERE
            sphere.size = [CONTACT_RADIUS, 0.0, 0.0]
            sphere.mass = 0.0  # the URDF's masses only
            sphere.friction = [FLOOR_FRICTION, 0.005, 0.0001]
    lb, ub = task.control_limits
    for k, i in enumerate(task.actuated_indices):
        act = spec.add_actuator()
        act.name = f"motor_{task.joint_names[i]}"
        act.target = task.joint_names[i]
        act.trntype = mujoco.mjtTrn.mjTRN_JOINT
        act.ctrllimited = 1
        act.ctrlrange = [float(lb[k]), float(ub[k])]
    site = spec.body(task.ee_frame).add_site()
    site.name = EE_SITE
    model = spec.compile()
    names = tuple(model.joint(j).name for j in range(model.njnt))
    if names != task.joint_names:
        raise RuntimeError(
            f"task {task.name!r}: MuJoCo model has joints {names}; expected {task.joint_names}."
        )
    return model


@functools.lru_cache(maxsize=32)
def load_model(task: Task) -> mujoco.MjModel:
    """The cached ``MjModel`` of ``task``; do not modify it (use :func:`build_model` for a private copy)."""
    return build_model(task)


@functools.lru_cache(maxsize=32)
def _scratch(task: Task) -> mujoco.MjData:
    return mujoco.MjData(load_model(task))


@functools.lru_cache(maxsize=32)
def _free(task: Task) -> tuple[mujoco.MjModel, mujoco.MjData]:
    """The model without contacts (the same as :func:`load_model` for a task without contact frames)."""
    if not task.contact_frames:
        return load_model(task), _scratch(task)
    model = build_model(task)
    model.opt.disableflags |= mujoco.mjtDisableBit.mjDSBL_CONTACT
    return model, mujoco.MjData(model)


def forward_dynamics(task: Task, x: np.ndarray, u: np.ndarray) -> np.ndarray:
    """Joint accelerations from ``mj_forward`` with ``ctrl = u``: ``x (n, nx), u (n, nu) -> (n, nv)``.

    The contact-free dynamics (contacts disabled for a contact task): the counterpart of Pinocchio's ABA.
    """
    model, data = _free(task)
    x = np.atleast_2d(np.asarray(x, dtype=float))
    u = np.atleast_2d(np.asarray(u, dtype=float))
    out = np.empty((x.shape[0], task.nv))
    for i in range(x.shape[0]):
        data.qpos[:] = x[i, : task.nq]
        data.qvel[:] = x[i, task.nq :]
        data.ctrl[:] = u[i]
        mujoco.mj_forward(model, data)
        out[i] = data.qacc
    return out


def end_effector_position(task: Task, q: np.ndarray) -> np.ndarray:
    """World position of the end-effector site by MuJoCo kinematics: ``q (n, nq) -> (n, 3)``."""
    model, data = load_model(task), _scratch(task)
    sid = model.site(EE_SITE).id
    q = np.atleast_2d(np.asarray(q, dtype=float))
    out = np.empty((q.shape[0], 3))
    for i in range(q.shape[0]):
        data.qpos[:] = q[i]
        mujoco.mj_kinematics(model, data)
        out[i] = data.site_xpos[sid]
    return out


def task_error(task: Task, q: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """End-effector distance (m) to the goal's end-effector position: ``(n, nq), (n, nq) -> (n,)``.

    The same definition as ``smoothpolicy.trajopt.task_error`` (Pinocchio); a test checks that the
    two agree to 1e-9 m.
    """
    return np.linalg.norm(end_effector_position(task, q) - end_effector_position(task, goal), axis=-1)


def body_masses(task: Task) -> dict[str, float]:
    """Mass (kg) of every MuJoCo body of the task's model, by name."""
    model = load_model(task)
    return {model.body(b).name: float(model.body_mass[b]) for b in range(model.nbody)}
