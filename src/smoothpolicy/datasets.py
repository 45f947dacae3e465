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
