"""One step's process: get its call ready (resume or start again), run it as a child, tell a death from a failure.

What both executors share: the local one (:func:`smoothpolicy.reproduce.runner.execute`, ``--jobs``) runs
these in a thread of the orchestrator, the Ray one (:mod:`smoothpolicy.reproduce.cluster`) in a Ray task on a
node of the cluster. A step is ``python -m smoothpolicy.reproduce.child STEP.json`` (the call beside the step's
log) in the orchestrator's working directory, so the relative paths of a plan mean the same on every node of a
cluster whose filesystem is shared. Nothing here knows a plan or imports the runner.
"""

from __future__ import annotations

import os
import platform
import shutil
import signal
import subprocess
import sys
from dataclasses import dataclass, replace
from pathlib import Path
from typing import Any, Protocol

from smoothpolicy import __version__
from smoothpolicy import runs as run_files
from smoothpolicy.reproduce.calls import Call
from smoothpolicy.runio import atomic_write_json

# Set in a step's child by the Ray executor: the pid of the Ray worker that started it. The child dies with it
# (Linux: PR_SET_PDEATHSIG), so a retry never runs beside an orphan writing the same folder.
PARENT_ENV = "SMOOTHPOLICY_STEP_PARENT"


class StepLike(Protocol):
    """What running a step needs of a :class:`smoothpolicy.reproduce.runner.Step`."""

    kind: str
    path: Path
    log: Path
    resumable: bool
    call: Call | None


@dataclass(frozen=True)
class Outcome:
    """How a step's run ended.

    Attributes:
        rc: the exit code of its last process (negative: killed by that signal).
        wall_s: wall time of all its attempts.
        argv: the arguments of its last process (``--resume`` included when it continued a training).
        attempts: processes started (2: the first one died).
        started: local start time (ISO 8601).
        ran: where it ran (the record's ``ran``: host, backend, and the executor's own fields).
        machine: the machine it ran on (:func:`machine`); ``None``: the orchestrator's.
        error: what went wrong where there is no exit code of the step's own (a Ray error), else ``""``.
    """

    rc: int
    wall_s: float
    argv: list[str]
    attempts: int
    started: str
    ran: dict[str, Any]
    machine: dict[str, object] | None = None
    error: str = ""

    @property
    def resumed(self) -> bool:
        return "--resume" in self.argv


def machine() -> dict[str, object]:
    """Where this ran: platform, CPU model and count, Python, smoothpolicy version, load average."""
    cpu = platform.processor() or ""
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                cpu = line.split(":", 1)[1].strip()
                break
    except OSError:
        pass
    try:
        load = [round(v, 2) for v in os.getloadavg()]
    except OSError:  # pragma: no cover - not on every platform
        load = []
    return {
        "platform": platform.platform(),
        "cpu": cpu,
        "cpu_count": os.cpu_count(),
        "python": platform.python_version(),
        "smoothpolicy": __version__,
        "load_average": load,
    }


def prepare(step: StepLike, root: Path | None = None) -> Call:
    """The call to run now: with ``resume`` for an interrupted resumable run, else an empty start.

    ``root``: the directory the step's relative paths are relative to (``None``: this process's).
    """
    assert step.call is not None, "a planned step has its call"
    path = step.path if root is None else root / step.path
    if step.kind != "train" or not path.is_dir():
        return step.call
    if step.resumable and (path / run_files.CHECKPOINT).exists():
        return replace(step.call, resume=True)
    if any(path.iterdir()):  # started but nothing to resume from: the run starts again
        shutil.rmtree(path)
    return step.call


def step_file(log: Path) -> Path:
    """The call file of the step whose log is ``log`` (beside it: ``<id>.call.json``)."""
    return log.with_suffix(".call.json")


def run_child(
    call: Call,
    log: Path,
    *,
    cwd: Path | None = None,
    forward_interrupt: bool = False,
    die_with_parent: bool = False,
) -> int:
    """Run ``call`` in a child process (``python -m smoothpolicy.reproduce.child STEP.json``, the call written
    to :func:`step_file`) with output to ``log``; on Ctrl-C wait for the child to save.

    Args:
        cwd: the child's working directory (``None``: this process's); ``log`` is absolute or relative to it.
        forward_interrupt: on a ``KeyboardInterrupt`` here send the child SIGINT (a Ray task cancelled: the
            child is not in the terminal's process group); without it the child got the terminal's SIGINT.
        die_with_parent: the child dies with this process (:data:`PARENT_ENV`).
    """
    env = dict(os.environ)
    env.setdefault("OMP_NUM_THREADS", "1")
    env["PYTHONUNBUFFERED"] = "1"
    if die_with_parent:
        env[PARENT_ENV] = str(os.getpid())
    else:
        env.pop(PARENT_ENV, None)
    log = log if cwd is None else cwd / log
    log.parent.mkdir(parents=True, exist_ok=True)
    path = step_file(log)
    atomic_write_json(path, {"argv": list(call.argv()), "call": call.to_json()})
    with open(log, "ab") as fh:
        fh.write(f"\n$ smoothpolicy {' '.join(call.argv())}\n".encode())
        fh.flush()
        child = subprocess.Popen(
            [sys.executable, "-m", "smoothpolicy.reproduce.child", str(path)],
            stdout=fh,
            stderr=subprocess.STDOUT,
            stdin=subprocess.DEVNULL,
            env=env,
            cwd=cwd,
        )
        interrupted = False
        while True:
            try:  # a Ray cancel raises KeyboardInterrupt in this thread only between bytecodes: poll
                rc = child.wait(timeout=0.2) if forward_interrupt else child.wait()
                break
            except subprocess.TimeoutExpired:
                continue
            except KeyboardInterrupt:  # the child got (or now gets) SIGINT and is saving; let it finish
                if forward_interrupt and not interrupted and child.poll() is None:
                    child.send_signal(signal.SIGINT)
                interrupted = True
    if interrupted:
        raise KeyboardInterrupt
    return rc


def die_with_parent() -> None:
    """In a step's child: if :data:`PARENT_ENV` names the process that started it (a Ray worker), take
    Ctrl-C as ``KeyboardInterrupt`` again and die when that process dies (Linux ``PR_SET_PDEATHSIG``; exit
    at once if it is gone already). Without it nothing."""
    parent = os.environ.get(PARENT_ENV)
    if not parent:
        return
    # A Ray worker blocks (or ignores) SIGINT and its children inherit that: a cancelled task's SIGINT must
    # reach the step, which then saves and exits 130 as after Ctrl-C
    signal.signal(signal.SIGINT, signal.default_int_handler)
    if hasattr(signal, "pthread_sigmask"):
        signal.pthread_sigmask(signal.SIG_UNBLOCK, {signal.SIGINT})
    if not sys.platform.startswith("linux"):
        return
    import ctypes

    pr_set_pdeathsig = 1
    try:
        ctypes.CDLL(None, use_errno=True).prctl(pr_set_pdeathsig, int(signal.SIGKILL), 0, 0, 0)
    except (OSError, AttributeError):  # pragma: no cover - no prctl in this libc
        return
    if os.getppid() != int(parent):  # it died before the line above
        os._exit(137)


def tail(path: Path, lines: int = 15) -> str:
    try:
        return "\n".join(path.read_text(errors="replace").splitlines()[-lines:])
    except OSError:
        return ""


# A child that ends like this died (killed by a signal, e.g. out of memory) rather than failed: it is retried
# once. Exit codes 1 (an error), 2 (bad input) and 130 (Ctrl-C) are its own answer and are not retried.
def died(rc: int) -> bool:
    return rc < 0 or (rc > 128 and rc != 130)


__all__ = [
    "PARENT_ENV",
    "Outcome",
    "StepLike",
    "die_with_parent",
    "died",
    "machine",
    "prepare",
    "run_child",
    "step_file",
    "tail",
]
