"""Trajectory and demonstration containers stored as ``.npz`` (atomic writes, validated loads).

Files hold plain arrays plus one ``__meta__`` entry (a JSON string), so they load with
``numpy.load(allow_pickle=False)``. Dataset classes built on these helpers live below.
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from smoothpolicy.runio import UsageError, atomic_write_bytes

META_KEY = "__meta__"


def save_npz(path: str | os.PathLike, arrays: Mapping[str, np.ndarray], meta: Mapping[str, Any]) -> None:
    """Write ``arrays`` and the JSON ``meta`` to ``path`` atomically (``.npz``, no pickles)."""
    if META_KEY in arrays:
        raise ValueError(f"array name {META_KEY!r} is reserved for metadata.")
    for name, arr in arrays.items():
        if np.asarray(arr).dtype == object:
            raise ValueError(f"array {name!r} has dtype object, which cannot be stored without pickling.")
    buf = io.BytesIO()
    np.savez_compressed(
        buf, **{k: np.asarray(v) for k, v in arrays.items()}, **{META_KEY: np.array(json.dumps(dict(meta)))}
    )
    atomic_write_bytes(path, buf.getvalue())


def load_npz(
    path: str | os.PathLike, *, required: Sequence[str] = (), kind: str | None = None
) -> tuple[dict[str, np.ndarray], dict[str, Any]]:
    """Read a file written by :func:`save_npz`; raise :class:`UsageError` with one clear sentence if it is
    missing, unreadable, lacks a ``required`` array, or its ``meta["kind"]`` is not ``kind``."""
    path = Path(path)
    if not path.is_file():
        raise UsageError(f"dataset file {str(path)!r} does not exist.")
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except Exception as exc:
        raise UsageError(f"dataset file {str(path)!r} is not a readable .npz file ({exc}).") from exc
    if META_KEY not in arrays:
        raise UsageError(
            f"dataset file {str(path)!r} has no {META_KEY!r} entry; it was not written by smoothpolicy."
        )
    meta = json.loads(str(arrays.pop(META_KEY)))
    if kind is not None and meta.get("kind") != kind:
        raise UsageError(f"dataset file {str(path)!r} holds kind {meta.get('kind')!r}; expected {kind!r}.")
    missing = [k for k in required if k not in arrays]
    if missing:
        raise UsageError(f"dataset file {str(path)!r} lacks the arrays {missing}; it holds {sorted(arrays)}.")
    return arrays, meta


DEMONSTRATIONS_KIND = "demonstrations"


@dataclass(frozen=True)
class DemonstrationDataset:
    """Expert demonstrations for imitation (SPaCIL): episodes stored back to back.

    Attributes:
        observations: ``(n, obs_dim)`` float32 observations (the state each action was taken in).
        actions: ``(n, act_dim)`` float32 actions sent to the environment.
        returns: ``(episodes,)`` environment return of each episode.
        lengths: ``(episodes,)`` number of steps of each episode (they sum to ``n``).
        env_id: Gymnasium id, e.g. ``Hopper-v5``.
        env_version: versions of what produced the data, e.g. ``{"gymnasium": "1.4.0", "mujoco": "..."}``.
        seed: base seed of the episodes' resets (episode ``k`` reset with ``seed + k``).
        source: where the actions came from (e.g. the expert's run folder).
    """

    observations: np.ndarray
    actions: np.ndarray
    returns: np.ndarray
    lengths: np.ndarray
    env_id: str
    env_version: dict[str, str]
    seed: int
    source: str = ""

    def __post_init__(self) -> None:
        obs, act = np.asarray(self.observations), np.asarray(self.actions)
        ret, lens = np.asarray(self.returns), np.asarray(self.lengths)
        if obs.ndim != 2 or act.ndim != 2 or obs.shape[0] != act.shape[0]:
            raise UsageError(
                f"demonstrations need observations (n, obs_dim) and actions (n, act_dim) with the same n, "
                f"got shapes {obs.shape} and {act.shape}."
            )
        if ret.ndim != 1 or lens.ndim != 1 or ret.shape != lens.shape or len(lens) == 0:
            raise UsageError(
                f"demonstrations need returns and lengths of shape (episodes,) with at least one episode, "
                f"got {ret.shape} and {lens.shape}."
            )
        if int(lens.sum()) != obs.shape[0] or (lens < 1).any():
            raise UsageError(
                f"demonstration lengths must be positive and sum to the {obs.shape[0]} stored steps, "
                f"got a sum of {int(lens.sum())}."
            )
        if not (np.isfinite(obs).all() and np.isfinite(act).all()):
            raise UsageError("demonstration observations or actions contain NaN or inf values.")

    @property
    def num_episodes(self) -> int:
        return len(self.lengths)

    @property
    def obs_dim(self) -> int:
        return int(self.observations.shape[1])

    @property
    def act_dim(self) -> int:
        return int(self.actions.shape[1])

    def episodes(self) -> list[tuple[np.ndarray, np.ndarray]]:
        """``[(obs (T_i, obs_dim), act (T_i, act_dim)), ...]`` per episode."""
        bounds = np.concatenate([[0], np.cumsum(self.lengths)]).tolist()
        return [
            (self.observations[bounds[i] : bounds[i + 1]], self.actions[bounds[i] : bounds[i + 1]])
            for i in range(len(self.lengths))
        ]

    def save(self, path: str | os.PathLike) -> None:
        """Write to ``path`` (``.npz``, atomic)."""
        save_npz(
            path,
            {
                "observations": np.asarray(self.observations, dtype=np.float32),
                "actions": np.asarray(self.actions, dtype=np.float32),
                "returns": np.asarray(self.returns, dtype=np.float64),
                "lengths": np.asarray(self.lengths, dtype=np.int64),
            },
            {
                "kind": DEMONSTRATIONS_KIND,
                "env_id": self.env_id,
                "env_version": dict(self.env_version),
                "seed": int(self.seed),
                "source": str(self.source),
            },
        )

    @staticmethod
    def load(path: str | os.PathLike) -> DemonstrationDataset:
        """Read a file written by :meth:`save`; a missing or malformed file raises :class:`UsageError`."""
        arrays, meta = load_npz(
            path, required=("observations", "actions", "returns", "lengths"), kind=DEMONSTRATIONS_KIND
        )
        if not isinstance(meta.get("env_id"), str):
            raise UsageError(f"dataset file {str(path)!r} has no env_id in its metadata.")
        try:
            return DemonstrationDataset(
                observations=arrays["observations"].astype(np.float32),
                actions=arrays["actions"].astype(np.float32),
                returns=arrays["returns"].astype(np.float64),
                lengths=arrays["lengths"].astype(np.int64),
                env_id=meta["env_id"],
                env_version=dict(meta.get("env_version") or {}),
                seed=int(meta.get("seed", 0)),
                source=str(meta.get("source", "")),
            )
        except UsageError as exc:
            raise UsageError(f"dataset file {str(path)!r} is malformed: {exc}") from exc
        except (TypeError, ValueError) as exc:
            raise UsageError(f"dataset file {str(path)!r} is malformed ({exc}).") from exc


TRAJECTORIES_KIND = "trajectories"
TRAJECTORY_STATUSES = ("converged", "not_converged", "diverged")


@dataclass(frozen=True)
class TrajectoryDataset:
    """Optimal trajectories of one task (the trajectory optimizer's output, VERONICA's teacher data).

    Attributes:
        task: the task key (``Task.key``: the registered name, ``+mismatch`` for that variant).
        X: ``(N, T+1, nx)`` states ``x = [q, v]`` (NaN rows where ``status == "diverged"``).
        U: ``(N, T, nu)`` controls (joint torques / cart force).
        goals: ``(N, nq)`` goal joint configurations.
        x0: ``(N, nx)`` initial states.
        costs: ``(N,)`` optimal costs.
        status: ``(N,)`` strings in ``TRAJECTORY_STATUSES``.
        iterations: ``(N,)`` solver iterations.
        seed: seed of the initial-state and goal draws.
        solver: solver settings (JSON-ready), e.g. ``{"solver": "crocoddyl.SolverBoxFDDP", "max_iter": 300}``.
        version: smoothpolicy version that wrote the data.
    """

    task: str
    X: np.ndarray
    U: np.ndarray
    goals: np.ndarray
    x0: np.ndarray
    costs: np.ndarray
    status: np.ndarray
    iterations: np.ndarray
    seed: int
    solver: dict[str, Any]
    version: str

    def __post_init__(self) -> None:
        X, U, G, x0 = (np.asarray(a) for a in (self.X, self.U, self.goals, self.x0))
        if X.ndim != 3 or U.ndim != 3 or X.shape[0] != U.shape[0] or X.shape[1] != U.shape[1] + 1:
            raise UsageError(
                f"trajectories need X (N, T+1, nx) and U (N, T, nu); got shapes {X.shape} and {U.shape}."
            )
        N, nx = X.shape[0], X.shape[2]
        if G.ndim != 2 or G.shape[0] != N or 2 * G.shape[1] != nx:
            raise UsageError(f"trajectory goals must have shape ({N}, {nx // 2}); got {G.shape}.")
        if x0.shape != (N, nx):
            raise UsageError(f"trajectory x0 must have shape ({N}, {nx}); got {x0.shape}.")
        for name in ("costs", "status", "iterations"):
            if np.asarray(getattr(self, name)).shape != (N,):
                raise UsageError(
                    f"trajectory {name} must have shape ({N},); got {np.asarray(getattr(self, name)).shape}."
                )
        bad = sorted(set(np.asarray(self.status).tolist()) - set(TRAJECTORY_STATUSES))
        if bad:
            raise UsageError(f"trajectory status values {bad} are not in {list(TRAJECTORY_STATUSES)}.")
        ok = np.asarray(self.status) != "diverged"
        if not (np.isfinite(X[ok]).all() and np.isfinite(U[ok]).all()):
            raise UsageError("trajectories not marked diverged contain NaN or inf values.")

    @property
    def N(self) -> int:
        """Number of trajectories."""
        return int(self.X.shape[0])

    @property
    def T(self) -> int:
        """Horizon (control steps)."""
        return int(self.U.shape[1])

    @property
    def valid(self) -> np.ndarray:
        """``(N,)`` mask of trajectories with data (status not ``"diverged"``)."""
        return np.asarray(self.status) != "diverged"

    @property
    def converged(self) -> np.ndarray:
        """``(N,)`` mask of converged trajectories."""
        return np.asarray(self.status) == "converged"

    @classmethod
    def from_result(
        cls, result: Any, *, x0: np.ndarray, goals: np.ndarray, seed: int, version: str
    ) -> TrajectoryDataset:
        """Wrap a ``smoothpolicy.trajopt.TrajoptResult`` (duck-typed) with its inputs."""
        settings = result.settings.as_dict() if hasattr(result.settings, "as_dict") else dict(result.settings)
        return cls(
            task=str(result.task),
            X=np.asarray(result.X, dtype=np.float64),
            U=np.asarray(result.U, dtype=np.float64),
            goals=np.asarray(goals, dtype=np.float64),
            x0=np.asarray(x0, dtype=np.float64),
            costs=np.asarray(result.costs, dtype=np.float64),
            status=np.asarray(result.status).astype("<U13"),
            iterations=np.asarray(result.iterations, dtype=np.int64),
            seed=int(seed),
            solver=settings,
            version=str(version),
        )

    def save(self, path: str | os.PathLike) -> None:
        """Write to ``path`` (``.npz``, atomic, loadable with ``allow_pickle=False``)."""
        save_npz(
            path,
            {
                "X": np.asarray(self.X, dtype=np.float64),
                "U": np.asarray(self.U, dtype=np.float64),
                "goals": np.asarray(self.goals, dtype=np.float64),
                "x0": np.asarray(self.x0, dtype=np.float64),
                "costs": np.asarray(self.costs, dtype=np.float64),
                "status": np.asarray(self.status).astype("<U13"),
                "iterations": np.asarray(self.iterations, dtype=np.int64),
            },
            {
                "kind": TRAJECTORIES_KIND,
                "task": self.task,
                "seed": int(self.seed),
                "solver": dict(self.solver),
                "version": self.version,
                "N": self.N,
                "T": self.T,
                "nx": int(self.X.shape[2]),
                "nu": int(self.U.shape[2]),
            },
        )

    @staticmethod
    def load(path: str | os.PathLike, task: Any = None) -> TrajectoryDataset:
        """Read a file written by :meth:`save` and check it against its task.

        Args:
            path: the ``.npz`` file.
            task: the expected task (a ``Task`` or a registered name); ``None`` checks against the
                task named in the file.

        Raises:
            UsageError: the file is missing, unreadable, malformed, or does not match the task.
        """
        from smoothpolicy.tasks import make_task

        arrays, meta = load_npz(
            path, required=("X", "U", "goals", "x0", "costs", "status", "iterations"), kind=TRAJECTORIES_KIND
        )
        stored = meta.get("task")
        if not isinstance(stored, str):
            raise UsageError(f"dataset file {str(path)!r} has no task in its metadata.")
        if task is None:
            name, _, variant = stored.partition("+")
            task = make_task(name, mismatch=variant == "mismatch")
        elif isinstance(task, str):
            task = make_task(task)
        if stored != task.key:
            raise UsageError(
                f"dataset file {str(path)!r} holds trajectories of task {stored!r}; expected {task.key!r}."
            )
        want = {
            "X": (task.T + 1, task.nx),
            "U": (task.T, task.nu),
            "goals": (task.nq,),
            "x0": (task.nx,),
        }
        for name, shape in want.items():
            got = arrays[name].shape[1:]
            if got != shape:
                raise UsageError(
                    f"dataset file {str(path)!r}: array {name} has per-trajectory shape {got}; "
                    f"task {task.key!r} needs {shape}."
                )
        try:
            return TrajectoryDataset(
                task=stored,
                X=arrays["X"].astype(np.float64),
                U=arrays["U"].astype(np.float64),
                goals=arrays["goals"].astype(np.float64),
                x0=arrays["x0"].astype(np.float64),
                costs=arrays["costs"].astype(np.float64),
                status=arrays["status"].astype("<U13"),
                iterations=arrays["iterations"].astype(np.int64),
                seed=int(meta.get("seed", 0)),
                solver=dict(meta.get("solver") or {}),
                version=str(meta.get("version", "")),
            )
        except UsageError as exc:
            raise UsageError(f"dataset file {str(path)!r} is malformed: {exc}") from exc
