"""Trajectory and demonstration containers stored as ``.npz`` (atomic writes, validated loads).

Files hold plain arrays plus one ``__meta__`` entry (a JSON string), so they load with
``numpy.load(allow_pickle=False)``. Dataset classes built on these helpers live below.
"""

from __future__ import annotations

import io
import json
import os
from collections.abc import Mapping, Sequence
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
