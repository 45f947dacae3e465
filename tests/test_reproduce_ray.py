"""`reproduce --backend ray --address ADDR` (issue 14 item 6, the Ray half): each step a Ray task on the cluster.

A real tiny experiment through a local two-CPU Ray cluster gives the sequential run's files byte for byte and
records the Ray node each step ran on; a step whose Ray worker is killed (its child dies with it) and one whose
process is killed are each run once more and succeed; an address no cluster answers at, a malformed one and a
cluster whose nodes do not see the runs folder stop with one sentence and exit 2 before any step; the CPU
admission keeps one CPU free for the trajectory optimization of a training step that sends it to the cluster.
"""

from __future__ import annotations

import json
import os
import platform
import signal
import socket
import threading
import time
from pathlib import Path
from types import SimpleNamespace

import pytest

from smoothpolicy.cli import main
from smoothpolicy.reproduce import cluster, plan
from smoothpolicy.reproduce.runner import RESOURCE_FIELDS, step_file


def _closed_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _argv(root: Path, *extra: str, seeds: str = "0") -> list[str]:
    return ["reproduce", "veronica-cartpole", "--preset", "tiny", "--seeds", seeds,
            "--runs", str(root / "runs"), "--reports", str(root / "rep"), *extra]  # fmt: skip


def test_an_address_no_cluster_answers_at_is_exit_2_before_any_work(tmp_path, capsys):
    address = f"127.0.0.1:{_closed_port()}"
    t0 = time.perf_counter()
    assert main(_argv(tmp_path, "--backend", "ray", "--address", address)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and err.count(". ") == 0, err  # one sentence
    assert f"--address {address!r}: no Ray cluster answers there" in err
    assert time.perf_counter() - t0 < 30  # not Ray's minutes of retries
    assert not (tmp_path / "runs").exists() and not (tmp_path / "rep").exists()  # nothing written


@pytest.mark.parametrize("address", ["nowhere", "host:port", "local"])
def test_a_malformed_address_is_exit_2(tmp_path, capsys, address):
    assert main(_argv(tmp_path, "--backend", "ray", "--address", address)) == 2
    err = capsys.readouterr().err
    assert f"--address {address!r}" in err and len(err.strip().splitlines()) == 1
    assert not (tmp_path / "runs").exists()


def _fake_executor(cpus: float, jobs: int = 1) -> cluster.RayExecutor:
    ray = SimpleNamespace(cluster_resources=lambda: {"CPU": cpus}, remote=lambda **kw: lambda f: f)
    return cluster.RayExecutor(ray, "h:1", owned=False, jobs=jobs, cwd=Path.cwd())


def test_admission_fills_the_cpus_but_keeps_one_for_trajopt_on_the_cluster(tmp_path):
    pl = plan("veronica-table1", "quick", seeds=(0, 1, 2, 3, 4, 5), runs_root=tmp_path, backend="ray",
              address="h:1")  # fmt: skip
    trains = [s for s in pl.steps if s.kind == "train"]
    evals = [s for s in pl.steps if s.kind == "evaluate"]
    assert all(s.call.backend == "ray" for s in trains) and len(trains) >= 5
    ex = _fake_executor(4)

    def admitted(candidates):
        running = []
        for s in candidates:
            if ex.admits(s, running):
                running.append(s)
        return running

    assert len(admitted(trains)) == 3  # 3 steps + 1 CPU for their trajectory optimization = 4
    assert len(admitted(evals)) == 4  # nothing sent to the cluster from inside: every CPU
    assert len(admitted([replace_cpus(evals[0], 3), *evals[1:]])) == 2  # a step that asks for 3 CPUs
    capped = _fake_executor(4, jobs=2)
    running = []
    for s in evals:
        if capped.admits(s, running):
            running.append(s)
    assert len(running) == 2  # --jobs 2 caps the steps at once on the cluster
    assert _fake_executor(1).admits(trains[0], [])  # nothing running: a step always starts


def test_the_report_says_which_ray_node_ran_a_step():
    from smoothpolicy.reproduce.summary import _ran_on

    ran = {
        "host": "n1",
        "node": "0123456789abcdef",
        "backend": "ray",
        "address": "h:1",
        "cpus": 1,
        "attempts": 1,
    }
    assert _ran_on({"ran": ran}) == "n1 (ray node 0123456789ab, 1 CPU)"
    assert _ran_on({"ran": {**ran, "cpus": 2, "attempts": 2}}) == (
        "n1 (ray node 0123456789ab, 2 CPUs, 2 attempts: the first process died)"
    )


def replace_cpus(step, cpus):
    from dataclasses import replace

    return replace(step, cpus=cpus)


# ----------------------------------------------------------------------------------- a real cluster
@pytest.fixture(scope="module")
def ray_cluster():
    ray = pytest.importorskip("ray")
    if ray.is_initialized():  # pragma: no cover - another test left one
        ray.shutdown()
    ray.init(num_cpus=2, include_dashboard=False, log_to_driver=False)
    try:
        yield ray
    finally:
        ray.shutdown()


def _children() -> dict[int, str]:
    """pid -> command line of every ``smoothpolicy.reproduce.child`` process."""
    out = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                cmd = (d / "cmdline").read_bytes().replace(b"\0", b" ").decode()
            except OSError:
                continue
            if "smoothpolicy.reproduce.child" in cmd:
                out[int(d.name)] = cmd
    return out


def _alive(pid: int) -> bool:
    try:
        return (Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[0]) != "Z"
    except OSError:
        return False


class _Killer(threading.Thread):
    """Kills, once each, the Ray worker running the step whose call file is ``worker_of`` and the child
    process of the step whose call file is ``child_of``; notes whether the worker's child died with it."""

    def __init__(self, worker_of: Path, child_of: Path):
        super().__init__(daemon=True)
        self.targets = {str(worker_of): "worker", str(child_of): "child"}
        self.done: dict[str, int] = {}
        self.orphan_alive: bool | None = None
        self.stop = threading.Event()

    def run(self):
        while not self.stop.is_set() and len(self.done) < 2:
            for pid, cmd in _children().items():
                for target, what in self.targets.items():
                    if what in self.done or not cmd.rstrip().endswith(target):
                        continue
                    time.sleep(1.0)  # let it start working
                    if what == "worker":
                        ppid = int(Path(f"/proc/{pid}/stat").read_text().split(")")[-1].split()[1])
                        os.kill(ppid, signal.SIGKILL)
                        deadline = time.monotonic() + 15
                        while _alive(pid) and time.monotonic() < deadline:
                            time.sleep(0.2)
                        self.orphan_alive = _alive(pid)
                    else:
                        os.kill(pid, signal.SIGKILL)
                    self.done[what] = pid
            time.sleep(0.1)


@pytest.mark.slow
def test_steps_as_ray_tasks_give_the_sequential_files_and_survive_a_killed_worker(
    tmp_path, capsys, ray_cluster, run_comparison
):
    """The tiny experiment, sequential on this machine and as Ray tasks (its training's worker killed once,
    its evaluation's process killed once): the same policies, configs (but where they ran), evaluations and
    metrics, byte for byte; every record names the Ray node; the killed steps took 2 attempts."""
    seq, ray_root = tmp_path / "seq", tmp_path / "ray"
    assert main(_argv(seq)) == 0
    address = ray_cluster.get_runtime_context().gcs_address
    p = plan("veronica-cartpole", "tiny", seeds=(0,), runs_root=ray_root / "runs", reports_root=ray_root / "rep",
             backend="ray", address=address)  # fmt: skip
    train = next(s for s in p.steps if s.kind == "train")
    ev = next(s for s in p.steps if s.kind == "evaluate")
    killer = _Killer(step_file(train.log), step_file(ev.log))
    killer.start()
    try:
        assert main(_argv(ray_root, "--backend", "ray", "--address", address)) == 0
    finally:
        killer.stop.set()
    out = capsys.readouterr().out
    assert set(killer.done) == {"worker", "child"}
    assert killer.orphan_alive is False  # the killed worker's child died with it: no orphan beside the retry
    assert f"{train.name}: its Ray worker died (WorkerCrashedError); running it once more" in out
    assert f"{ev.name}: its process died (exit -9); running it once more" in out

    run_files, metric_rows = run_comparison
    a, b = run_files(seq), run_files(ray_root)
    assert (
        a.keys() == b.keys() and any(k.name == "policy.pt" for k in a) and any("eval-" in k.name for k in a)
    )
    differ = [k for k in a if a[k] != b[k] and k.name not in ("metrics.jsonl", "config.json")]
    assert not differ, differ
    for k in a:
        if k.name == "config.json":  # equal but for where the trajectory optimization ran
            ca, cb = json.loads(a[k]), json.loads(b[k])
            assert cb["config"]["backend"] == "ray" and cb["config"]["address"] == address
            for c in (ca, cb):
                for f in RESOURCE_FIELDS:
                    c["config"].pop(f, None)
            assert ca == cb
        if k.name == "metrics.jsonl":  # wall times differ; everything else is equal
            assert metric_rows(a[k]) == metric_rows(b[k])

    node = ray_cluster.get_runtime_context().get_node_id()
    for step in p.steps:
        ran = json.loads(step.record.read_text())["ran"]
        assert ran["backend"] == "ray" and ran["node"] == node and ran["host"] == platform.node()
        assert ran["cpus"] == 1 and ran["address"] == address
        assert ran["attempts"] == (2 if step in (train, ev) else 1)
    report = (ray_root / "rep" / "veronica-cartpole" / "tiny" / "report.md").read_text()
    assert f"(ray node {node[:12]}, 1 CPU, 2 attempts: the first process died)" in report


def test_a_node_that_does_not_see_the_runs_folder_is_exit_2(tmp_path, capsys, monkeypatch, ray_cluster):
    def blind_probe(token_file, token, cwd):  # defined here: Ray ships it by value; a node on another disk
        import platform

        import ray

        return {"host": platform.node(), "node": ray.get_runtime_context().get_node_id(), "sees": False,
                "cwd": True}  # fmt: skip

    monkeypatch.setattr(cluster, "_probe", blind_probe)
    address = ray_cluster.get_runtime_context().gcs_address
    assert main(_argv(tmp_path, "--backend", "ray", "--address", address)) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1 and "does not see the runs folder" in err, err
    assert "needs a filesystem every node shares at the same paths" in err
    assert not any((tmp_path / "runs").rglob(".steps"))  # no step ran
    assert not list((tmp_path / "runs").glob(".ray-probe-*"))  # the probe file is gone
    assert ray_cluster.is_initialized()  # the caller's connection is left as it was


@pytest.mark.slow
def test_ctrl_c_cancels_the_tasks_and_keeps_the_finished_steps(tmp_path, ray_cluster):
    """Ctrl-C while the second seed trains on the cluster: exit 130, the first seed's training keeps its record,
    the running step's child got SIGINT (through the task's cancel) and saved (no record, no process left),
    nothing else started."""
    from smoothpolicy.reproduce import runner

    address = ray_cluster.get_runtime_context().gcs_address
    p = plan("veronica-cartpole", "tiny", seeds=(0, 1), runs_root=tmp_path / "runs", reports_root=tmp_path / "rep",
             backend="ray", address=address)  # fmt: skip
    first, second = (s for s in p.steps if s.kind == "train")
    target = str(step_file(second.log))
    seen: dict[str, int] = {}

    def interrupt():
        deadline = time.monotonic() + 300
        while time.monotonic() < deadline:
            pids = [pid for pid, cmd in _children().items() if cmd.rstrip().endswith(target)]
            if pids:
                seen["child"] = pids[0]
                time.sleep(2.0)
                os.kill(os.getpid(), signal.SIGINT)
                return
            time.sleep(0.1)

    threading.Thread(target=interrupt, daemon=True).start()
    lines: list[str] = []
    rc = runner.execute(p, command="x", echo=lines.append, cluster=address)
    assert rc == 130, lines
    assert "child" in seen and not _alive(seen["child"])
    assert first.record.exists() and not second.record.exists()
    assert not any(s.record.exists() for s in p.steps if s.kind != "train")
    assert any(ln.startswith("interrupted:") for ln in lines)
    assert "interrupted: the last finished iteration is saved" in second.log.read_text()  # it saved, exit 130
