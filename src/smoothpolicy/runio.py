"""Small, dependency-free helpers for run folders: atomic writes, JSON lines, errors.

Every file a run writes goes through :func:`atomic_write_bytes` (temporary file + rename), so a crash
or Ctrl-C never leaves a half-written file behind.
"""

from __future__ import annotations

import json
import os
import tempfile
from pathlib import Path
from typing import Any


class UsageError(ValueError):
    """Bad user input at a boundary (CLI, config, file); the CLI prints it and exits with code 2."""


def atomic_write_bytes(path: str | os.PathLike, data: bytes) -> None:
    """Write ``data`` to ``path`` through a temporary file in the same folder and ``os.replace``."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    finally:
        if os.path.exists(tmp):
            os.unlink(tmp)


def atomic_write_json(path: str | os.PathLike, obj: Any) -> None:
    """Write ``obj`` as indented JSON, atomically."""
    atomic_write_bytes(
        path, (json.dumps(obj, indent=2, sort_keys=True, default=_json_default) + "\n").encode()
    )


def append_jsonl(path: str | os.PathLike, record: dict[str, Any]) -> None:
    """Append one JSON object as a line (rewrites the file atomically, so a crash never truncates it)."""
    path = Path(path)
    old = path.read_bytes() if path.exists() else b""
    line = json.dumps(record, sort_keys=True, default=_json_default) + "\n"
    atomic_write_bytes(path, old + line.encode())


def read_jsonl(path: str | os.PathLike) -> list[dict[str, Any]]:
    """All records of a JSON-lines file (an absent file has none)."""
    path = Path(path)
    if not path.exists():
        return []
    return [json.loads(line) for line in path.read_text().splitlines() if line.strip()]


def ensure_writable_dir(path: str | os.PathLike, field: str = "--out") -> Path:
    """Create ``path`` if needed and check it is a writable folder, else raise :class:`UsageError`."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise UsageError(f"{field} {str(path)!r} exists and is not a folder; give a folder path.")
    try:
        path.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise UsageError(
            f"{field} {str(path)!r} cannot be created ({exc.strerror}); give a writable folder."
        ) from exc
    if not os.access(path, os.W_OK):
        raise UsageError(f"{field} {str(path)!r} is not writable; give a writable folder.")
    return path


def _json_default(obj: Any) -> Any:
    try:
        import numpy as np

        if isinstance(obj, np.generic):
            return obj.item()
        if isinstance(obj, np.ndarray):
            return obj.tolist()
    except ImportError:  # pragma: no cover
        pass
    if isinstance(obj, Path):
        return str(obj)
    if isinstance(obj, tuple):
        return list(obj)
    raise TypeError(f"cannot write {type(obj).__name__} as JSON")
