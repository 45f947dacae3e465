"""`reproduce --jobs N` (issue 14 item 6): independent steps run at once, a step never starts before the
steps it reads nor beside one writing the same folder, a step whose process dies is retried once (and only
then), every record says where and how its step ran; a real tiny run gives the sequential run's files."""

from __future__ import annotations

import hashlib
import json
import subprocess
import sys
import threading
import time

import pytest

from smoothpolicy.cli import main
from smoothpolicy.reproduce import plan, runner


@pytest.fixture
def fake_children(monkeypatch):
    """Steps as short sleeps that write their done files (content: a hash of the command); logs the
    start/end of every step and the steps running at once."""
    log = {"events": [], "active": 0, "max_active": 0, "calls": {}}
    lock = threading.Lock()

    def fake(call, logfile):
        key = " ".join(a for a in call.argv() if a != "--resume")
        with lock:
            log["calls"][key] = log["calls"].get(key, 0) + 1
            n = log["calls"][key]
            log["active"] += 1
            log["max_active"] = max(log["max_active"], log["active"])
            log["events"].append(("start", key, time.perf_counter()))
        time.sleep(0.15)
        with lock:
            log["active"] -= 1
            log["events"].append(("end", key, time.perf_counter()))
        if any(d in key for d in log.get("die", ())) and n == 1:  # a real process that dies (SIGKILL)
            return subprocess.run(
                [sys.executable, "-c", "import os, signal; os.kill(os.getpid(), signal.SIGKILL)"]
            ).returncode
        if any(f in key for f in log.get("fail", ())):
            return 1
        step = log["by_argv"][key]
        for f in step.done_files:
            f.parent.mkdir(parents=True, exist_ok=True)
            f.write_text(json.dumps({"argv": hashlib.sha256(key.encode()).hexdigest()}))
        return 0

    monkeypatch.setattr(runner, "_run_child", fake)
    monkeypatch.setattr(
        "smoothpolicy.reproduce.summary.write_summary", lambda p, **k: p.report_dir / "report.md"
    )
    return log


def _plan(tmp_path, seeds=(0, 1)):
    return plan(
        "veronica-cartpole", "tiny", seeds=seeds, runs_root=tmp_path / "runs", reports_root=tmp_path / "rep"
    )


def _index(p, log):
    log["by_argv"] = {" ".join(s.argv): s for s in p.steps}


def test_independent_steps_run_at_once_after_what_they_read(tmp_path, fake_children):
    p = _plan(tmp_path)
    _index(p, fake_children)
    lines = []
    assert runner.execute(p, command="x", jobs=2, echo=lines.append) == 0
    assert fake_children["max_active"] == 2  # the two seeds' trainings overlap
    start = {k: t for e, k, t in fake_children["events"] if e == "start"}
    end = {k: t for e, k, t in fake_children["events"] if e == "end"}
    by_record = {s.record: " ".join(s.argv) for s in p.steps}
    for step in p.steps:  # never before what it reads
        for dep in step.after:
            if dep in by_record:
                assert start[" ".join(step.argv)] >= end[by_record[dep]]
    for step in p.steps:
        rec = json.loads(step.record.read_text())
        assert rec["ran"]["jobs"] == 2 and rec["ran"]["slot"] in (1, 2) and rec["ran"]["attempts"] == 1
        assert rec["ran"]["backend"] == "local" and rec["ran"]["host"]
    assert sum(": running" in ln for ln in lines) == len(p.steps)


def test_steps_writing_one_folder_never_overlap(tmp_path, fake_children):
    p = _plan(tmp_path)
    _index(p, fake_children)
    assert runner.execute(p, command="x", jobs=4, echo=lambda s: None) == 0
    train_paths = {s.record: s.path for s in p.steps if s.kind == "train"}
    locks = {" ".join(s.argv): runner._locks(s, train_paths) for s in p.steps}
    spans = {}
    for e, k, t in fake_children["events"]:
        spans.setdefault(k, [None, None])[0 if e == "start" else 1] = t
    keys = list(spans)
    for i, a in enumerate(keys):
        for b in keys[i + 1 :]:
            if locks[a] & locks[b]:
                assert spans[a][1] <= spans[b][0] or spans[b][1] <= spans[a][0], (a, b)


def test_a_step_whose_process_dies_is_retried_once_and_the_report_says_so(tmp_path, fake_children):
    from smoothpolicy.reproduce.summary import _ran_on

    p = _plan(tmp_path, seeds=(0,))
    _index(p, fake_children)
    train = next(s for s in p.steps if s.kind == "train")
    fake_children["die"] = (str(train.path),)
    lines = []
    assert runner.execute(p, command="x", jobs=2, echo=lines.append) == 0
    assert fake_children["calls"][" ".join(train.argv)] == 2
    assert any("its process died (exit -9); running it once more" in ln for ln in lines)
    rec = json.loads(train.record.read_text())
    assert rec["ran"]["attempts"] == 2
    assert "2 attempts: the first process died" in _ran_on(rec)


def test_a_failing_step_is_not_retried_and_stops_what_reads_it(tmp_path, fake_children):
    p = _plan(tmp_path, seeds=(0, 1))
    _index(p, fake_children)
    bad = next(s for s in p.steps if s.kind == "train" and s.path.name.endswith("seed0"))
    fake_children["fail"] = (str(bad.path),)
    assert runner.execute(p, command="x", jobs=2, echo=lambda s: None) == 1
    assert fake_children["calls"][" ".join(bad.argv)] == 1
    readers = [s for s in p.steps if bad.record in s.after]
    assert readers and not any(" ".join(s.argv) in fake_children["calls"] for s in readers)
    assert not bad.record.exists()


def test_bad_jobs_is_exit_2(tmp_path, capsys):
    argv = ["reproduce", "veronica-cartpole", "--preset", "tiny", "--jobs", "0", "--runs", str(tmp_path)]
    assert main(argv) == 2
    assert "--jobs 0 must be >= 1" in capsys.readouterr().err


def run_files(root):
    """relative path -> bytes of every run file (policies, configs, evaluations, metrics; not the step records)
    under ``root/runs``, ``root`` written as ROOT in configs and evaluations (tests/test_reproduce_ray.py too)."""
    out = {}
    for f in sorted((root / "runs").rglob("*")):
        if f.is_file() and f.suffix in (".pt", ".json", ".jsonl", ".npz") and ".steps" not in f.parts:
            data = f.read_bytes()
            if f.name == "config.json" or f.name.startswith("eval-"):
                data = data.replace(str(root).encode(), b"ROOT")
            out[f.relative_to(root)] = data
    return out


def metric_rows(data: bytes) -> list[dict]:
    """The rows of a metrics.jsonl without their wall times (everything else in them is equal across runs)."""
    return [
        {x: v for x, v in json.loads(ln).items() if not x.startswith("time")}
        for ln in data.decode().splitlines()
    ]


@pytest.mark.slow
def test_two_jobs_give_the_sequential_runs_files(tmp_path, capsys):
    """A real tiny experiment with two seeds, sequential and with --jobs 2: the same policies, evaluations and
    reports, byte for byte (the records differ only in timing and slot)."""
    roots = {}
    for jobs in (1, 2):
        root = tmp_path / f"jobs{jobs}"
        argv = ["reproduce", "veronica-cartpole", "--preset", "tiny", "--seeds", "0,1", "--jobs", str(jobs),
                "--runs", str(root / "runs"), "--reports", str(root / "rep")]  # fmt: skip
        t0 = time.perf_counter()
        assert main(argv) == 0
        roots[jobs] = (root, time.perf_counter() - t0)
    capsys.readouterr()

    a, b = run_files(roots[1][0]), run_files(roots[2][0])
    assert a.keys() == b.keys() and len(a) > 6
    differ = [k for k in a if a[k] != b[k] and k.name != "metrics.jsonl"]
    assert not differ, differ

    for k in a:
        if k.name == "metrics.jsonl":
            assert metric_rows(a[k]) == metric_rows(b[k])
    print(f"sequential {roots[1][1]:.1f} s, --jobs 2 {roots[2][1]:.1f} s")
