"""``reproduce --backend ray --address ADDR``: each step a Ray task on a cluster (the step executor for Ray).

The runner (:func:`smoothpolicy.reproduce.runner.execute`) keeps its one scheduling rule (a step starts once
the steps it reads have finished, never beside one writing the same folder); this module only says whether a
ready step fits on the cluster now and runs it there. A step is a Ray task (``num_cpus=1`` unless the step
declares more, :attr:`Step.cpus`) that runs the same child process as a local step,
``python -m smoothpolicy.reproduce.child STEP.json``, in the orchestrator's working directory. So:

* the filesystem is shared: the runs, the reports and the working directory must be at the same path on every
  node. :meth:`RayExecutor.connect` checks it before any step: a file written into the runs folder here
  must be seen by a task pinned to each node (else one sentence, exit 2);
* smoothpolicy (and its dependencies) must be importable by the workers: installed on every node, or on a
  ``PYTHONPATH`` every worker gets;
* a training step that sends its trajectory optimization to the cluster too (its command carries
  ``--backend ray --address ADDR``, as before) holds one CPU while its solves need more: at least one of the
  cluster's CPUs is kept free of steps while such a step runs, so the solves always find one.

A task whose process dies (a signal) or whose Ray worker or node dies is run once more, continuing a training
from its checkpoint, as the local executor does; the child dies with its worker (``PR_SET_PDEATHSIG``), so
the retry never runs beside an orphan. Ctrl-C cancels the outstanding tasks (a running step's child gets
SIGINT and saves); finished steps keep their records. Each record's ``ran`` names the worker's host and Ray
node id.
"""

from __future__ import annotations

import datetime as _dt
import platform
import socket
import threading
import time
import uuid
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from smoothpolicy.reproduce.process import Outcome, StepLike, died, machine, prepare, run_child
from smoothpolicy.runio import UsageError

PROBE_TIMEOUT_S = 120.0  # how long the start-up check waits for every node to answer
CONNECT_TIMEOUT_S = 5.0  # how long the reachability check waits for the cluster's port


def _unreachable(address: str, why: str) -> UsageError:
    return UsageError(
        f"--address {address!r}: no Ray cluster answers there ({why}); start one with `ray start --head` and "
        "pass the address it prints (HOST:PORT), or auto on a node of a running cluster."
    )


def check_address(address: str) -> None:
    """Fail fast on an address no Ray cluster answers at (``ray.init`` would retry for minutes).

    ``HOST:PORT`` and ``ray://HOST:PORT`` must accept a TCP connection within :data:`CONNECT_TIMEOUT_S`;
    ``auto`` (a cluster started on this node) is left to Ray, which fails at once when there is none.

    Raises:
        UsageError: one sentence naming the address and why.
    """
    if address in ("auto", "local"):
        if address == "local":
            raise UsageError(
                "--address 'local' would start a new Ray on this machine; give the address of a running "
                "cluster (HOST:PORT or auto), or use --jobs N to run steps at once on this machine."
            )
        return
    hostport = address.removeprefix("ray://")
    host, sep, port = hostport.rpartition(":")
    if not sep or not host or not port.isdigit():
        raise UsageError(
            f"--address {address!r} is not a Ray address; accepted: HOST:PORT, ray://HOST:PORT, auto."
        )
    try:
        with socket.create_connection((host.strip("[]"), int(port)), timeout=CONNECT_TIMEOUT_S):
            pass
    except OSError as exc:
        raise _unreachable(address, exc.strerror or type(exc).__name__) from exc


def _import_ray() -> Any:
    try:
        import ray
    except ImportError as exc:  # pragma: no cover - depends on the install
        raise UsageError("--backend ray needs Ray on this machine: pip install 'smoothpolicy[ray]'.") from exc
    return ray


def _probe(token_file: str, token: str, cwd: str) -> dict[str, Any]:
    """On one node: does it see ``token_file`` (written by the orchestrator) and the working directory?"""
    import ray

    try:
        seen = Path(token_file).read_text() == token
    except OSError:
        seen = False
    return {
        "host": platform.node(),
        "node": ray.get_runtime_context().get_node_id(),
        "sees": seen,
        "cwd": Path(cwd).is_dir(),
    }


def _run_step(step: StepLike, cwd: str) -> dict[str, Any]:
    """The Ray task of a step: get its call ready and run its child in ``cwd`` (the orchestrator's)."""
    import ray

    root = Path(cwd)
    call = prepare(step, root)
    rc = run_child(call, step.log, cwd=root, forward_interrupt=True, die_with_parent=True)
    return {
        "rc": rc,
        "argv": list(call.argv()),
        "host": platform.node(),
        "node": ray.get_runtime_context().get_node_id(),
        "machine": machine(),
    }


def _sends_trajopt(step: StepLike) -> bool:
    """The step's trajectory optimization runs on the cluster too (``--backend ray`` in its command)."""
    return getattr(step.call, "backend", None) == "ray"


class RayExecutor:
    """Runs steps as Ray tasks on the cluster at ``address`` (made by :meth:`connect`)."""

    backend = "ray"

    def __init__(self, ray: Any, address: str, *, owned: bool, jobs: int, cwd: Path) -> None:
        self.ray, self.address, self.owned, self.cwd = ray, address, owned, cwd
        self.cap = jobs if jobs > 1 else None  # --jobs N caps the steps at once; else the cluster's CPUs
        self.total = self._cpus()
        self.stopping = False
        self._refs: dict[int, Any] = {}
        self._lock = threading.Lock()
        self._remote = ray.remote(num_cpus=1, max_retries=0)(_run_step)
        self.max_at_once = max(1, self.cap or int(self.total))

    # ---------------------------------------------------------------------------------- start-up
    @classmethod
    def connect(
        cls, address: str, steps: Iterable[StepLike], *, runs_root: Path, jobs: int = 1
    ) -> RayExecutor:
        """Connect to the cluster and check, before any step, that it can run ``steps``: reachable, a node
        with a CPU, every step fits on a node, every node sees ``runs_root`` and the working directory.

        Raises:
            UsageError: one sentence (the connection is closed again).
        """
        check_address(address)
        ray = _import_ray()
        owned = False
        if ray.is_initialized():  # this process is a driver already (a test, a notebook): the same cluster?
            current = ray.get_runtime_context().gcs_address
            if address != "auto" and address.removeprefix("ray://") != current:
                raise UsageError(
                    f"--address {address!r}: this process is connected to the Ray cluster at {current} already; "
                    "give that address or run reproduce in a new process."
                )
        else:
            try:
                ray.init(address=address, log_to_driver=False)
            except (ConnectionError, RuntimeError, ValueError) as exc:
                why = str(exc).strip().splitlines()[0].split(". ")[0].rstrip(".") if str(exc).strip() else ""
                raise _unreachable(address, why or type(exc).__name__) from exc
            owned = True
        try:
            ex = cls(ray, address, owned=owned, jobs=jobs, cwd=Path.cwd())
            ex._check(list(steps), Path(runs_root))
        except BaseException:
            if owned:
                ray.shutdown()
            raise
        return ex

    def _nodes(self) -> list[dict[str, Any]]:
        return [n for n in self.ray.nodes() if n.get("Alive") and n.get("Resources", {}).get("CPU", 0) > 0]

    def _cpus(self) -> float:
        return float(self.ray.cluster_resources().get("CPU", 0.0))

    def _check(self, steps: list[StepLike], runs_root: Path) -> None:
        nodes = self._nodes()
        if not nodes:
            raise UsageError(
                f"--address {self.address!r}: the Ray cluster has no node with a CPU to run steps on."
            )
        biggest = max(n["Resources"]["CPU"] for n in nodes)
        for step in steps:
            cpus = getattr(step, "cpus", 1)
            need = cpus + (1 if _sends_trajopt(step) else 0)
            if cpus > biggest or need > self.total:
                raise UsageError(
                    f"step {getattr(step, 'name', step.path)} needs {cpus} CPU(s) on one node"
                    + (" and one more for its trajectory optimization" if need > cpus else "")
                    + f", but the Ray cluster at {self.address} has {self.total:g} CPUs (at most {biggest:g} "
                    "on a node); add nodes or run it with --jobs on a bigger machine."
                )
        self._check_shared(nodes, runs_root)

    def _check_shared(self, nodes: list[dict[str, Any]], runs_root: Path) -> None:
        from ray.util.scheduling_strategies import NodeAffinitySchedulingStrategy

        root = (self.cwd / runs_root).resolve()
        root.mkdir(parents=True, exist_ok=True)
        token = uuid.uuid4().hex
        token_file = root / f".ray-probe-{token}"
        token_file.write_text(token)
        probe = self.ray.remote(num_cpus=0, max_retries=0)(_probe)
        try:
            refs = {
                n["NodeManagerHostname"]: probe.options(
                    scheduling_strategy=NodeAffinitySchedulingStrategy(n["NodeID"], soft=False)
                ).remote(str(token_file), token, str(self.cwd))
                for n in nodes
            }
            deadline = time.monotonic() + PROBE_TIMEOUT_S
            for host, ref in refs.items():
                try:
                    got = self.ray.get(ref, timeout=max(1.0, deadline - time.monotonic()))
                except self.ray.exceptions.GetTimeoutError as exc:
                    raise UsageError(
                        f"the Ray node {host} did not answer the start-up check within {PROBE_TIMEOUT_S:.0f} s; "
                        "check that its workers can start (ray status)."
                    ) from exc
                except self.ray.exceptions.RayError as exc:
                    first = str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__
                    raise UsageError(
                        f"the Ray node {host} cannot run a step ({first}); install smoothpolicy and its "
                        "dependencies on every node (the same versions as here)."
                    ) from exc
                if not (got["sees"] and got["cwd"]):
                    what = (
                        f"the runs folder {root}" if not got["sees"] else f"the working directory {self.cwd}"
                    )
                    raise UsageError(
                        f"the Ray node {got['host']} ({got['node'][:12]}) does not see {what}; reproduce "
                        "--backend ray --address needs a filesystem every node shares at the same paths."
                    )
        finally:
            token_file.unlink(missing_ok=True)

    # ---------------------------------------------------------------------------------- scheduling
    def admits(self, step: StepLike, running: list[StepLike]) -> bool:
        """Whether ``step`` may start now beside ``running`` (the steps started and not finished)."""
        if not running:
            return True
        if self.cap is not None and len(running) >= self.cap:
            return False
        held = sum(getattr(s, "cpus", 1) for s in running) + getattr(step, "cpus", 1)
        reserve = 1 if _sends_trajopt(step) or any(map(_sends_trajopt, running)) else 0
        return held + reserve <= self.total

    def take(self, i: int, step: StepLike) -> str:
        """Book ``step`` (index ``i``) as started; what its "running" line adds."""
        return f", Ray task ({getattr(step, 'cpus', 1)} CPU)"

    def release(self, i: int) -> None:
        self.total = self._cpus() or self.total  # nodes may have joined or left

    def run(self, i: int, step: StepLike, say: Callable[[str], None]) -> Outcome:
        """Run ``step`` as a Ray task, once more if its process or worker died; how it ended."""
        ex = self.ray.exceptions
        started = _dt.datetime.now().astimezone().isoformat(timespec="seconds")
        ts = time.perf_counter()
        attempts, rc, argv, where, mach, error = 0, 130, list(getattr(step, "argv", ())), {}, None, ""
        cpus = getattr(step, "cpus", 1)
        while attempts < 2 and not self.stopping:
            attempts += 1
            with self._lock:
                ref = self._remote.options(num_cpus=cpus).remote(step, str(self.cwd))
                self._refs[i] = ref
            error = ""
            try:
                got = self.ray.get(ref)
                rc, argv, mach = got["rc"], got["argv"], got["machine"]
                where = {"host": got["host"], "node": got["node"]}
            except ex.TaskCancelledError:
                rc, error = 130, "cancelled"
            except ex.RayTaskError as exc:  # an exception in the task itself: an error, not a death
                rc, error = 1, str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__
            except ex.RayError as exc:  # the worker, its node or its memory died under the step
                rc, error = -1, type(exc).__name__
            finally:
                with self._lock:
                    self._refs.pop(i, None)
            if not died(rc) or attempts == 2 or self.stopping:
                break
            what = f"Ray worker died ({error})" if error else f"process died (exit {rc})"
            say(f"its {what}; running it once more")
        ran = {**where, "backend": "ray", "address": self.address, "cpus": cpus, "attempts": attempts}
        return Outcome(rc, time.perf_counter() - ts, argv, attempts, started, ran, mach, error)

    def cancel(self) -> None:
        """Ctrl-C: start no more steps, cancel the outstanding tasks (a running step's child saves)."""
        self.stopping = True
        with self._lock:
            refs = list(self._refs.values())
        for ref in refs:
            self.ray.cancel(ref)

    def close(self) -> None:
        if self.owned:
            self.ray.shutdown()


__all__ = ["CONNECT_TIMEOUT_S", "PROBE_TIMEOUT_S", "RayExecutor", "check_address"]
