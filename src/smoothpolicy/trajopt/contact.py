"""Trajectory optimization through contact: Crocoddyl's rigid contact models over a fixed schedule.

For a task with a ``contact_schedule`` (the hopper), every running knot is one control step of ``dt``
(so ``X (T+1, nx)``, ``U (T, nu)`` keep their shapes) and its dynamics follow the knot's phase:

* **stance**: ``DifferentialActionModelContactFwdDynamics`` with three non-redundant 1D contacts on the
  rigid foot: the first contact frame (the heel) along world x and z, every other frame (the toe)
  along z (two 2D contacts on one rigid planar foot would be rank-deficient; Crocoddyl's contact-force
  residual supports 1D, 3D and 6D contacts, not 2D, hence 1D + 1D + 1D). The tangential contact sits
  on an extra frame at the heel (``<heel>_tangent``, added to this problem's copy of the Pinocchio
  model) so that every frame carries one contact. Baumgarte stabilization: ``a_c = −K_p (p − p_ref) −
  K_d v_c`` with ``p_ref = 0`` (the ground) on the normal contacts and ``K_p = 0`` on the tangential
  one; on the first stance knot after a flight (touchdown) ``K_p = 0`` and ``K_d = 1/dt``, which
  absorbs the landing velocity of the contact points in one step (a plastic impact without an impulse
  knot, which would break the fixed shapes).
* **flight**: ``DifferentialActionModelFreeFwdDynamics``.

All integrated by ``IntegratedActionModelEuler`` (semi-implicit Euler, as the free problem). Costs
(Crocoddyl C++ models only): the task's goal tracking and control regularization and the ADMM consensus
terms exactly as :class:`~smoothpolicy.trajopt.problem.TaskProblem`, plus

* stance: a quadratic barrier keeping each normal contact force ``≥ CONTACT.min_force``;
* flight: a quadratic barrier keeping each contact point above a clearance profile
  ``CONTACT.clearance · sin(π j / n)`` (knot ``j`` of ``n``);
* touchdown knot: each contact point's height (to 0, weighted quadratic), so the foot lands flat on
  the ground where the contact takes over.

Passive joints (the root) have their torque pinned to 0 by the BoxFDDP bounds, as in ``TaskProblem``.
:func:`contact_knot_terms` is the numpy reference of the extra terms (constrained dynamics solved as a
KKT system with Pinocchio quantities, independent of Crocoddyl's contact code).
"""

from __future__ import annotations

import dataclasses
import functools
import math
from dataclasses import dataclass

import crocoddyl
import numpy as np
import pinocchio

from smoothpolicy.tasks import Task
from smoothpolicy.trajopt.dynamics import pinocchio_model
from smoothpolicy.trajopt.problem import Solution, SolverSettings, TaskProblem


@dataclass(frozen=True)
class ContactSettings:
    """The contact terms of the problem (one setting for every contact task).

    Attributes:
        kp: Baumgarte position gain of the normal contacts on regular stance knots (1/s²).
        kd: Baumgarte velocity gain on regular stance knots (1/s); touchdown knots use ``1/dt``.
        min_force: lower bound (N) of every normal contact force (a quadratic barrier below it).
        w_force: weight of that barrier.
        clearance: apex (m) of the flight clearance profile of every contact point.
        w_clearance: weight of the clearance barrier.
        w_touchdown: weight of the contact points' height on a touchdown knot.
        restarts: when BoxFDDP stops short of convergence (its regularization ran out: a line search
            that found no descent), it is restarted from its own (feasible) result with fresh
            regularization, at most this many times, while the cost decreases.
    """

    kp: float = 100.0
    kd: float = 20.0
    min_force: float = 1.0
    w_force: float = 1.0
    clearance: float = 0.03
    w_clearance: float = 1e5
    w_touchdown: float = 1e6
    restarts: int = 6


CONTACT = ContactSettings()


@dataclass(frozen=True)
class KnotContact:
    """What knot ``k`` of a contact task does (shared by the Crocoddyl problem and its numpy reference).

    Attributes:
        phase: ``"stance"`` or ``"flight"``.
        kp: position gain of the normal contacts (stance).
        kd: velocity gain of every contact (stance).
        touchdown: first stance knot after a flight.
        clearance: lower bound (m) of every contact point's height (flight; 0 in stance).
    """

    phase: str
    kp: float
    kd: float
    touchdown: bool
    clearance: float


def knot_contacts(task: Task, settings: ContactSettings = CONTACT) -> tuple[KnotContact, ...]:
    """The contact role of every running knot ``k = 0..T-1`` of ``task``'s schedule."""
    out: list[KnotContact] = []
    prev = None
    for phase, n in task.contact_schedule:
        for j in range(int(n)):
            if phase == "stance":
                td = j == 0 and prev == "flight"
                out.append(KnotContact("stance", 0.0 if td else settings.kp,
                                       1.0 / task.dt if td else settings.kd, td, 0.0))  # fmt: skip
            else:
                out.append(
                    KnotContact("flight", 0.0, 0.0, False, settings.clearance * math.sin(math.pi * j / n))
                )
        prev = phase
    return tuple(out)


def _tangent_frame(name: str) -> str:
    return f"{name}_tangent"


@functools.lru_cache(maxsize=16)
def contact_model(task: Task) -> pinocchio.Model:
    """The task's Pinocchio model plus a frame ``<first contact>_tangent`` at the first contact frame."""
    model = pinocchio.Model(pinocchio_model(task))
    for f in task.contact_frames:
        if not model.existFrame(f):
            raise RuntimeError(f"task {task.name!r}: the robot description has no contact frame {f!r}.")
    first = model.frames[model.getFrameId(task.contact_frames[0])]
    model.addFrame(
        pinocchio.Frame(_tangent_frame(task.contact_frames[0]), first.parentJoint, first.parentFrame,
                        first.placement, pinocchio.FrameType.OP_FRAME)
    )  # fmt: skip
    return model


# Tangential (world x) and normal (world z) axes of the 1D contacts: ContactModel1D acts along the z axis
# of the rotation it is given.
_R_TANGENT = pinocchio.utils.rotate("y", -math.pi / 2)
_R_NORMAL = np.eye(3)


class ContactTaskProblem(TaskProblem):
    """The shooting problem of a contact task and its BoxFDDP solver, built once and reused.

    Same public interface as :class:`TaskProblem` (``solve``, ``rollout``); ``step(k, x, u)`` is one
    step of knot ``k``'s dynamics. Solves are pure functions of their inputs.
    """

    def __init__(self, task: Task, settings: ContactSettings = CONTACT):
        if not task.has_contacts:
            raise ValueError(f"task {task.name!r} has no contact schedule; use TaskProblem.")
        self.task = task
        self.settings = settings
        model = contact_model(task)
        self._model = model
        lb, ub, wu = self._init_actuation(model)  # the root joints are passive: never fully actuated
        nv, nx, dt = task.nv, task.nx, task.dt
        ids = {f: model.getFrameId(f) for f in task.contact_frames}
        tangent = model.getFrameId(_tangent_frame(task.contact_frames[0]))
        self._frame_ids = ids
        self._goal_res = []
        self._admm_x = []
        self._admm_u = []
        self.knots = knot_contacts(task, settings)
        inf = np.inf

        def common(costs: crocoddyl.CostModelSum, terminal: bool) -> None:
            w_goal = np.asarray(task.terminal_state_weights if terminal else task.state_weights, dtype=float)
            goal = crocoddyl.ResidualModelState(self._state, np.zeros(nx), nv)
            costs.addCost("goal", crocoddyl.CostModelResidual(
                self._state, crocoddyl.ActivationModelWeightedQuad(w_goal), goal), 1.0)  # fmt: skip
            self._goal_res.append(goal)
            xres = crocoddyl.ResidualModelState(self._state, np.zeros(nx), nv)
            xact = crocoddyl.ActivationModelWeightedQuad(np.zeros(nx))
            costs.addCost("admm_x", crocoddyl.CostModelResidual(self._state, xact, xres), 1.0, False)
            self._admm_x.append((costs, xres, xact, 1.0 if terminal else 1.0 / dt))
            if terminal:
                return
            costs.addCost("control", crocoddyl.CostModelResidual(
                self._state, crocoddyl.ActivationModelWeightedQuad(wu),
                crocoddyl.ResidualModelControl(self._state, nv)), 1.0)  # fmt: skip
            ures = crocoddyl.ResidualModelControl(self._state, np.zeros(nv))
            uact = crocoddyl.ActivationModelWeightedQuad(np.zeros(nv))
            costs.addCost("admm_u", crocoddyl.CostModelResidual(self._state, uact, ures), 1.0, False)
            self._admm_u.append((costs, ures, uact))

        def knot(kc: KnotContact) -> crocoddyl.IntegratedActionModelEuler:
            costs = crocoddyl.CostModelSum(self._state, nv)
            common(costs, terminal=False)
            if kc.phase == "stance":
                contacts = crocoddyl.ContactModelMultiple(self._state, nv)
                contacts.addContact("tangent", crocoddyl.ContactModel1D(
                    self._state, tangent, 0.0, pinocchio.LOCAL_WORLD_ALIGNED, _R_TANGENT, nv,
                    np.array([0.0, kc.kd])))  # fmt: skip
                for f, fid in ids.items():
                    contacts.addContact(f"normal_{f}", crocoddyl.ContactModel1D(
                        self._state, fid, 0.0, pinocchio.LOCAL_WORLD_ALIGNED, _R_NORMAL, nv,
                        np.array([kc.kp, kc.kd])))  # fmt: skip
                    barrier = crocoddyl.ActivationModelQuadraticBarrier(
                        crocoddyl.ActivationBounds(np.array([settings.min_force]), np.array([inf]))
                    )
                    force = crocoddyl.ResidualModelContactForce(
                        self._state, fid, pinocchio.Force.Zero(), 1, nv
                    )
                    costs.addCost(f"force_{f}", crocoddyl.CostModelResidual(self._state, barrier, force),
                                  settings.w_force)  # fmt: skip
                    if kc.touchdown:
                        height = crocoddyl.ResidualModelFrameTranslation(self._state, fid, np.zeros(3), nv)
                        costs.addCost(f"touchdown_{f}", crocoddyl.CostModelResidual(
                            self._state, crocoddyl.ActivationModelWeightedQuad(np.array([0.0, 0.0, 1.0])), height),
                            settings.w_touchdown)  # fmt: skip
                dam = crocoddyl.DifferentialActionModelContactFwdDynamics(
                    self._state, self._act, contacts, costs, 0.0, True)  # fmt: skip
            else:
                for f, fid in ids.items():
                    if kc.clearance <= 0:
                        continue
                    barrier = crocoddyl.ActivationModelQuadraticBarrier(
                        crocoddyl.ActivationBounds(
                            np.array([-inf, -inf, kc.clearance]), np.array([inf, inf, inf])
                        )
                    )
                    pos = crocoddyl.ResidualModelFrameTranslation(self._state, fid, np.zeros(3), nv)
                    costs.addCost(f"clearance_{f}", crocoddyl.CostModelResidual(self._state, barrier, pos),
                                  settings.w_clearance)  # fmt: skip
                dam = crocoddyl.DifferentialActionModelFreeFwdDynamics(self._state, self._act, costs)
            dam.u_lb, dam.u_ub = lb, ub
            return crocoddyl.IntegratedActionModelEuler(dam, dt)

        running = [knot(kc) for kc in self.knots]
        tcosts = crocoddyl.CostModelSum(self._state, nv)
        common(tcosts, terminal=True)
        terminal = crocoddyl.IntegratedActionModelEuler(
            crocoddyl.DifferentialActionModelFreeFwdDynamics(self._state, self._act, tcosts), 0.0
        )
        self._problem = crocoddyl.ShootingProblem(np.zeros(nx), running, terminal)
        self._problem.nthreads = 1
        self._solver = crocoddyl.SolverBoxFDDP(self._problem)
        self._rho_x_on = False
        self._rho_u_on = False
        self._step_data = [m.createData() for m in running]

    def solve(self, x0: np.ndarray, goal: np.ndarray, *, settings: SolverSettings | None = None,
              **kw: np.ndarray | float | None) -> Solution:  # fmt: skip
        """:meth:`TaskProblem.solve` (same arguments), restarted from its own result while it stops
        short of convergence and its cost still falls (``ContactSettings.restarts``); ``iterations``
        counts every BoxFDDP iteration."""
        settings = settings or SolverSettings()
        sol = super().solve(x0, goal, settings=settings, **kw)
        total = sol.iterations
        for _ in range(self.settings.restarts):
            if sol.status != "not_converged":
                break
            kw2 = {**kw, "X_init": sol.X, "U_init": sol.U}
            nxt = super().solve(x0, goal, settings=settings, **kw2)
            total += nxt.iterations
            if not nxt.cost < sol.cost:
                break
            sol = nxt
        return dataclasses.replace(sol, iterations=total)

    def _cold_start(self, x0: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
        """A hop-shaped guess (see :func:`hop_guess`) and the static stance torques at ``x0``."""
        u = np.zeros(self._nu_full)
        lb, ub = self.task.control_limits
        u[self._act_idx] = np.clip(static_stance_torques(self.task, x0[: self.task.nq]), lb, ub)
        X = hop_guess(self.task, x0, self._goal)
        return list(X), [u.copy() for _ in range(self.task.T)]

    def _set_goal(self, goal: np.ndarray) -> None:
        super()._set_goal(goal)
        self._goal = np.asarray(goal, dtype=float).copy()

    def step(self, k: int, x: np.ndarray, u: np.ndarray) -> np.ndarray:
        """One step of knot ``k``'s dynamics (the last knot's for ``k >= T``): ``x (nx,), u (nu,) -> (nx,)``."""
        k = min(int(k), self.task.T - 1)
        u_full = np.zeros(self._nu_full)
        u_full[self._act_idx] = u
        model, data = self._problem.runningModels[k], self._step_data[k]
        model.calc(data, np.asarray(x, dtype=float), u_full)
        return np.array(data.xnext)

    def rollout(self, x0: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Integrate the schedule's knot dynamics: ``x0 (nx,)``, ``U (K, nu)`` -> ``(K+1, nx)``; knots past
        ``T`` repeat the last knot's phase."""
        X = np.empty((len(U) + 1, self.task.nx))
        X[0] = x0
        for k, u in enumerate(U):
            X[k + 1] = self.step(k, X[k], u)
        return X

    def contact_forces(self, X: np.ndarray, U: np.ndarray) -> np.ndarray:
        """Crocoddyl's contact forces along a trajectory: ``X (T+1, nx), U (T, nu) -> (T, 1 + nc)`` with
        columns ``[tangential (x) at the first frame, normal (z) at every contact frame]`` in N (ground on
        robot); NaN on flight knots."""
        out = np.full((self.task.T, 1 + len(self.task.contact_frames)), np.nan)
        u_full = np.zeros(self._nu_full)
        for k, kc in enumerate(self.knots):
            if kc.phase != "stance":
                continue
            u_full[self._act_idx] = U[k]
            model, data = self._problem.runningModels[k], self._step_data[k]
            model.calc(data, np.asarray(X[k], dtype=float), u_full)
            cd = data.differential.multibody.contacts.contacts
            names = ["tangent"] + [f"normal_{f}" for f in self.task.contact_frames]
            out[k] = [float(cd[n].f.linear[2]) for n in names]
        return out


# ----------------------------------------------------------------------- numpy reference (Pinocchio)
def _kinematics(task: Task, q: np.ndarray, v: np.ndarray):
    model = contact_model(task)
    data = model.createData()
    pinocchio.computeJointJacobians(model, data, q)
    pinocchio.forwardKinematics(model, data, q, v, np.zeros(task.nv))
    pinocchio.updateFramePlacements(model, data)
    return model, data


def contact_kkt(task: Task, x: np.ndarray, u: np.ndarray, kc: KnotContact) -> tuple[np.ndarray, np.ndarray]:
    """Constrained dynamics of a stance knot as a KKT system (numpy, Pinocchio quantities).

    Rows of the constraint: world x of the first contact frame, world z of every contact frame; the
    constraint acceleration is ``J a + J̇ v = −K_p (p_z − 0) − K_d J v`` (``K_p`` on the normal rows only).

    Returns:
        ``(a (nv,), f (1 + nc,))``: accelerations and ground-on-robot forces ``[f_x, f_z...]`` (N).
    """
    nq = task.nq
    q, v = x[:nq], x[nq:]
    model, data = _kinematics(task, q, v)
    M = pinocchio.crba(model, data, q)
    M = np.triu(M) + np.triu(M, 1).T
    h = pinocchio.rnea(model, data, q, v, np.zeros(task.nv))
    rows, drift = [], []
    frames = [(task.contact_frames[0], 0)] + [(f, 2) for f in task.contact_frames]
    for n, (f, axis) in enumerate(frames):
        fid = model.getFrameId(f)
        J = pinocchio.getFrameJacobian(model, data, fid, pinocchio.LOCAL_WORLD_ALIGNED)[axis]
        acc = pinocchio.getFrameClassicalAcceleration(model, data, fid, pinocchio.LOCAL_WORLD_ALIGNED).linear[
            axis
        ]
        kp = kc.kp if n > 0 else 0.0
        rows.append(J)
        drift.append(acc + kp * data.oMf[fid].translation[axis] + kc.kd * (J @ v))
    J = np.array(rows)
    tau = np.zeros(task.nv)
    tau[list(task.actuated_indices)] = u
    nc = J.shape[0]
    K = np.block([[M, -J.T], [J, np.zeros((nc, nc))]])
    sol = np.linalg.solve(K, np.concatenate([tau - h, -np.array(drift)]))
    return sol[: task.nv], sol[task.nv :]


def frame_positions(task: Task, q: np.ndarray) -> np.ndarray:
    """World positions of the contact frames: ``q (n, nq) -> (n, nc, 3)``."""
    model = contact_model(task)
    data = model.createData()
    q = np.atleast_2d(np.asarray(q, dtype=float))
    ids = [model.getFrameId(f) for f in task.contact_frames]
    out = np.empty((q.shape[0], len(ids), 3))
    for i, qi in enumerate(q):
        pinocchio.framesForwardKinematics(model, data, qi)
        out[i] = [data.oMf[f].translation for f in ids]
    return out


def contact_knot_terms(
    task: Task, X: np.ndarray, U: np.ndarray, settings: ContactSettings = CONTACT
) -> float:
    """The contact terms of the objective (force and clearance barriers, touchdown height), in numpy.

    ``X (T+1, nx)``, ``U (T, nu)``; each running term is multiplied by ``dt`` as Crocoddyl does.
    """
    total = 0.0
    P = frame_positions(task, X[:-1, : task.nq])
    for k, kc in enumerate(knot_contacts(task, settings)):
        if kc.phase == "stance":
            _, f = contact_kkt(task, X[k], U[k], kc)
            viol = np.minimum(f[1:] - settings.min_force, 0.0)
            c = 0.5 * settings.w_force * np.sum(viol**2)
            if kc.touchdown:
                c += 0.5 * settings.w_touchdown * np.sum(P[k, :, 2] ** 2)
        else:
            viol = np.minimum(P[k, :, 2] - kc.clearance, 0.0) if kc.clearance > 0 else np.zeros(1)
            c = 0.5 * settings.w_clearance * np.sum(viol**2)
        total += c * task.dt
    return float(total)


def hop_guess(task: Task, x0: np.ndarray, goal: np.ndarray) -> np.ndarray:
    """A state guess ``(T+1, nx)`` shaped like the schedule's hop (not dynamically consistent).

    ``rootx`` stays at ``x0``'s before the first flight, at the goal's after the last one and moves
    linearly during flight; ``rootz`` is the standing height (interpolated between ``x0`` and the goal)
    plus a ballistic arc ``g τ (T_f − τ) / 2`` in each flight; the joint angles move linearly from ``x0``
    to the goal; velocities are the backward differences (``q_{k+1} = q_k + v_{k+1} dt``).
    """
    T, dt, nq = task.T, task.dt, task.nq
    q0, qg = np.asarray(x0, dtype=float)[:nq], np.asarray(goal, dtype=float)
    phases = (*task.knot_phases, task.knot_phases[-1])
    flight = np.array([p == "flight" for p in phases])
    n_flight = max(1, int(flight.sum()))
    s_all = np.linspace(0.0, 1.0, T + 1)
    s_x = np.concatenate([[0.0], np.cumsum(flight[:-1])]) / n_flight  # progress of the flights
    Q = q0 + s_all[:, None] * (qg - q0)
    Q[:, 0] = q0[0] + s_x * (qg[0] - q0[0])
    k = 0
    for phase, n in task.contact_schedule:
        if phase == "flight":
            tau = np.arange(1, n + 1) * dt
            Q[k + 1 : k + n + 1, 1] += 9.81 * tau * (n * dt - tau) / 2.0
        k += int(n)
    V = np.zeros_like(Q)
    V[1:] = np.diff(Q, axis=0) / dt
    return np.concatenate([Q, V], axis=1)


def static_stance_torques(task: Task, q: np.ndarray) -> np.ndarray:
    """Actuated torques ``(nu,)`` holding configuration ``q (nq,)`` at rest with every contact on the ground.

    Solves ``g(q) = Sᵀ τ + Jᵀ f`` for the actuated torques ``τ`` and the contact forces ``f`` (as many
    unknowns as equations for the planar hopper: 2 torques + 3 force components = 5 joints; least
    squares otherwise).
    """
    model, data = _kinematics(task, np.asarray(q, dtype=float), np.zeros(task.nv))
    g = pinocchio.computeGeneralizedGravity(model, data, q)
    frames = [(task.contact_frames[0], 0)] + [(f, 2) for f in task.contact_frames]
    J = np.array([pinocchio.getFrameJacobian(model, data, model.getFrameId(f), pinocchio.LOCAL_WORLD_ALIGNED)[a]
                  for f, a in frames])  # fmt: skip
    S = np.zeros((task.nu, task.nv))
    S[np.arange(task.nu), list(task.actuated_indices)] = 1.0
    A = np.concatenate([S.T, J.T], axis=1)
    sol = np.linalg.lstsq(A, g, rcond=None)[0]
    return sol[: task.nu]


__all__ = [
    "CONTACT",
    "ContactSettings",
    "ContactTaskProblem",
    "KnotContact",
    "contact_kkt",
    "contact_knot_terms",
    "contact_model",
    "frame_positions",
    "hop_guess",
    "knot_contacts",
    "static_stance_torques",
]
