"""Run folders: the only code that knows their file names and the ``config.json`` schema.

A run folder holds

* ``config.json`` — ``{"algorithm": str, "version": str, "config": {...}}`` (the config dataclass as JSON),
  plus what describes the run but is not its config: ``preset`` (the named preset it started from, ``null``
  for none) and ``device`` (the torch device it actually trained on);
* ``metrics.jsonl`` — one JSON object per iteration (:meth:`RunFolder.log`), mirrored to TensorBoard (``tb/``);
* ``checkpoint.pt`` — everything the remaining iterations need (:meth:`RunFolder.save_checkpoint`),
  loadable with ``torch.load(weights_only=True)``;
* ``policy.pt`` (the best or latest policy) and ``policy-last.pt`` (the policy when training stopped);
* ``eval-<name>.json`` — evaluations (:func:`eval_file_name` is the one naming rule);
* algorithm-specific artifacts written through :meth:`RunFolder.write_bytes` (PPO's ``sb3_model.zip``).

:func:`config_dict` is a config object as its trainer writes it, :func:`config_changes` the fields in which
a folder's config differs from another (what ``reproduce`` calls a stale run).

Writers go through :class:`RunFolder` (create, refuse, resume); readers through :func:`open_run`, which
also opens folders written by earlier versions: a flat ``config.json`` (the config's fields at the top
level, with ``version`` beside them: VERONICA, BC, PPO) and ``{"algorithm", "config"}`` without a version
(TRPO, GAIL, SPaCIL).

Ground floor: imports the standard library, numpy (through :mod:`runio`) and torch only.
"""

from __future__ import annotations

import json
import math
import os
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from smoothpolicy._version import __version__
from smoothpolicy.runio import (
    UsageError,
    append_jsonl,
    atomic_write_bytes,
    atomic_write_json,
    ensure_writable_dir,
    read_jsonl,
)

CONFIG = "config.json"
METRICS = "metrics.jsonl"
CHECKPOINT = "checkpoint.pt"
POLICY = "policy.pt"
POLICY_LAST = "policy-last.pt"
TENSORBOARD = "tb"

# The schemas ``config.json`` has had: ``current`` {"algorithm", "version", "config"}; ``flat`` the config's
# fields at the top level (VERONICA/BC/PPO folders of earlier
# versions); ``nested`` {"algorithm", "config"} (TRPO/GAIL/SPaCIL folders of earlier versions).
SCHEMAS = ("current", "flat", "nested")
# Keys of ``config.json`` beside the config that describe the run (``RunFolder(meta=...)``, ``set_meta``).
META_KEYS = ("preset", "device")


def eval_file_name(name: str, mode: str = "free", split: str = "test") -> str:
    """The evaluation file of a run: ``eval-<name>.json``, ``eval-<mode>-<name>.json`` for another grasp mode,
    with ``<split>-`` after ``eval-`` for a split other than ``test`` (``eval-val-holding-<name>.json``).

    ``name`` is a file-safe label: a disturbance's slug (``none``, ``sensor_0.01``), ``model``, ``final``,
    ``perturb``.
    """
    prefix = ("" if split == "test" else f"{split}-") + ("" if mode == "free" else f"{mode}-")
    return f"eval-{prefix}{name}.json"


def kept_eval_file_name(file_name: str, episodes: int, seed: int) -> str:
    """Where an evaluation file ``file_name`` of the same policy but other settings is kept when a new one
    takes its name: ``eval-none.json`` of 10 episodes, seed 0 -> ``eval-none.kept-10ep-seed0.json``."""
    stem = file_name.removesuffix(".json")
    return f"{stem}.kept-{int(episodes)}ep-seed{int(seed)}.json"


@dataclass(frozen=True)
class RunRecord:
    """What :func:`open_run` reads.

    Attributes:
        path: the run folder.
        algorithm: ``veronica``, ``bc``, ``ppo``, ``trpo``, ``gail``, ``spacil``, ... (``?`` if unknown).
        version: the smoothpolicy version that wrote it (``None`` for folders written before versions were kept).
        config: the config as JSON (a dict of the config dataclass's fields).
        schema: which ``config.json`` schema the folder uses (one of :data:`SCHEMAS`).
        meta: the run's description beside the config (``preset``, ``device``; empty for older folders).
    """

    path: Path
    algorithm: str
    version: str | None
    config: dict[str, Any]
    schema: str = "current"
    meta: dict[str, Any] = field(default_factory=dict)

    @property
    def preset(self) -> str | None:
        """The preset the run started from (``None`` if none or not recorded)."""
        return self.meta.get("preset")

    @property
    def device(self) -> str | None:
        """The torch device the run trained on (``None`` if not recorded)."""
        return self.meta.get("device")

    @property
    def metrics(self) -> list[dict[str, Any]]:
        """The records of ``metrics.jsonl`` (none if absent)."""
        return read_metrics(self.path)

    def file(self, name: str) -> Path:
        """The path of a file of this run (``policy.pt``, ``eval-none.json``, ...)."""
        return self.path / name

    @property
    def policy_path(self) -> Path:
        return self.path / POLICY

    def flat_config(self) -> dict[str, Any]:
        """The config with ``algorithm`` beside its fields (what evaluation and reports label runs by)."""
        return {**self.config, "algorithm": self.algorithm}


def parse_config_json(data: Any, where: str = CONFIG) -> tuple[str, str | None, dict[str, Any], str]:
    """``(algorithm, version, config, schema)`` of the content of a ``config.json`` in any schema.

    Raises:
        UsageError: it is not a JSON object.
    """
    if not isinstance(data, dict):
        raise UsageError(f"{where!r} is not a JSON object; is it a smoothpolicy run folder?")
    if isinstance(data.get("config"), dict) and isinstance(data.get("algorithm"), str):
        schema = "current" if "version" in data else "nested"
        return data["algorithm"], data.get("version"), dict(data["config"]), schema
    config = {k: v for k, v in data.items() if k != "version"}
    return str(config.get("algorithm", "?")), data.get("version"), config, "flat"


def is_run(path: str | os.PathLike) -> bool:
    """Whether ``path`` holds a run (a ``config.json`` or a ``checkpoint.pt``)."""
    path = Path(path)
    return (path / CONFIG).exists() or (path / CHECKPOINT).exists()


def open_run(path: str | os.PathLike) -> RunRecord:
    """Read a run folder's ``config.json`` (any schema).

    Raises:
        UsageError: one sentence naming the folder and what is wrong.
    """
    path = Path(path)
    if not path.is_dir():
        raise UsageError(f"run folder {str(path)!r} does not exist or is not a folder.")
    cfg_path = path / CONFIG
    if not cfg_path.is_file():
        raise UsageError(f"run folder {str(path)!r} has no config.json; is it a smoothpolicy run folder?")
    try:
        data = json.loads(cfg_path.read_text())
    except (OSError, ValueError) as exc:
        raise UsageError(f"{str(cfg_path)!r} is not valid JSON ({exc}).") from exc
    algorithm, version, config, schema = parse_config_json(data, str(cfg_path))
    meta = {k: data[k] for k in META_KEYS if schema == "current" and k in data}
    return RunRecord(path=path, algorithm=algorithm, version=version, config=config, schema=schema, meta=meta)


def read_metrics(path: str | os.PathLike) -> list[dict[str, Any]]:
    """The records of a run folder's ``metrics.jsonl`` (none if absent).

    Raises:
        UsageError: a line is not JSON.
    """
    file = Path(path) / METRICS
    try:
        return read_jsonl(file)
    except ValueError as exc:
        raise UsageError(f"{str(file)!r} has a line that is not JSON ({exc}).") from exc


def config_json(algorithm: str, config: Mapping[str, Any]) -> dict[str, Any]:
    """The content of ``config.json`` for a run of ``algorithm`` with ``config`` (JSON-ready dict)."""
    return {
        "algorithm": algorithm,
        "version": __version__,
        "config": json.loads(json.dumps(config, default=list)),
    }


def config_dict(config: Any) -> dict[str, Any]:
    """A config object as its trainer writes it into ``config.json``: its ``to_json()`` where it has one,
    else ``dataclasses.asdict``, as JSON (tuples as lists)."""
    import dataclasses

    data = config.to_json() if hasattr(config, "to_json") else dataclasses.asdict(config)
    return json.loads(json.dumps(data, default=list))


def same_config_except(*keys: str) -> Callable[[dict[str, Any], dict[str, Any]], list[str]]:
    """A resume check: the names of the fields that differ between the saved and the new config, ignoring
    ``keys`` (dotted for nested fields, e.g. ``trpo.iterations``)."""

    def strip(cfg: dict[str, Any]) -> dict[str, Any]:
        out = json.loads(json.dumps(cfg, default=list))
        for key in keys:
            *head, last = key.split(".")
            node = out
            for part in head:
                node = node.get(part) if isinstance(node, dict) else None
            if isinstance(node, dict):
                node.pop(last, None)
        return out

    def differ(saved: dict[str, Any], now: dict[str, Any]) -> list[str]:
        a, b = strip(saved), strip(now)
        return sorted(k for k in set(a) | set(b) if a.get(k) != b.get(k))

    return differ


@dataclass(frozen=True)
class FieldChange:
    """A config field whose value in a run folder's ``config.json`` differs from the value asked for now.

    Attributes:
        name: the field (dotted for nested fields, e.g. ``trpo.batch_size``).
        saved: the value the run was trained with (its default where ``config.json`` has no such field).
        now: the value asked for now.
        recorded: whether ``config.json`` holds the field (``False``: it was written before the field existed,
            and ``saved`` is the field's default).
    """

    name: str
    saved: Any
    now: Any
    recorded: bool = True

    def __str__(self) -> str:
        saved = json.dumps(self.saved) if not isinstance(self.saved, str) else self.saved
        now = json.dumps(self.now) if not isinstance(self.now, str) else self.now
        return f"{self.name}: {saved}{'' if self.recorded else ' (default, not recorded)'} \u2192 {now}"


def config_changes(
    saved: Mapping[str, Any],
    now: Mapping[str, Any],
    *,
    defaults: Mapping[str, Any] | None = None,
    ignore: tuple[str, ...] = (),
) -> list[FieldChange]:
    """The fields of ``now`` (a config as JSON) whose value differs from ``saved`` (a run folder's config).

    A field ``saved`` lacks (a folder written before the field existed) stands for its default in
    ``defaults`` and differs only if ``now`` holds another value; a field only ``saved`` holds (one the config
    no longer has, or a record the writer adds beside the config, such as SB3's ``task``) is not compared.
    ``ignore`` names top-level fields that are not compared; nested configs are compared field by field.
    """
    defaults = defaults or {}
    out: list[FieldChange] = []

    def walk(a: Mapping[str, Any], b: Mapping[str, Any], d: Mapping[str, Any], prefix: str) -> None:
        for key in sorted(b):
            if not prefix and key in ignore:
                continue
            value = b[key]
            if key not in a:
                if key in d and d[key] != value:
                    out.append(FieldChange(prefix + key, d[key], value, recorded=False))
                elif key not in d:
                    out.append(FieldChange(prefix + key, None, value, recorded=False))
            elif isinstance(value, dict) and isinstance(a[key], dict):
                sub = d.get(key)
                walk(a[key], value, sub if isinstance(sub, dict) else {}, f"{prefix}{key}.")
            elif a[key] != value:
                out.append(FieldChange(prefix + key, a[key], value))

    walk(json.loads(json.dumps(dict(saved), default=list)), json.loads(json.dumps(dict(now), default=list)),
         defaults, "")  # fmt: skip
    return out


class RunFolder:
    """The folder of a training run, for writing.

    ``resume=False`` refuses a folder that already holds a run (of any algorithm: nothing in it is touched);
    ``resume=True`` requires a run of the same ``algorithm`` (``also`` lists other algorithm names a resumed
    run may carry, e.g. a GAIL family) whose config passes ``check`` (returns the names of the differing
    fields; default: all fields equal). On resume ``config.json`` is rewritten only if it differs (an
    extended iteration count, an old schema).

    Args:
        path: the run folder (created if needed).
        algorithm: the algorithm name written into ``config.json``.
        config: the config as a JSON-ready dict; ``None`` on resume takes the saved one (VERONICA resumes
            with the folder's own config).
        resume: continue the run in ``path``.
        check: resume check ``(saved, now) -> differing field names`` (it may also raise its own
            :class:`UsageError`).
        field: the option the folder came from (named in errors).
        meta: ``preset``, ``device`` (:data:`META_KEYS`) written beside the config; on resume the saved
            values are kept unless given again.
    """

    def __init__(
        self,
        path: str | os.PathLike,
        algorithm: str,
        config: Mapping[str, Any] | None,
        *,
        resume: bool,
        check: Callable[[dict[str, Any], dict[str, Any]], list[str]] | None = None,
        field: str = "--out",
        meta: Mapping[str, Any] | None = None,
    ):
        path = Path(path)
        self.saved: RunRecord | None = None
        if resume:
            if not (path / CONFIG).is_file():
                raise UsageError(
                    f"--resume: {str(path)!r} holds no run to resume from (no config.json, no checkpoint.pt); "
                    "start a new run without --resume."
                )
            self.saved = open_run(path)
            if config is None:
                config = self.saved.config
            changed = (check or same_config_except())(self.saved.config, dict(config))
            if self.saved.algorithm != algorithm:
                raise UsageError(
                    f"--resume: {str(path)!r} holds a {self.saved.algorithm} run, not {algorithm}; "
                    "resume it with its own command or give a new folder."
                )
            if changed:
                raise UsageError(
                    f"--resume: the config differs from {str(path / CONFIG)!r} in {changed}; "
                    "resume with the same options."
                )
        elif path.exists() and is_run(path):
            found = ""
            if (path / CONFIG).is_file():
                try:
                    found = f" (a {open_run(path).algorithm} run)"
                except UsageError:
                    found = ""
            raise UsageError(
                f"{field} {str(path)!r} already holds a run; pass --resume to continue it or give a new "
                f"folder{found}."
            )
        if config is None:
            raise ValueError("config is required for a new run")
        self.path = ensure_writable_dir(path, field)
        self.algorithm = algorithm
        self.config = json.loads(json.dumps(dict(config), default=list))
        unknown = sorted(set(meta or {}) - set(META_KEYS))
        if unknown:
            raise ValueError(f"meta keys {unknown} are not known; accepted: {', '.join(META_KEYS)}")
        self.meta = {**(self.saved.meta if self.saved else {}), **dict(meta or {})}
        if (
            self.saved is None
            or self.saved.schema != "current"
            or self.saved.config != self.config
            or self.saved.meta != self.meta
        ):
            self._write_config()
        self._writer: Any = None

    def _write_config(self) -> None:
        atomic_write_json(self.path / CONFIG, {**config_json(self.algorithm, self.config), **self.meta})

    def set_meta(self, **meta: Any) -> None:
        """Record ``preset``/``device`` beside the config (rewrites ``config.json`` if they change)."""
        unknown = sorted(set(meta) - set(META_KEYS))
        if unknown:
            raise ValueError(f"meta keys {unknown} are not known; accepted: {', '.join(META_KEYS)}")
        new = {**self.meta, **meta}
        if new != self.meta:
            self.meta = new
            self._write_config()

    # ------------------------------------------------------------------------------------- files
    @property
    def metrics_path(self) -> Path:
        return self.path / METRICS

    @property
    def checkpoint_path(self) -> Path:
        return self.path / CHECKPOINT

    def file(self, name: str) -> Path:
        return self.path / name

    def has_checkpoint(self) -> bool:
        return self.checkpoint_path.is_file()

    # ----------------------------------------------------------------------------------- metrics
    def _tb(self) -> Any:
        if self._writer is None:
            try:
                from torch.utils.tensorboard import SummaryWriter
            except ImportError:  # pragma: no cover - tensorboard is a dependency
                self._writer = False
                return None
            self._writer = SummaryWriter(log_dir=str(self.path / TENSORBOARD))
        return self._writer or None

    def log(self, record: Mapping[str, Any], *, step: int | None = None, tensorboard: bool = True) -> None:
        """Append ``record`` to ``metrics.jsonl`` (atomically) and its finite numbers to TensorBoard
        (x-axis ``step``, default ``record["iteration"]``)."""
        append_jsonl(self.metrics_path, dict(record))
        if not tensorboard or ("iteration" not in record and step is None):
            return
        writer = self._tb()
        if writer is None:
            return
        step = int(record["iteration"]) if step is None else int(step)
        for key, val in record.items():
            if key == "iteration" or isinstance(val, bool) or not isinstance(val, (int, float)):
                continue
            if math.isfinite(float(val)):
                writer.add_scalar(key, float(val), step)
        writer.flush()

    def metrics(self) -> list[dict[str, Any]]:
        return read_metrics(self.path)

    def truncate_metrics(self, last_iteration: int) -> None:
        """Keep only the records with ``iteration <= last_iteration`` (those the checkpoint covers)."""
        rows = [r for r in self.metrics() if int(r["iteration"]) <= int(last_iteration)]
        atomic_write_bytes(
            self.metrics_path, "".join(json.dumps(r, sort_keys=True) + "\n" for r in rows).encode()
        )

    def clear_metrics(self) -> None:
        if self.metrics_path.exists():
            self.metrics_path.unlink()

    # ------------------------------------------------------------------------------- checkpoints
    def save_checkpoint(self, state: Mapping[str, Any]) -> None:
        """Write ``checkpoint.pt`` atomically (plain tensors, numbers, strings only: ``weights_only`` loads it)."""
        import io

        import torch

        buf = io.BytesIO()
        torch.save(dict(state), buf)
        atomic_write_bytes(self.checkpoint_path, buf.getvalue())

    def load_checkpoint(self) -> dict[str, Any]:
        """Read ``checkpoint.pt`` with ``weights_only=True``; an unreadable file is a :class:`UsageError`."""
        import torch

        try:
            return torch.load(self.checkpoint_path, map_location="cpu", weights_only=True)
        except Exception as exc:
            raise UsageError(f"checkpoint {str(self.checkpoint_path)!r} cannot be read ({exc}).") from exc

    # ---------------------------------------------------------------------------------- policies
    def policy_file(self, *, last: bool = False) -> Path:
        """Where the policy goes: ``policy.pt`` (the best or latest) or, ``last=True``, ``policy-last.pt``
        (the policy when training stopped). Written with :func:`smoothpolicy.policies.save_policy`."""
        return self.path / (POLICY_LAST if last else POLICY)

    def has_policy(self) -> bool:
        return (self.path / POLICY).is_file()

    # ---------------------------------------------------------------------------------- the rest
    def write_json(self, name: str, obj: Any) -> Path:
        atomic_write_json(self.path / name, obj)
        return self.path / name

    def write_bytes(self, name: str, data: bytes) -> Path:
        atomic_write_bytes(self.path / name, data)
        return self.path / name

    def close(self) -> None:
        if self._writer:
            self._writer.close()
        self._writer = None


__all__ = [
    "CHECKPOINT",
    "CONFIG",
    "META_KEYS",
    "METRICS",
    "POLICY",
    "POLICY_LAST",
    "SCHEMAS",
    "FieldChange",
    "RunFolder",
    "RunRecord",
    "config_changes",
    "config_dict",
    "config_json",
    "eval_file_name",
    "is_run",
    "kept_eval_file_name",
    "open_run",
    "parse_config_json",
    "read_metrics",
    "same_config_except",
]
