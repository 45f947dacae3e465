"""`reproduce` compares a finished training folder's config.json with the config its command builds now:
a preset that changed behind `--preset quick` makes the step *stale* (dry run names the fields, a run stops
with exit 2 and touches nothing, `--retrain-stale` moves the folder aside and trains again); a folder whose
config matches is done, with a record of the current kind (identity only, no config digest)."""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from smoothpolicy import cli
from smoothpolicy import runs as run_files
from smoothpolicy.reproduce import check_commands, plan, runner
from smoothpolicy.runio import UsageError


def _plan(tmp_path: Path, name: str = "veronica-table1", preset: str = "quick", seeds=(0,)):
    p = plan(name, preset, seeds=seeds, runs_root=tmp_path / "runs", reports_root=tmp_path / "rep")
    return check_commands(p, cli.build_parser())


def _fake_finished(p, step, config: dict) -> None:
    """A finished run folder and the record the current runner writes for it (identity, argv, command)."""
    step.path.mkdir(parents=True)
    algorithm = config.get("algorithm", "trpo")  # a TRPO config has no algorithm field
    data = {**run_files.config_json(algorithm, config), "preset": "quick", "device": "cpu"}
    (step.path / run_files.CONFIG).write_text(json.dumps(data))
    for f in (*step.done_files, step.path / run_files.CHECKPOINT, step.path / run_files.METRICS):
        f.write_bytes(b"x")
    step.record.parent.mkdir(parents=True, exist_ok=True)
    record = {"identity": list(step.identity), "argv": list(step.argv), "command": step.command}
    step.record.write_text(json.dumps(record))


def _tree(root: Path) -> dict[str, bytes]:
    return {str(f.relative_to(root)): f.read_bytes() for f in sorted(root.rglob("*")) if f.is_file()}


def _args(tmp_path: Path, *extra: str) -> list[str]:
    return ["reproduce", "veronica-table1", "--seeds", "0", "--runs", str(tmp_path / "runs"),
            "--reports", str(tmp_path / "rep"), *extra]  # fmt: skip


def test_the_built_config_is_the_presets(tmp_path):
    p = _plan(tmp_path)
    trains = [s for s in p.steps if s.kind == "train"]
    assert set(p.configs) == {s.record for s in trains}  # one config per training step, none for the rest
    from smoothpolicy.algorithms.veronica import preset

    sar = next(s for s in trains if "kuka3-sar" in s.path.name)
    want = preset("kuka3-reach", "quick", reg="sar", seed=0).to_json()
    assert p.configs[sar.record].config == json.loads(json.dumps(want))
    assert p.configs[sar.record].config["action_scale"] == "limits"
    assert p.configs[sar.record].defaults["action_scale"] == "raw"  # VeronicaConfig's default


def test_a_matching_config_is_done_and_resource_fields_do_not_count(tmp_path):
    p = _plan(tmp_path)
    step = next(s for s in p.steps if s.kind == "train")
    cfg = dict(p.configs[step.record].config)
    cfg.update(workers=2, device="cpu", torch_threads=2, backend="ray", address="auto")  # where, not what
    _fake_finished(p, step, cfg)
    assert runner.is_done(step) and runner.stale_changes(p, step) == []
    assert runner.check_stale(p) == []
    line = next(ln for ln in runner.describe(p).splitlines() if step.command in ln)
    assert " done " in line


def test_one_changed_field_is_stale_named_and_a_run_is_refused_untouched(tmp_path, capsys):
    p = _plan(tmp_path)
    step = next(s for s in p.steps if s.kind == "train")
    cfg = {**p.configs[step.record].config, "alpha": 1.0}  # trained when the preset said α = 1
    _fake_finished(p, step, cfg)
    changes = runner.stale_changes(p, step)
    assert [(c.name, c.saved, c.now, c.recorded) for c in changes] == [("alpha", 1.0, 0.1, True)]
    assert runner.is_done(step)  # the command and the files say done; only the config says stale

    assert cli.main(_args(tmp_path, "--dry-run")) == 0
    out = capsys.readouterr().out
    line = next(ln for ln in out.splitlines() if step.command in ln)
    assert "stale (config changed: alpha: 1.0 → 0.1)" in line
    readers = [s for s in p.steps if step.record in s.after]
    assert readers and all(
        " to run " in next(ln for ln in out.splitlines() if s.command in ln) for s in readers
    )

    before = _tree(tmp_path)
    assert cli.main(_args(tmp_path)) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and str(step.path) in err and "alpha: 1.0 → 0.1" in err
    assert "--retrain-stale" in err and f"{step.path}.stale-1" in err
    assert _tree(tmp_path) == before and not (tmp_path / "rep").exists()  # nothing written, nothing moved


def test_a_field_older_folders_lack_counts_as_its_default(tmp_path):
    """The bug this fixes: kuka3 runs trained before the quick preset gained action_scale="limits" have no
    action_scale in config.json (it did not exist; raw units was the behaviour) and were silently done."""
    p = _plan(tmp_path)
    step = next(s for s in p.steps if s.kind == "train")
    cfg = {k: v for k, v in p.configs[step.record].config.items() if k != "action_scale"}
    _fake_finished(p, step, cfg)
    changes = runner.stale_changes(p, step)
    assert [(c.name, c.saved, c.now, c.recorded) for c in changes] == [
        ("action_scale", "raw", "limits", False)
    ]
    assert str(changes[0]) == "action_scale: raw (default, not recorded) → limits"

    # where the preset asks for the default, the missing field is no change (the cart-pole keeps raw units)
    q = _plan(tmp_path / "cp", "veronica-cartpole", "tiny")
    cp = next(s for s in q.steps if s.kind == "train")
    assert q.configs[cp.record].config["action_scale"] == "raw"
    _fake_finished(q, cp, {k: v for k, v in q.configs[cp.record].config.items() if k != "action_scale"})
    assert runner.stale_changes(q, cp) == [] and runner.is_done(cp)


def test_an_interrupted_run_to_resume_is_checked_too(tmp_path):
    p = _plan(tmp_path)
    step = next(s for s in p.steps if s.kind == "train")
    _fake_finished(p, step, {**p.configs[step.record].config, "epochs": 3})
    step.record.unlink()  # no record: not done, but a checkpoint that --resume would continue
    step.done_files[0].unlink()
    assert not runner.is_done(step)
    assert [c.name for c in runner.stale_changes(p, step)] == ["epochs"]
    (step.path / run_files.CHECKPOINT).unlink()  # nothing to resume: the folder is started again anyway
    assert runner.stale_changes(p, step) == []


def test_retrain_stale_moves_the_folder_aside_and_trains_again(tmp_path, monkeypatch):
    ran = []

    def fake_child(call, log):
        argv = call.argv()
        ran.append(list(argv))
        step = next(s for s in p.steps if list(s.argv) == [a for a in argv if a != "--resume"])
        for f in step.done_files:
            f.parent.mkdir(parents=True, exist_ok=True)
            f.write_text("new")
        return 0

    monkeypatch.setattr(runner, "_run_child", fake_child)
    monkeypatch.setattr("smoothpolicy.reproduce.summary.write_summary", lambda p, **k: p.report_dir / "r.md")
    p = _plan(tmp_path, "veronica-cartpole", "tiny")
    step = next(s for s in p.steps if s.kind == "train")
    _fake_finished(p, step, {**p.configs[step.record].config, "num_trajectories": 7})
    old, old_record = _tree(step.path), step.record.read_bytes()

    with pytest.raises(UsageError, match="num_trajectories: 7 → 4"):
        runner.execute(p, command="x", echo=lambda s: None)
    assert not ran and _tree(step.path) == old

    lines = []
    assert runner.execute(p, command="x", echo=lines.append, retrain_stale=True) == 0
    moved = step.path.with_name(step.path.name + ".stale-1")
    assert _tree(moved) == old  # kept, byte for byte
    assert step.record.with_name(step.record.stem + ".stale-1.json").read_bytes() == old_record
    assert [a for a in ran[0] if a != "--resume"] == list(step.argv) and "--resume" not in ran[0]
    assert len(ran) == len(p.steps)  # the training and everything that reads it ran again
    assert any("moved to" in ln and ".stale-1" in ln for ln in lines)
    assert runner.stale_folder(step.path) == step.path.with_name(step.path.name + ".stale-2")


def test_what_a_stale_run_made_is_stale_too(tmp_path):
    """A stale expert makes its demonstrations and the imitation runs on them stale: continuing those with
    --resume would keep what the old expert made. --retrain-stale moves every one aside."""
    p = _plan(tmp_path, "spacil-table1")
    trains = [s for s in p.steps if s.kind == "train" and "reacher" in s.path.name.lower()]
    expert, demos, *imitation = trains
    assert demos.path.suffix == ".npz" and all(demos.record in s.after for s in imitation)
    cfg = p.configs[expert.record].config
    _fake_finished(p, expert, {**cfg, "iterations": cfg["iterations"] + 1})
    demos.path.write_bytes(b"demos")
    demos.record.write_text(json.dumps({"identity": list(demos.identity)}))
    for s in imitation:
        _fake_finished(p, s, p.configs[s.record].config)  # their own configs match
    got = {s.path.name: why for s, why in runner.stale_steps(p)}
    assert got == {
        expert.path.name: f"config changed: iterations: {cfg['iterations'] + 1} → {cfg['iterations']}",
        demos.path.name: f"reads stale {expert.path.name}",
        **{s.path.name: f"reads stale {demos.path.name}" for s in imitation},
    }
    with pytest.raises(UsageError, match=r"was trained with another config .* \(and 3 more stale outputs"):
        runner.check_stale(p)
    runner.check_stale(p, retrain_stale=True)
    for s in trains:
        assert not s.path.exists() and s.path.with_name(s.path.name + ".stale-1").exists()
        assert not s.record.exists()
    assert runner.stale_steps(p) == []
