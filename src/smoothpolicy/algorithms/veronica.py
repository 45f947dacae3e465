"""VERONICA: trajectory optimization and adversarially regularized policy learning coupled by ADMM.

VERONICA Algorithm 1 (Eq. 2–8) with the policy update of Algorithm 2 (Eq. 6–10). Per ADMM iteration p:

1. primal TO update (Eq. 3): solve the N trajectory problems with consensus terms
   ``ρ_x/2 ||x − (x_PL − λ_x)||² + ρ_u/2 ||u − (u_PL − λ_u)||²`` (off at the first iteration);
2. policy update (Eq. 4/6): behaviour cloning on ``(X_PL, U_PL)`` plus α × the smoothness regularizer;
3. primal PL update (Eq. 5): ``u_PL`` in closed form given ``x_PL``, ``x_PL`` by gradient steps;
4. dual update (Eq. 8): ``λ += X_TO − X_PL`` (and for U).

The strength of the coupling is :attr:`VeronicaConfig.coupling`, the per-point weight of the BC term in
step 3 (``pl_pull`` and ``to_shift`` in metrics.jsonl measure how much the PL step and the TO move).
Behaviour cloning (``smoothpolicy train bc``) is the same loop with the coupling off: one TO pass, then
the same schedule of policy updates on the TO data, so the two compare at equal epochs.

The patience rule watches Q_BC on ``holdout`` TO solutions that are never trained on, and the run returns
(``policy.pt``) the policy of the iteration where that was lowest; ``policy-last.pt`` is the last one.
The run folder (a :class:`smoothpolicy.runs.RunFolder`) also gets ``config.json``, ``metrics.jsonl`` (one
record per iteration), TensorBoard logs, a checkpoint after every iteration and ``eval-model.json``.
"""

from __future__ import annotations

import copy
import dataclasses
import math
import time
from collections.abc import Callable
from dataclasses import asdict, dataclass, field
from pathlib import Path
from types import MappingProxyType, SimpleNamespace
from typing import Any, Literal

import numpy as np
import torch

from smoothpolicy.algorithms.policy_fit import (
    FitConfig,
    NonFiniteLossError,
    bc_loss,
    fit_policy,
    next_points,
    observation_torch,
    state_policy,
    to_points,
)
from smoothpolicy.config import check
from smoothpolicy.policies import ControlPolicy, make_policy, save_policy
from smoothpolicy.runio import UsageError
from smoothpolicy.runs import RunFolder, eval_file_name
from smoothpolicy.tasks import TASKS, Task, make_task
from smoothpolicy.trajopt import AdmmRefs, SolverSettings, TrajoptPool, solve_many
from smoothpolicy.trajopt.closed_loop import rollout_controller

CHECKPOINT_FORMAT = 1
HOLDOUT_WORD = 9_001  # entropy [seed, 9001] of the patience rule's held-out problems (no split uses it)


@dataclass(frozen=True)
class VeronicaConfig(FitConfig):
    """Every setting of a VERONICA (or BC) run; ``config.json`` is this record.

    The policy-update fields (``reg``, ``alpha``, ``eps``, ``adv_steps``, ``lr_adv``, ``init_std``,
    ``gaussian_std``, ``norm``, ``spatial_std``, ``lcp_projections``, ``epochs``, ``batch_size``, ``lr``, ``weight_decay``, ``grad_clip``,
    ``average_fraction``) are
    :class:`~smoothpolicy.algorithms.policy_fit.FitConfig`'s, inherited (declared once, there); only the
    default of ``epochs`` differs.

    Attributes:
        task: registered task name (``smoothpolicy tasks``).
        algorithm: ``veronica`` (ADMM) or ``bc`` (one TO pass, one policy update).
        seed: seeds the initial states, goals, policy weights, batches and perturbations.
        num_trajectories: N, the number of TO problems (initial state + goal each).
        admm_iterations: maximum number of ADMM iterations P.
        patience: stop once Q_BC has not decreased for this many iterations (the paper's rule).
        primal_tol: stop when the primal residual (RMS of X_TO − X_PL) falls below this ...
        dual_tol: ... and the dual residual (ρ_x · RMS change of X_PL) below this.
        rho_x: ADMM state penalty ρ_x.
        rho_u: ADMM control penalty ρ_u.
        coupling: per-point weight w of the behaviour-cloning term ``||π(x) − u||²`` in the primal PL
            update (Eq. 5), against ``ρ_x/2, ρ_u/2`` of the consensus terms. For a fixed state the PL
            control moves the fraction ``w / (w + ρ_u/2)`` of the way from the TO's control toward the
            policy's (``pl_pull`` in metrics.jsonl). The paper's Q_BC is a mean over points,
            ``w = 1/N`` (``paper`` preset), which makes the coupling close to inert for large N;
            ``0`` switches it off: the PL step returns the TO solution, the TO is not re-solved, and
            VERONICA is behaviour cloning on the TO data (``train bc`` is exactly that).
        holdout: TO problems held out of training (their own initial states and goals, solved once
            without consensus terms); the patience rule and the returned policy use Q_BC on them
            (``q_bc_holdout``), never the evaluation starts. ``0``: the training Q_BC is used.
        pl_steps: Adam steps of the primal PL update of x_PL.
        pl_lr: step size of those steps.
        network: ``mlp`` or ``residual_mlp`` (3 hidden layers of ``hidden[0]`` with a skip).
        hidden: hidden widths.
        activation: hidden activation.
        spectral_norm: spectral normalization of every linear layer (Miyato et al. 2018; the
            ``spectral-norm`` method of docs/SMOOTHNESS.md, usually with ``reg none``).
        augment: perturbed copies of every training point labelled by the TO's own feedback law
            ``u* − K (x − x*)`` (``K`` from the first, consensus-free TO pass) (our addition, in the spirit of Mordatch & Todorov 2014; 0 = the paper's
            plain behaviour cloning). It teaches the policy how to correct a deviation, which an
            unstable task such as the cart-pole's upright balance needs.
        augment_std_q: std of the position part of those perturbations (rad or m).
        augment_std_v: std of the velocity part (rad/s or m/s).
        on_policy: training starts whose closed-loop roll-out under the current policy (on the TO
            model) is added to the data after every policy update but the last, each visited state
            labelled by the TO's feedback law at the same knot, ``u_PL,t − K_t (x − x_PL,t)``
            (DAgger, Ross et al. 2011, with the DDP's local policy as the expert; our addition).
            The visited states accumulate over iterations and are relabelled against the current
            PL trajectory each time; ``0`` = off (the paper).
        solver_max_iter: BoxFDDP iteration cap per solve.
        workers: TO worker processes (none: all CPUs; 0 or 1: in this process).
        backend: ``local`` (processes) or ``ray`` (a Ray cluster at ``address``).
        address: Ray cluster address (``None`` starts a local Ray instance).
        device: ``auto``, ``cpu`` or ``cuda`` for the policy training.
        torch_threads: CPU threads for the policy training; the papers' small networks train several
            times faster on one thread than on two (measured: docs/BENCHMARKS.md).
        eval_episodes: held-out initial states for the final closed-loop check on the TO model.
    """

    task: str = "cartpole-swingup"
    algorithm: Literal["veronica", "bc"] = "veronica"
    seed: int = 0
    num_trajectories: int = 100
    admm_iterations: int = 5
    patience: int = 2
    primal_tol: float = 1e-4
    dual_tol: float = 1e-4
    rho_x: float = 1.0
    rho_u: float = 1.0
    coupling: float = 1.0
    holdout: int = 20
    pl_steps: int = 20
    pl_lr: float = 1e-3
    network: Literal["mlp", "residual_mlp"] = "mlp"
    hidden: tuple[int, ...] = (8, 8)
    activation: str = "tanh"
    spectral_norm: bool = False
    epochs: int = 50  # FitConfig's field (its meaning there); VERONICA's default per ADMM iteration
    augment: int = 0
    augment_std_q: float = 0.05
    augment_std_v: float = 0.2
    on_policy: int = 0
    solver_max_iter: int = 200
    workers: int | None = None
    backend: Literal["local", "ray"] = "local"
    address: str | None = None
    device: Literal["auto", "cpu", "cuda"] = "auto"
    torch_threads: int = 1
    eval_episodes: int = 100

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise UsageError(
                f"task {self.task!r} is not registered; choose one of {', '.join(sorted(TASKS))}."
            )
        check(
            self,
            positive_int="num_trajectories admm_iterations patience batch_size solver_max_iter torch_threads".split(),
            nonneg_int=(
                "epochs",
                "adv_steps",
                "pl_steps",
                "eval_episodes",
                "augment",
                "holdout",
                "on_policy",
                "lcp_projections",
            ),
            positive=("eps", "lr", "grad_clip", "spatial_std"),
            nonneg=(
                "alpha rho_x rho_u coupling lr_adv init_std gaussian_std weight_decay pl_lr primal_tol dual_tol"
            ).split(),
            fraction=("average_fraction",),
            widths=("hidden",),
        )
        if self.workers is not None and self.workers < 0:
            raise UsageError(f"workers must be >= 0 (0 solves in this process), got {self.workers!r}.")
        if self.device == "cuda" and not torch.cuda.is_available():
            raise UsageError(
                "device 'cuda' was asked for but torch sees no CUDA GPU; use --device cpu or auto."
            )

    def validate(self) -> VeronicaConfig:
        """``self`` (a config validates itself when it is made, in ``__post_init__``)."""
        return self

    def fit_config(self) -> FitConfig:
        """The policy-update part of this config."""
        return FitConfig(**{f.name: getattr(self, f.name) for f in dataclasses.fields(FitConfig)})

    def to_json(self) -> dict[str, Any]:
        data = asdict(self)
        data["grad_clip"] = None if math.isinf(self.grad_clip) else self.grad_clip
        return data

    @staticmethod
    def from_json(data: dict[str, Any]) -> VeronicaConfig:
        data = dict(data)
        known = {f.name for f in dataclasses.fields(VeronicaConfig)}
        unknown = sorted(set(data) - known)
        if unknown:
            raise UsageError(f"config.json has unknown fields {unknown}; it was written by another program.")
        if data.get("grad_clip") is None:
            data["grad_clip"] = math.inf
        if "hidden" in data:
            data["hidden"] = tuple(data["hidden"])
        return VeronicaConfig(**data)


# ----------------------------------------------------------------------------------------- presets
# Presets are named config instances (DESIGN.md conventions, 2): one frozen VeronicaConfig per task and
# preset, written out in full where it differs from the defaults; a run's config is one of them with the
# options given (``dataclasses.replace``), never a dict merged into another. VERONICA Appendix D:
# ``paper`` is the paper's setting; ``quick`` fits a 2-core laptop (cart-pole in a few minutes, kuka3 in
# well under 20) and still gives a policy that reaches its goals.
PAPER: MappingProxyType[str, VeronicaConfig] = MappingProxyType({
    "cartpole-swingup": VeronicaConfig(
        task="cartpole-swingup", num_trajectories=1000, coupling=1 / 1000, hidden=(8, 8), epochs=300,
        admm_iterations=15, lr=1e-3, lr_adv=5e-4, eps=1e-2, adv_steps=1, rho_x=10.0, augment=4),
    "kuka3-reach": VeronicaConfig(
        task="kuka3-reach", num_trajectories=5000, coupling=1 / 5000, hidden=(64, 64), epochs=300,
        admm_iterations=15, lr=1e-3, lr_adv=5e-3, eps=5e-3, adv_steps=1, rho_x=10.0),
    "kuka3-pickplace": VeronicaConfig(
        task="kuka3-pickplace", num_trajectories=5000, coupling=1 / 5000, hidden=(64, 64), epochs=300,
        admm_iterations=15, lr=1e-3, lr_adv=5e-3, eps=5e-3, adv_steps=1, rho_x=10.0),
    "kuka5-reach": VeronicaConfig(
        task="kuka5-reach", num_trajectories=5000, coupling=1 / 5000, hidden=(64, 64, 64), epochs=300,
        admm_iterations=15, lr=1e-3, lr_adv=5e-3, eps=5e-3, adv_steps=1, rho_x=10.0),
    "kuka7-reach": VeronicaConfig(
        task="kuka7-reach", num_trajectories=25000, coupling=1 / 25000, network="residual_mlp", hidden=(256,),
        epochs=100, admm_iterations=15, lr=1e-3, lr_adv=1e-4, eps=5e-3, adv_steps=1, grad_clip=1.0,
        rho_x=10.0),
    # Appendix D: "a fully connected network with 3 hidden layers and 24 units each"; the paper gives no
    # other hopper setting, so the rest follows the kuka3 row (N, epochs, iterations, ε).
    "hopper-hop": VeronicaConfig(
        task="hopper-hop", num_trajectories=5000, coupling=1 / 5000, hidden=(24, 24, 24), epochs=300,
        admm_iterations=15, lr=1e-3, lr_adv=5e-3, eps=5e-3, adv_steps=1, rho_x=10.0),
})  # fmt: skip
QUICK: MappingProxyType[str, VeronicaConfig] = MappingProxyType({
    "cartpole-swingup": VeronicaConfig(
        task="cartpole-swingup", num_trajectories=40, hidden=(8, 8), epochs=15, admm_iterations=3, lr=3e-3,
        lr_adv=5e-4, eps=1e-2, batch_size=256, augment=4),
    # α = 0.1 for the arms (the paper's α = 1 is the `paper` preset): on our torque scale the AR/SAR
    # penalty at α = 1 is 2-3× the BC loss and the quick/medium kuka3 policies underfit, with ~20 % failed
    # roll-outs; at α = 0.1 the tail is gone and SAR has the lowest median task error in every disturbance
    # over 3 seeds (docs/RESULTS.md, "the regularization weight α at the quick budget", reproduce table1)
    # Precision (issue 13, docs/TUNING.md "kuka3 precision"): plain BC of TO data misses the goal by ~6 cm
    # because its error compounds off the trajectories; on-policy relabelling with the DDP feedback law
    # (on_policy) teaches the correction, and a 2×256 network with batch 1024 (2.5× cheaper per sample than
    # 256) holds it. Every iteration runs (patience = iterations); the held-out DAgger loss picks the policy.
    # coupling 0.1 (pull 0.17 in closed form, 0.09-0.13 measured with the x steps): at 1 the consensus TO passes stopped converging by the 3rd iteration and
    # cost minutes each (one val run; TUNING.md), outside the 10-minute budget. action_scale "limits": the
    # raw N m loss let the 320 N m joints drown the 40 N m wrist; on val the mean task error fell by
    # 0.012 m [0.007, 0.018] (paired, TUNING.md).
    "kuka3-reach": VeronicaConfig(
        task="kuka3-reach", num_trajectories=500, hidden=(256, 256), epochs=8, admm_iterations=4, patience=4,
        lr=2e-3, lr_adv=5e-3, eps=5e-3, batch_size=1024, alpha=0.1, on_policy=250, coupling=0.1,
        solver_max_iter=100, action_scale="limits"),
    "kuka3-pickplace": VeronicaConfig(
        task="kuka3-pickplace", num_trajectories=200, hidden=(64, 64), epochs=40, admm_iterations=4, lr=1e-3,
        lr_adv=5e-3, eps=5e-3, batch_size=256, alpha=0.1),
    "kuka5-reach": VeronicaConfig(
        task="kuka5-reach", num_trajectories=200, hidden=(64, 64, 64), epochs=40, admm_iterations=4, lr=1e-3,
        lr_adv=5e-3, eps=5e-3, batch_size=256, alpha=0.1),
    # kuka7 (issue 13, TUNING.md "kuka7 precision"): the kuka3 levers (on-policy relabelling, coupling 0.1,
    # action_scale "limits", N = 500, batch 1024); of the two networks tried on val the 2×256 MLP at lr 2e-3
    # (median 0.042 m) beat the paper's residual 256 at lr 1e-3 (0.050 m).
    "kuka7-reach": VeronicaConfig(
        task="kuka7-reach", num_trajectories=500, hidden=(256, 256), epochs=8, admm_iterations=4, patience=4,
        lr=2e-3, lr_adv=1e-4, eps=5e-3, grad_clip=1.0, batch_size=1024, alpha=0.1, on_policy=250,
        coupling=0.1, solver_max_iter=100, action_scale="limits"),
    # contact TO costs ~0.5-1 s per solve on one core: 100 trajectories × 3 ADMM iterations is a few
    # minutes; standing on the rigid foot is unstable open-loop, so (as the cart-pole) the policy also
    # learns the TO's feedback law around its trajectories (augment)
    "hopper-hop": VeronicaConfig(
        task="hopper-hop", num_trajectories=100, hidden=(24, 24, 24), epochs=40, admm_iterations=3, lr=3e-3,
        lr_adv=5e-3, eps=5e-3, batch_size=256, augment=4, augment_std_q=0.02, augment_std_v=0.1),
})  # fmt: skip
PRESETS = ("quick", "paper")
_BY_NAME = {"quick": QUICK, "paper": PAPER}


def preset(task: str, name: str = "quick", **overrides: Any) -> VeronicaConfig:
    """The ``quick`` or ``paper`` configuration of ``task`` (:data:`QUICK`, :data:`PAPER`) with ``overrides``
    applied (``dataclasses.replace``: a new frozen instance, validated)."""
    if name not in PRESETS:
        raise UsageError(f"preset must be one of {', '.join(PRESETS)}, got {name!r}.")
    table = _BY_NAME[name]
    if task not in TASKS:
        raise UsageError(f"task {task!r} is not registered; choose one of {', '.join(sorted(TASKS))}.")
    if task not in table:
        raise UsageError(f"task {task!r} has no VERONICA preset; choose one of {', '.join(sorted(table))}.")
    return dataclasses.replace(table[task], **overrides).validate()


def config_from(
    sets: dict[str, str], preset_name: str = "quick", algorithm: str = "veronica"
) -> VeronicaConfig:
    """The config of ``train veronica|bc``: the task's preset with the fields in ``sets`` (strings, parsed by
    type; ``grad_clip`` 0 or less means no clipping).

    Raises:
        UsageError: no ``task``, or a bad field (one sentence).
    """
    from smoothpolicy.config import apply_overrides

    sets = dict(sets)
    if "task" not in sets:
        raise UsageError("--task is required (see `smoothpolicy tasks`).")
    try:
        if float(sets.get("grad_clip", 1.0)) <= 0:
            sets["grad_clip"] = "inf"
    except ValueError:
        pass  # apply_overrides names the bad value
    return apply_overrides(preset(sets["task"], preset_name, algorithm=algorithm), sets)


# ------------------------------------------------------------------------------------------- records
@dataclass(frozen=True)
class IterationRecord:
    """One line of ``metrics.jsonl``: everything measured in one ADMM iteration."""

    iteration: int
    q_bc: float
    q_bc_holdout: float
    best_iteration: int
    visited: int
    visited_task_error: float
    holdout_task_error: float
    bc_loss: float
    reg: float
    primal_residual: float
    dual_residual: float
    pl_objective_before: float
    pl_objective_after: float
    pl_pull: float
    to_shift: float
    to_solved: int
    to_cost_mean: float
    to_converged: int
    to_not_converged: int
    to_diverged: int
    trajectories_used: int
    time_to: float
    time_policy: float
    time_pl: float
    time_total: float


@dataclass
class _State:
    """What a checkpoint holds: everything the remaining iterations depend on."""

    iteration: int = 0
    active: np.ndarray = field(default_factory=lambda: np.zeros(0, dtype=bool))
    X_TO: np.ndarray | None = None
    U_TO: np.ndarray | None = None
    X_PL: np.ndarray | None = None
    U_PL: np.ndarray | None = None
    lam_X: np.ndarray | None = None
    lam_U: np.ndarray | None = None
    K0: np.ndarray | None = None  # feedback gains of the consensus-free first TO pass (augmentation)
    X_TO1: np.ndarray | None = None  # the consensus-free first TO pass (to_shift)
    V_X: np.ndarray | None = None  # on-policy visited states (M, T, nx) ...
    V_rows: np.ndarray | None = None  # ... and the training trajectory each started from (M,)
    X_H: np.ndarray | None = None  # held-out TO solutions (patience rule, returned policy)
    U_H: np.ndarray | None = None
    K_H: np.ndarray | None = None
    best_q_bc: float = math.inf
    best_iteration: int = -1
    best_policy: dict[str, torch.Tensor] | None = None
    since_best: int = 0
    done: bool = False


@dataclass(frozen=True)
class RunResult:
    """What :func:`train` returns."""

    out_dir: Path
    policy: ControlPolicy
    records: list[dict[str, Any]]
    evaluation: dict[str, float]

    def summary(self, name: str = "veronica") -> list[str]:
        """The console lines at the end of a run: iterations, Q_BC, the TO-model task error (per grasp mode
        where the task has them) and where the files are."""
        last = self.records[-1] if self.records else {}
        lines = [
            f"{name} run finished: {len(self.records)} iteration(s), Q_BC {last.get('q_bc', float('nan')):.4g}"
        ]
        ev = self.evaluation
        if ev:
            lines.append(f"median task error on the TO model over {ev['episodes']} held-out states: "
                         f"{ev['median_task_error']:.4g} m")  # fmt: skip
        for mode, s in ev.get("modes", {}).items():
            lines.append(f"  {mode}: median task error {s['median_task_error']:.4g} m, "
                         f"mean {s['mean_task_error']:.4g} ± {s['std_task_error']:.3g} m")  # fmt: skip
        lines.append(f"policy:  {self.out_dir / 'policy.pt'}")
        lines.append(f"metrics: {self.out_dir / 'metrics.jsonl'}  (TensorBoard: tensorboard --logdir "
                     f"{self.out_dir / 'tb'})")  # fmt: skip
        return lines


# ----------------------------------------------------------------------------------------- ADMM math
def to_reference(X_PL: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """The TO's consensus reference (Eq. 3): ``||X − X_PL + λ||² = ||X − (X_PL − λ)||²``."""
    return X_PL - lam


def pl_anchor(X_TO: np.ndarray, lam: np.ndarray) -> np.ndarray:
    """The PL step's proximal point (Eq. 5): ``||X_TO − X + λ||² = ||X − (X_TO + λ)||²``."""
    return X_TO + lam


def dual_update(lam: np.ndarray, X_TO: np.ndarray, X_PL: np.ndarray) -> np.ndarray:
    """Scaled dual ascent (Eq. 8): ``λ ← λ + X_TO − X_PL``."""
    return lam + X_TO - X_PL


def pl_update(
    task: Task,
    policy: ControlPolicy,
    X_TO: np.ndarray,
    U_TO: np.ndarray,
    lam_X: np.ndarray,
    lam_U: np.ndarray,
    goals: np.ndarray,
    *,
    rho_x: float,
    rho_u: float,
    weight: float,
    steps: int,
    lr: float,
    device: torch.device,
) -> tuple[np.ndarray, np.ndarray, float, float]:
    """Primal PL update (VERONICA Eq. 5) for ``X_TO, lam_X (N, T+1, nx)``, ``U_TO, lam_U (N, T, nu)``.

    With the per-point behaviour-cloning weight ``w = weight`` (:attr:`VeronicaConfig.coupling`; the
    paper's mean-over-points Q_BC is ``w = 1/N``), ``a = X_TO + λ_X`` and ``b = U_TO + λ_U``, the
    objective per point is ``w ||π(x) − u||² + ρ_x/2 ||a − x||² + ρ_u/2 ||b − u||²``. For fixed ``x``
    the optimal ``u = (w π(x) + ρ_u/2 · b) / (w + ρ_u/2)`` (closed form); ``x`` starts at ``a`` (the
    proximal optimum) and takes ``steps`` Adam steps on the objective with ``u`` eliminated. The
    terminal state has no control, so ``x_T = a_T``. With ``w = 0`` it returns ``(a, b)`` exactly.

    Returns:
        ``(X_PL, U_PL, objective at the start, objective at the end)`` (objectives summed over points).
    """
    w = float(weight)
    if w == 0:  # no behaviour-cloning pull: the proximal point itself, bit for bit
        a, b = pl_anchor(X_TO, lam_X), pl_anchor(U_TO, lam_U)
        return a, b, 0.0, 0.0
    N, T = U_TO.shape[:2]
    A = torch.as_tensor(pl_anchor(X_TO, lam_X)[:, :T].reshape(N * T, -1), dtype=torch.float32, device=device)
    B = torch.as_tensor(pl_anchor(U_TO, lam_U).reshape(N * T, -1), dtype=torch.float32, device=device)
    G = torch.as_tensor(np.repeat(goals, T, axis=0), dtype=torch.float32, device=device)
    fn = state_policy(task, policy, G)
    for p in policy.parameters():
        p.requires_grad_(False)

    def u_star(x: torch.Tensor) -> torch.Tensor:
        if rho_u == 0:
            return fn(x)
        return (w * fn(x) + 0.5 * rho_u * B) / (w + 0.5 * rho_u)

    def objective(x: torch.Tensor) -> torch.Tensor:
        u = u_star(x)
        return (w * (fn(x) - u).pow(2).sum() + 0.5 * rho_x * (A - x).pow(2).sum()
                + 0.5 * rho_u * (B - u).pow(2).sum())  # fmt: skip

    try:
        x = A.clone().requires_grad_(True)
        with torch.no_grad():
            before = float(objective(x))
        if steps > 0 and not (rho_x > 0 and w == 0):
            opt = torch.optim.Adam([x], lr=lr)
            for _ in range(steps):
                opt.zero_grad(set_to_none=True)
                objective(x).backward()
                opt.step()
        with torch.no_grad():
            after = float(objective(x))
            U_PL = u_star(x).cpu().numpy().astype(float).reshape(N, T, -1)
        X_PL = np.concatenate([x.detach().cpu().numpy().astype(float).reshape(N, T, -1),
                               pl_anchor(X_TO, lam_X)[:, T:]], axis=1)  # fmt: skip
    finally:
        for p in policy.parameters():
            p.requires_grad_(True)
    return X_PL, U_PL, before, after


def feedback_augmentation(
    X: np.ndarray,
    U: np.ndarray,
    K: np.ndarray,
    copies: int,
    std: np.ndarray,
    rng: np.random.Generator,
    u_lb: np.ndarray,
    u_ub: np.ndarray,
) -> tuple[np.ndarray, np.ndarray]:
    """Perturbed copies of trajectory points labelled by the local feedback law of the TO.

    ``X (N, T+1, nx)``, ``U (N, T, nu)``, ``K (N, T, nu, nx)``; for every knot ``t < T`` and copy,
    ``x̃ = x_t + ξ`` with ``ξ ~ N(0, diag(std²))`` and ``ũ = clip(u_t − K_t ξ, u_lb, u_ub)``.

    Returns:
        ``(X̃ (N, copies·T, nx), Ũ (N, copies·T, nu))``.
    """
    N, T = U.shape[:2]
    xi = rng.normal(size=(copies, N, T, X.shape[-1])) * std
    Xa = X[None, :, :T] + xi
    Ua = np.clip(U[None] - np.einsum("ntij,cntj->cnti", K, xi), u_lb, u_ub)
    return (
        Xa.transpose(1, 0, 2, 3).reshape(N, copies * T, -1),
        Ua.transpose(1, 0, 2, 3).reshape(N, copies * T, -1),
    )


def relabel_visited(
    V_X: np.ndarray, V_rows: np.ndarray, X_ref: np.ndarray, U_ref: np.ndarray, K: np.ndarray, goals: np.ndarray,
    active: np.ndarray, u_lb: np.ndarray, u_ub: np.ndarray,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:  # fmt: skip
    """Label visited states by the feedback law of the trajectory they started from, knot by knot.

    ``V_X (M, T, nx)`` visited states of roll-outs started from trajectories ``V_rows (M,)`` of
    ``X_ref (N, T+1, nx)``, ``U_ref (N, T, nu)`` with gains ``K (N, T, nu, nx)``:
    ``ũ_t = clip(u_t − K_t (x̃_t − x_t), u_lb, u_ub)``. Roll-outs of trajectories no longer ``active`` are
    left out.

    Returns:
        points ``(M'·T, nx)``, labels ``(M'·T, nu)`` and goals ``(M'·T, goal_dim)``.
    """
    keep = active[V_rows]
    V, rows = V_X[keep], V_rows[keep]
    T = V.shape[1]
    dx = V - X_ref[rows, :T]
    U = np.clip(U_ref[rows] - np.einsum("ntij,ntj->nti", K[rows], dx), u_lb, u_ub)
    return V.reshape(-1, V.shape[-1]), U.reshape(-1, U.shape[-1]), np.repeat(goals[rows], T, axis=0)


# A visited roll-out with a state coordinate beyond this (rad, rad/s, m, m/s) is no training data: its
# feedback-law labels linearize far outside any TO solution (those stay below 5 on our tasks; a kuka3
# roll-out of a policy crushed by a too-strong LCP weight reached 2e117, which overflows the float32 fit).
VISIT_STATE_BOUND = 1e3


def visit_states(
    modes: list[Task], mode_of: np.ndarray, x0s: np.ndarray, goals: np.ndarray, policy: ControlPolicy
) -> tuple[np.ndarray, float]:
    """Closed-loop roll-outs of ``policy`` on the TO model from ``x0s (n, nx)`` with policy goals
    ``goals (n, goal_dim)`` (the grasp flag, if any, chooses the mode): visited states ``(n, T, nx)``
    (all NaN for a roll-out that diverged or left ``|x| ≤`` :data:`VISIT_STATE_BOUND`) and the median
    final task error of the roll-outs that did not diverge (the bound does not change the task errors)."""
    policy = copy.deepcopy(policy).cpu().eval()

    def controller(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            return policy(torch.as_tensor(obs, dtype=torch.float32)).double().numpy()

    nq = modes[0].nq
    V = np.full((x0s.shape[0], modes[0].T, modes[0].nx), np.nan)
    err = np.full(x0s.shape[0], np.nan)
    for m, mode in enumerate(modes):
        rows = np.flatnonzero(mode_of == m)
        if rows.size:
            r = rollout_controller(mode, x0s[rows], goals[rows, :nq], controller)
            V[rows], err[rows] = r["X"][:, : mode.T], r["task_error"]
    with np.errstate(invalid="ignore"):
        V[~(np.abs(V) <= VISIT_STATE_BOUND).all(axis=(1, 2))] = np.nan
    finite = err[np.isfinite(err)]
    return V, float(np.median(finite)) if finite.size else float("nan")


def task_modes(task: Task) -> list[Task]:
    """The dynamics modes one policy must handle: ``[task]``, or ``[free, holding]`` for a task with an
    object to hold (pick-and-place; VERONICA §4 "Learning Multimodal Dynamics")."""
    return [task.with_object(False), task.with_object(True)] if task.object_mass > 0 else [task]


def policy_goals(task: Task, goals: np.ndarray, mode_of: np.ndarray) -> np.ndarray:
    """The goal part of the policy input per trajectory: ``goals (N, nq)``, plus the grasp flag
    (the trajectory's mode) for a grasp task: ``(N, nq + 1)``."""
    if task.observation_kind != "q_v_goal_grasp":
        return goals
    return np.concatenate([goals, mode_of[:, None].astype(float)], axis=1)


def _solve_modes(
    modes: list[Task], mode_of: np.ndarray, x0s: np.ndarray, goals: np.ndarray, *,
    refs: AdmmRefs | None, warm: tuple[np.ndarray, np.ndarray] | None, **kw: Any,
) -> Any:  # fmt: skip
    """``solve_many`` for trajectories of several modes (each row solved with its mode's model); the
    result has the fields of a :class:`TrajoptResult` in the order of the rows."""
    if len(modes) == 1:
        return solve_many(modes[0], x0s, goals, refs=refs, warm_start=warm, **kw)
    parts = {}
    for m, mode in enumerate(modes):
        rows = np.flatnonzero(mode_of == m)
        if rows.size:
            sub_refs = (
                None if refs is None else AdmmRefs(refs.X_ref[rows], refs.U_ref[rows], refs.rho_x, refs.rho_u)
            )
            sub_warm = None if warm is None else (warm[0][rows], warm[1][rows])
            parts[m] = (
                rows,
                solve_many(mode, x0s[rows], goals[rows], refs=sub_refs, warm_start=sub_warm, **kw),
            )
    first = next(iter(parts.values()))[1]
    out = {}
    for name in ("X", "U", "costs", "iterations", "status", "K"):
        ref = getattr(first, name)
        if ref is None:
            out[name] = None
            continue
        arr = np.empty((x0s.shape[0], *ref.shape[1:]), dtype=ref.dtype)
        for rows, res in parts.values():
            arr[rows] = getattr(res, name)
        out[name] = arr
    return SimpleNamespace(**out)


def patience_update(best: float, since_best: int, value: float) -> tuple[bool, float, int]:
    """One step of the patience rule: ``(improved, new best, iterations since the best)``.

    An iteration improves when its criterion is below the best so far by more than 1e-12 (a NaN never
    improves); a run stops once ``since_best >= patience``, and returns the best iteration's policy.
    """
    if value < best - 1e-12:
        return True, float(value), 0
    return False, best, since_best + 1


def pl_pull(
    task: Task, policy: ControlPolicy, X_TO: np.ndarray, U_TO: np.ndarray, U_PL: np.ndarray, goals: np.ndarray,
    device: torch.device,
) -> float:  # fmt: skip
    """How far the PL step pulled the controls toward the policy: ``mean ||U_PL − U_TO|| / mean ||π(X_TO) − U_TO||``
    over the points of ``X_TO (N, T+1, nx)``, ``U_TO, U_PL (N, T, nu)`` (0: not at all, 1: all the way)."""
    Xp, Up, Gp = (t.to(device) for t in to_points(task, X_TO, U_TO, goals))
    with torch.no_grad():
        gap = (state_policy(task, policy, Gp)(Xp) - Up).norm(dim=1).mean()
    moved = float(np.linalg.norm(U_PL - U_TO, axis=-1).mean())
    return moved / float(gap) if float(gap) > 0 else 0.0


def _mean_point_distance(A: np.ndarray, B: np.ndarray) -> float:
    """``mean_points ||a − b||`` of two ``(N, T+1, nx)`` arrays."""
    return float(np.linalg.norm(A - B, axis=-1).mean()) if A.size else 0.0


def holdout_q_bc(
    task: Task, modes: list[Task], policy: ControlPolicy, state: _State, x0h: np.ndarray, goals: np.ndarray,
    mode_of: np.ndarray, device: torch.device, *, on_policy: bool,
) -> tuple[float, float]:  # fmt: skip
    """The patience rule's criterion: Q_BC on the held-out TO solutions, and their closed-loop median error.

    Without on-policy data that is ``mean ||π(x) − u||²`` over the held-out TO points (diverged solves
    left out). With it (:attr:`VeronicaConfig.on_policy`), the policy is also rolled out from the
    held-out starts on the TO model and the states it visits, labelled by the held-out solutions'
    feedback law, join those points: the loss a DAgger learner is judged by (on the trajectories
    alone, a policy that has learned to correct its own deviations looks worse, not better).

    Returns:
        ``(q_bc_holdout, median final task error of the held-out roll-outs)``; NaN where undefined.
    """
    X, U = state.X_H, state.U_H
    if X is None or X.shape[0] == 0:
        return float("nan"), float("nan")
    ok = np.isfinite(X).all(axis=(1, 2)) & np.isfinite(U).all(axis=(1, 2))
    if not ok.any():
        return float("nan"), float("nan")
    Xp, Up, Gp = to_points(task, X[ok], U[ok], goals[ok])
    err = float("nan")
    if on_policy and state.K_H is not None:
        V, err = visit_states(modes, mode_of, x0h, goals, policy)
        rows = np.flatnonzero(ok & np.isfinite(V).all(axis=(1, 2)))
        Xv, Uv, Gv = relabel_visited(V[rows], rows, X, U, state.K_H, goals, ok, *task.control_limits)
        Xp = torch.cat([Xp, torch.as_tensor(Xv, dtype=Xp.dtype)])
        Up = torch.cat([Up, torch.as_tensor(Uv, dtype=Up.dtype)])
        Gp = torch.cat([Gp, torch.as_tensor(Gv, dtype=Gp.dtype)])
    return bc_loss(task, policy, Xp.to(device), Up.to(device), Gp.to(device)), err


def _best_policy(policy: ControlPolicy, state: _State) -> ControlPolicy:
    """A copy of ``policy`` with the best iteration's weights (``policy`` itself if none is recorded)."""
    if state.best_policy is None:
        return policy
    best = copy.deepcopy(policy)
    best.load_state_dict(state.best_policy)
    return best


def _rms(a: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.square(a)))) if a.size else 0.0


# -------------------------------------------------------------------------------------- checkpoints
_STATE_ARRAYS = (
    "X_TO",
    "U_TO",
    "X_PL",
    "U_PL",
    "lam_X",
    "lam_U",
    "K0",
    "X_TO1",
    "X_H",
    "U_H",
    "K_H",
    "V_X",
    "V_rows",
)


def _save_checkpoint(run: RunFolder, state: _State, policy: ControlPolicy) -> None:
    def t(a: np.ndarray | None) -> torch.Tensor | None:
        return None if a is None else torch.from_numpy(np.ascontiguousarray(a))

    blob = {
        "format": CHECKPOINT_FORMAT,
        "iteration": state.iteration,
        "active": t(state.active),
        "arrays": {k: t(getattr(state, k)) for k in _STATE_ARRAYS},
        "best_q_bc": state.best_q_bc,
        "best_iteration": state.best_iteration,
        "best_policy": state.best_policy,
        "since_best": state.since_best,
        "done": state.done,
        "policy": {k: v.detach().cpu() for k, v in policy.state_dict().items()},
    }
    run.save_checkpoint(blob)


def _load_checkpoint(run: RunFolder, policy: ControlPolicy) -> _State:
    blob = run.load_checkpoint()
    if blob.get("format") != CHECKPOINT_FORMAT:
        raise UsageError(
            f"checkpoint {str(run.checkpoint_path)!r} has format {blob.get('format')!r}; expected 1."
        )
    policy.load_state_dict(blob["policy"])
    arrays = {k: None if v is None else v.numpy() for k, v in blob["arrays"].items()}
    arrays = {k: arrays.get(k) for k in _STATE_ARRAYS}
    return _State(
        iteration=int(blob["iteration"]), active=blob["active"].numpy(), best_q_bc=float(blob["best_q_bc"]),
        best_iteration=int(blob.get("best_iteration", -1)), best_policy=blob.get("best_policy"),
        since_best=int(blob["since_best"]), done=bool(blob["done"]), **arrays,
    )  # fmt: skip


def _resolve_device(name: str) -> torch.device:
    if name == "auto":
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    return torch.device(name)


def _prepare_out(
    out: Path, cfg: VeronicaConfig, resume: bool, preset: str | None = None
) -> tuple[RunFolder, VeronicaConfig]:
    """The run folder (new, or on ``resume`` the existing one) and the config to run: on resume the
    folder's own (it must be a run of the same task)."""

    def same_task(saved: dict[str, Any], now: dict[str, Any]) -> list[str]:
        if saved.get("task") != cfg.task:
            raise UsageError(
                f"--resume: run folder {str(out)!r} is a run of task {saved.get('task')!r}, not {cfg.task!r}."
            )
        return []

    meta = {} if resume else {"preset": preset}  # a resumed run keeps its own config and preset
    run = RunFolder(
        out, cfg.algorithm, None if resume else cfg.to_json(), resume=resume, check=same_task, meta=meta
    )
    return run, (VeronicaConfig.from_json(run.config).validate() if resume else cfg)


# ---------------------------------------------------------------------------------------------- train
def train(
    cfg: VeronicaConfig,
    out_dir: str | Path,
    *,
    resume: bool = False,
    progress: bool = True,
    verbose: bool = True,
    pool: TrajoptPool | None = None,
    on_phase: Callable[[int, str], None] | None = None,
    preset: str | None = None,
) -> RunResult:
    """Run VERONICA (or BC when ``cfg.algorithm == "bc"``) and write the run folder ``out_dir``.

    Args:
        cfg: the configuration (validated here; on ``resume`` the folder's own ``config.json`` is used).
        out_dir: the run folder.
        resume: continue the run in ``out_dir`` from its last checkpoint; the result equals that of an
            uninterrupted run with the same configuration.
        progress: show progress bars.
        verbose: print one line per iteration.
        pool: an open :class:`TrajoptPool` to reuse (else one is opened for the run).
        on_phase: called as ``on_phase(iteration, phase)`` before each phase (``to``, ``policy``, ``pl``,
            ``dual``); tests use it to interrupt a run at a chosen point.
        preset: the name of the preset ``cfg`` came from, recorded in ``config.json`` with the device the
            policy actually trains on (``device`` resolves ``auto``).

    Raises:
        UsageError: bad configuration or run folder.
        NonFiniteLossError: the policy loss became NaN or inf (the last good checkpoint is kept).
    """
    run, cfg = _prepare_out(Path(out_dir), cfg.validate(), resume, preset)
    out = run.path
    task = make_task(cfg.task)
    device = _resolve_device(cfg.device)
    run.set_meta(device=str(device))
    # The coupling is off for BC: one TO pass, then the same policy-update schedule on the TO data.
    coupled = cfg.algorithm == "veronica" and cfg.coupling > 0
    max_iter = cfg.admm_iterations

    rng = np.random.default_rng(cfg.seed)
    x0s = task.sample_initial_states(cfg.num_trajectories, rng)
    goals = task.sample_goals(cfg.num_trajectories, rng)
    modes = task_modes(task)
    mode_of = np.arange(cfg.num_trajectories) % len(modes)  # alternate free / holding for grasp tasks
    pgoals = policy_goals(task, goals, mode_of)
    # held-out problems from their own stream (training's draws do not depend on cfg.holdout)
    rng_h = np.random.default_rng([cfg.seed, HOLDOUT_WORD])
    x0h, goalh = task.sample_initial_states(cfg.holdout, rng_h), task.sample_goals(cfg.holdout, rng_h)
    mode_h = np.arange(cfg.holdout) % len(modes)
    pgoalh = policy_goals(task, goalh, mode_h)
    lb, ub = task.control_limits
    policy = make_policy(
        cfg.network, task.obs_dim, task.nu, cfg.hidden, activation=cfg.activation, act_low=lb, act_high=ub,
        spectral_norm=cfg.spectral_norm, extra={"task": task.name, "algorithm": cfg.algorithm, "reg": cfg.reg, "obs_names": list(task.obs_names)},
        generator_seed=cfg.seed,
    )  # fmt: skip
    state = _load_checkpoint(run, policy) if resume and run.has_checkpoint() else _State()
    if state.active.size == 0:
        state.active = np.ones(cfg.num_trajectories, dtype=bool)
    if resume:  # records of an iteration that was interrupted after its metrics line are dropped
        run.truncate_metrics(state.iteration - 1)
    policy.to(device)
    fit_cfg = cfg.fit_config()
    settings = SolverSettings(max_iter=cfg.solver_max_iter)
    threads_before = torch.get_num_threads()
    torch.set_num_threads(cfg.torch_threads)
    own_pool = pool is None and cfg.backend == "local"
    if own_pool:
        pool = TrajoptPool(cfg.workers)
    phase = on_phase or (lambda p, name: None)
    solve_kw = dict(
        pool=pool, workers=cfg.workers, backend=cfg.backend, address=cfg.address, progress=progress
    )
    try:
        while state.iteration < max_iter and not state.done:
            p = state.iteration
            t_start = time.perf_counter()
            idx = np.flatnonzero(state.active)

            # 1. primal TO update (Eq. 3). Without coupling the consensus reference is the TO's own
            # solution, which is already its minimizer: it is not solved again.
            phase(p, "to")
            status = np.array([], dtype=str)
            to_cost = float("nan")
            if state.X_TO is None or coupled:
                refs = None
                if coupled and state.X_PL is not None:
                    refs = AdmmRefs(X_ref=to_reference(state.X_PL[idx], state.lam_X[idx]),
                                    U_ref=to_reference(state.U_PL[idx], state.lam_U[idx]),
                                    rho_x=cfg.rho_x, rho_u=cfg.rho_u)  # fmt: skip
                warm = None if state.X_TO is None else (state.X_TO[idx], state.U_TO[idx])
                # The augmentation uses the task's own feedback law: gains of the first, consensus-free pass.
                gains = (cfg.augment > 0 or cfg.on_policy > 0) and state.K0 is None
                sol = _solve_modes(modes, mode_of[idx], x0s[idx], goals[idx], refs=refs, warm=warm,
                                   settings=dataclasses.replace(settings, gains=gains), **solve_kw)  # fmt: skip
                status = np.asarray(sol.status)
                if np.isfinite(sol.costs).any():
                    to_cost = float(np.nanmean(sol.costs))
                if state.X_TO is None:
                    state.X_TO = np.full((cfg.num_trajectories, task.T + 1, task.nx), np.nan)
                    state.U_TO = np.full((cfg.num_trajectories, task.T, task.nu), np.nan)
                state.X_TO[idx], state.U_TO[idx] = sol.X, sol.U
                if gains:
                    state.K0 = np.full((cfg.num_trajectories, task.T, task.nu, task.nx), np.nan)
                    state.K0[idx] = sol.K
                state.active[idx[status == "diverged"]] = False
                idx = np.flatnonzero(state.active)
                if idx.size == 0:
                    raise UsageError(
                        "every trajectory optimization diverged; check the task's cost weights and limits."
                    )
            if state.X_PL is None:  # the first policy update clones the TO solution itself
                state.X_PL, state.U_PL = state.X_TO.copy(), state.U_TO.copy()
                state.lam_X, state.lam_U = np.zeros_like(state.X_TO), np.zeros_like(state.U_TO)
                state.X_TO1 = state.X_TO.copy()
                if cfg.holdout:  # solved once, consensus-free; diverged ones are left out of Q_BC
                    hol_settings = dataclasses.replace(settings, gains=cfg.on_policy > 0)
                    hol = _solve_modes(modes, mode_h, x0h, goalh, refs=None, warm=None, settings=hol_settings,
                                       **solve_kw)  # fmt: skip
                    state.X_H, state.U_H, state.K_H = hol.X, hol.U, hol.K
            t_to = time.perf_counter() - t_start

            # 2. policy update (Eq. 4 / 6, Algorithm 2)
            phase(p, "policy")
            t0 = time.perf_counter()
            Xp, Up, Gp = (
                t.to(device) for t in to_points(task, state.X_PL[idx], state.U_PL[idx], pgoals[idx])
            )
            Xf, Uf, Gf = Xp, Up, Gp
            if cfg.augment > 0:  # feedback-law copies around the points (see VeronicaConfig.augment)
                std = np.array([cfg.augment_std_q] * task.nq + [cfg.augment_std_v] * task.nv)
                Xa, Ua = feedback_augmentation(state.X_PL[idx], state.U_PL[idx], state.K0[idx],
                                               cfg.augment, std, np.random.default_rng([cfg.seed, p]), lb, ub)  # fmt: skip
                Ga = np.repeat(pgoals[idx], cfg.augment * task.T, axis=0)
                Xf = torch.cat([Xp, torch.as_tensor(Xa.reshape(-1, task.nx), dtype=Xp.dtype, device=device)])
                Uf = torch.cat([Up, torch.as_tensor(Ua.reshape(-1, task.nu), dtype=Up.dtype, device=device)])
                Gf = torch.cat([Gp, torch.as_tensor(Ga, dtype=Gp.dtype, device=device)])
            if (
                state.V_X is not None
            ):  # on-policy states, labelled by the feedback law (VeronicaConfig.on_policy)
                Xv, Uv, Gv = relabel_visited(state.V_X, state.V_rows, state.X_PL, state.U_PL, state.K0, pgoals,
                                             state.active, lb, ub)  # fmt: skip
                Xf = torch.cat([Xf, torch.as_tensor(Xv, dtype=Xp.dtype, device=device)])
                Uf = torch.cat([Uf, torch.as_tensor(Uv, dtype=Up.dtype, device=device)])
                Gf = torch.cat([Gf, torch.as_tensor(Gv, dtype=Gp.dtype, device=device)])
            # successor states, for caps-temporal: trajectory points have one, the added points none (NaN)
            Xn = None
            if fit_cfg.reg == "caps-temporal":
                Xn = next_points(state.X_PL[idx], task.T).to(device=device, dtype=Xp.dtype)
                Xn = torch.cat([Xn, Xn.new_full((Xf.shape[0] - Xp.shape[0], task.nx), float("nan"))])
            if p == 0 and policy.normalizer is not None:  # fitted once on the first data, then frozen
                policy.normalizer.update(observation_torch(task, Xf, Gf).double().cpu())
            gen = torch.Generator().manual_seed(cfg.seed * 1_000_003 + p)
            stats = fit_policy(task, policy, Xf, Uf, Gf, fit_cfg, generator=gen, progress=progress,
                               desc=f"policy, iteration {p}", X_next=Xn)  # fmt: skip
            if Xf is not Xp:  # Q_BC is reported on the trajectory points themselves
                stats["q_bc"] = bc_loss(task, policy, Xp, Up, Gp)
            visited_err = float("nan")
            if cfg.on_policy > 0 and p < max_iter - 1:  # visit states with this policy for the next update
                sub = np.random.default_rng([cfg.seed, 3, p]).permutation(idx)[: cfg.on_policy]
                V, visited_err = visit_states(modes, mode_of[sub], x0s[sub], pgoals[sub], policy)
                keep = np.isfinite(V).all(axis=(1, 2))
                state.V_X = V[keep] if state.V_X is None else np.concatenate([state.V_X, V[keep]])
                state.V_rows = (
                    sub[keep] if state.V_rows is None else np.concatenate([state.V_rows, sub[keep]])
                )
            q_hold, hold_err = holdout_q_bc(task, modes, policy, state, x0h, pgoalh, mode_h, device,
                                            on_policy=cfg.on_policy > 0)  # fmt: skip
            t_policy = time.perf_counter() - t0

            # 3. primal PL update (Eq. 5) and 4. dual update (Eq. 8)
            phase(p, "pl")
            t0 = time.perf_counter()
            pl_before = pl_after = float("nan")
            primal = _rms(np.concatenate([(state.X_TO[idx] - state.X_PL[idx]).ravel(),
                                          (state.U_TO[idx] - state.U_PL[idx]).ravel()]))  # fmt: skip
            dual = pull = 0.0
            if coupled:
                X_new, U_new, pl_before, pl_after = pl_update(
                    task, policy, state.X_TO[idx], state.U_TO[idx], state.lam_X[idx], state.lam_U[idx], pgoals[idx],
                    rho_x=cfg.rho_x, rho_u=cfg.rho_u, weight=cfg.coupling, steps=cfg.pl_steps,
                    lr=cfg.pl_lr, device=device,
                )  # fmt: skip
                pull = pl_pull(task, policy, state.X_TO[idx], state.U_TO[idx], U_new, pgoals[idx], device)
                dual = cfg.rho_x * _rms(X_new - state.X_PL[idx])
                phase(p, "dual")
                state.lam_X[idx] = dual_update(state.lam_X[idx], state.X_TO[idx], X_new)
                state.lam_U[idx] = dual_update(state.lam_U[idx], state.U_TO[idx], U_new)
                primal = _rms(
                    np.concatenate([(state.X_TO[idx] - X_new).ravel(), (state.U_TO[idx] - U_new).ravel()])
                )
                state.X_PL[idx], state.U_PL[idx] = X_new, U_new
            t_pl = time.perf_counter() - t0

            # the patience rule and the returned policy: Q_BC on the held-out TO solutions
            criterion = q_hold if cfg.holdout else stats["q_bc"]
            improved, state.best_q_bc, state.since_best = patience_update(
                state.best_q_bc, state.since_best, criterion
            )
            if improved:
                state.best_iteration = p
                state.best_policy = {k: v.detach().cpu().clone() for k, v in policy.state_dict().items()}
            record = IterationRecord(
                iteration=p, q_bc=stats["q_bc"], q_bc_holdout=q_hold, best_iteration=state.best_iteration,
                visited=0 if state.V_X is None else int(state.V_X.shape[0]), visited_task_error=visited_err,
                holdout_task_error=hold_err,
                bc_loss=stats["loss"], reg=stats["reg"], primal_residual=primal,
                dual_residual=dual, pl_objective_before=pl_before, pl_objective_after=pl_after, pl_pull=pull,
                to_shift=_mean_point_distance(state.X_TO[idx], state.X_TO1[idx]), to_solved=int(status.size),
                to_cost_mean=to_cost, to_converged=int(np.sum(status == "converged")),
                to_not_converged=int(np.sum(status == "not_converged")),
                to_diverged=int(np.sum(status == "diverged")), trajectories_used=int(idx.size), time_to=t_to,
                time_policy=t_policy, time_pl=t_pl, time_total=time.perf_counter() - t_start,
            )  # fmt: skip
            converged = coupled and p > 0 and primal < cfg.primal_tol and dual < cfg.dual_tol
            state.done = state.since_best >= cfg.patience or converged
            state.iteration = p + 1
            run.log(asdict(record), step=p)
            _save_checkpoint(run, state, policy)
            save_policy(policy, run.policy_file(last=True))
            save_policy(_best_policy(policy, state), run.policy_file())
            if verbose:
                solved = (
                    f"TO {record.to_converged}/{record.to_solved} converged"
                    + (f", {record.to_not_converged} not converged" if record.to_not_converged else "")
                    + (f", {record.to_diverged} diverged dropped" if record.to_diverged else "")
                    if record.to_solved
                    else "TO not re-solved"
                )
                hold = f", held-out Q_BC {q_hold:.4g}" if cfg.holdout else ""
                if math.isfinite(hold_err):
                    hold += f" (held-out closed-loop median error {hold_err:.3g} m)"
                print(f"[{cfg.algorithm}] iteration {p} ({p + 1} of {max_iter}): Q_BC {record.q_bc:.4g}{hold}, reg {record.reg:.3g}, "
                      f"pull {pull:.2f}, primal {primal:.3g}, dual {dual:.3g}, {solved} ({t_to:.1f}s), "
                      f"policy {t_policy:.1f}s", flush=True)  # fmt: skip
    finally:
        torch.set_num_threads(threads_before)
        if own_pool:
            pool.close()
        run.close()

    policy = _best_policy(policy, state)
    if verbose and state.best_iteration >= 0:
        which = "held-out Q_BC" if cfg.holdout else "training Q_BC"
        print(f"[{cfg.algorithm}] returning the policy of iteration {state.best_iteration} (lowest {which} "
              f"{state.best_q_bc:.4g}); the last iteration's is {run.policy_file(last=True).name}", flush=True)  # fmt: skip
    policy.cpu().eval()
    evaluation = (
        evaluate_on_model(task, policy, cfg.eval_episodes, seed=cfg.seed + 10_000)
        if cfg.eval_episodes
        else {}
    )
    if evaluation:
        run.write_json(eval_file_name("model"), evaluation)
    return RunResult(out, policy, run.metrics(), evaluation)


def evaluate_on_model(task: Task, policy: ControlPolicy, episodes: int, *, seed: int) -> dict[str, Any]:
    """Closed-loop task error on the TO model (:func:`smoothpolicy.evaluation.model_check.evaluate_on_model`)."""
    from smoothpolicy.evaluation.model_check import evaluate_on_model as check

    return check(task, policy, episodes, seed=seed, rollout=rollout_controller)


__all__ = [
    "PAPER",
    "PRESETS",
    "QUICK",
    "IterationRecord",
    "NonFiniteLossError",
    "RunResult",
    "VeronicaConfig",
    "dual_update",
    "evaluate_on_model",
    "patience_update",
    "pl_anchor",
    "pl_pull",
    "pl_update",
    "policy_goals",
    "preset",
    "task_modes",
    "to_reference",
    "train",
]
