"""reproduce's steps are calls (issue 14 item 4): sub-commands with typed fields, from which the command line
is rendered and the config built without any parser. The CLI, given the rendered command line, builds the
same config object as the call, for every training step of every experiment × preset; a call survives its
trip to the child as JSON; the child runs it with the CLI's exit codes and messages; reproduce never
imports the CLI."""

from __future__ import annotations

import json
import subprocess
import sys
from dataclasses import replace

import pytest

from smoothpolicy import cli
from smoothpolicy import runs as run_files
from smoothpolicy.reproduce import EXPERIMENTS, build_configs, plan, runner
from smoothpolicy.reproduce.calls import (
    CALLS,
    CompareRuns,
    Evaluate,
    PerturbCheck,
    TrainPPO,
    TrainVeronica,
    call_from_json,
)

CASES = [(n, p) for n, e in EXPERIMENTS.items() for p in e.preset_names]
PARSER = cli.build_parser()


def _finished_veronica_run(path, task="kuka3-reach", num_trajectories=500, iterations=2):
    """What ``train ppo --match-samples`` reads of a VERONICA run: its config and metrics records."""
    path.mkdir(parents=True)
    data = run_files.config_json("veronica", {"task": task, "num_trajectories": num_trajectories})
    (path / run_files.CONFIG).write_text(json.dumps(data))
    (path / run_files.METRICS).write_text(
        "".join(json.dumps({"iteration": i}) + "\n" for i in range(iterations))
    )


@pytest.mark.parametrize("backend", [None, "ray"])
@pytest.mark.parametrize("name,preset", CASES)
def test_the_cli_builds_the_calls_config_from_its_command_line(name, preset, backend, tmp_path):
    p = plan(name, preset, seeds=(0, 1), runs_root=tmp_path / "runs", reports_root=tmp_path / "rep",
             backend=backend, address="auto" if backend else None)  # fmt: skip
    trains = [s for s in p.steps if s.kind == "train"]
    for s in trains:
        if isinstance(s.call, TrainPPO) and s.call.match_samples:
            _finished_veronica_run(tmp_path / s.call.match_samples)
    compared = 0
    for step in trains:
        want = step.call.config(log=lambda line: None)
        args = PARSER.parse_args(list(step.argv) + (["--resume"] if step.resumable else []))
        if want is None:  # demos: no config; the CLI has none either
            assert not callable(getattr(args, "config", None)), step.command
            continue
        got = args.config(args)
        assert type(got) is type(want) and got == want, step.command
        assert repr(got) == repr(want), step.command  # field for field, in type: 1 and 1.0 differ here
        compared += 1
    assert compared == len([s for s in trains if s.call.name != "demos"]) > 0
    built = build_configs(p)  # the stale check's configs: the same objects, as JSON
    assert set(built.configs) == {s.record for s in trains if s.call.name != "demos"}


def test_check_commands_refuses_a_command_line_the_cli_reads_otherwise(tmp_path):
    p = plan("veronica-cartpole", "tiny", runs_root=tmp_path / "runs", reports_root=tmp_path / "rep")
    assert runner.check_commands(p, PARSER).configs  # agrees
    step = next(s for s in p.steps if s.kind == "train")
    # a call whose config differs from what its (unchanged) command line gives the CLI
    bad = replace(step, call=replace(step.call, fields=(*step.call.fields, ("epochs", "3"))))
    wrong = tuple(bad if s is step else s for s in p.steps)
    with pytest.raises(runner.UsageError, match=r"the CLI builds another config .* \(fields \['epochs'\]\)"):
        runner.check_commands(replace(p, steps=wrong), PARSER)


@pytest.mark.parametrize("name,preset", CASES)
def test_every_call_survives_json_and_renders_its_steps_command_line(name, preset):
    p = plan(name, preset, split="val")
    for step in p.steps:
        back = call_from_json(json.loads(json.dumps(step.call.to_json())))
        assert back == step.call and type(back) is type(step.call)
        assert back.argv() == step.argv and step.call.kind == step.kind
    assert {type(s.call).__name__ for p2 in (p,) for s in p2.steps} <= set(CALLS)


def test_calls_render_typed_fields_and_resolve_references():
    ev = Evaluate(folder="runs/a", episodes=100, disturbances=("none", "sensor:0.01"), seed=0, cache="@cache",
                  split="val", progress=False)  # fmt: skip
    assert ev.argv() == ("evaluate", "runs/a", "--episodes", "100", "--disturbance", "none,sensor:0.01",
                         "--seed", "0", "--cache", "@cache", "--split", "val", "--no-progress")  # fmt: skip
    assert ev.references() == ("@cache",)
    assert ev.with_paths(lambda t: "/c" if t == "@cache" else t).cache == "/c"
    tv = TrainVeronica(task="kuka3-reach", reg="sar", fields=(("eps", "0.01"),), out="o", seed=2, resume=True)
    assert tv.argv() == ("train", "veronica", "--task", "kuka3-reach", "--reg", "sar", "--preset", "quick",
                         "--eps", "0.01", "--out", "o", "--seed", "2", "--resume")  # fmt: skip
    cfg = tv.config()
    assert (cfg.eps, cfg.seed, cfg.reg, cfg.action_scale) == (0.01, 2, "sar", "limits")  # typed, the preset's
    pc = PerturbCheck(folder="r", noise=("0", "0.1"), j_trajectories=5)
    assert pc.argv() == ("perturb-check", "r", "--noise", "0,0.1", "--j-trajectories", "5")
    rel = PerturbCheck(folder="r", noise=("0.1",), noise_scale="relative")
    assert rel.argv() == ("perturb-check", "r", "--noise", "0.1", "--noise-scale", "relative")
    cmp = CompareRuns(runs=("a", "b"), out="rep", also=("sensor:0.05",), title="T")
    assert cmp.argv() == ("compare", "a", "b", "--out", "rep", "--also", "sensor:0.05", "--title", "T")


@pytest.mark.parametrize(
    "make",
    [
        lambda: TrainVeronica(task=3, reg="sar"),  # a task is a name
        lambda: TrainVeronica(algorithm="ppo", task="kuka3-reach", reg="sar"),  # not a Literal choice
        lambda: Evaluate(episodes=True),  # a bool is no episode count
        lambda: Evaluate(disturbances="none"),  # a tuple of labels, not one string
        lambda: PerturbCheck(noise=(0.1,)),  # as the command line writes it
        lambda: TrainVeronica(task="kuka3-reach", reg="sar", fields=(("eps", [0.01]),)),  # no list
    ],
)
def test_a_call_checks_its_field_types_when_made(make):
    with pytest.raises(TypeError, match=r"must be"):
        make()


def _child(where, call) -> subprocess.CompletedProcess:
    path = where / "step.call.json"
    path.write_text(json.dumps({"argv": list(call.argv()), "call": call.to_json()}))
    return subprocess.run([sys.executable, "-m", "smoothpolicy.reproduce.child", str(path)], capture_output=True,
                          text=True, timeout=300, cwd=where)  # fmt: skip


def _tree(root) -> list[str]:
    return sorted(str(p.relative_to(root)) for p in root.rglob("*"))


@pytest.mark.parametrize(
    "call",
    [
        Evaluate(folder="no-such-run", disturbances=("none",), progress=False),
        CompareRuns(runs=("no-such-run",), out="rep", progress=False),
        PerturbCheck(folder="no-such-run", noise=("0",), progress=False),
        TrainVeronica(task="no-such-task", reg="sar", out="o", progress=False),
    ],
    ids=lambda c: c.name,
)
def test_the_child_answers_bad_input_as_the_cli_does(call, tmp_path, capsys, monkeypatch):
    """Exit 2 and the CLI's one sentence, and the same files left behind as the CLI leaves."""
    (tmp_path / "child").mkdir()
    (tmp_path / "cli").mkdir()
    res = _child(tmp_path / "child", call)
    monkeypatch.chdir(tmp_path / "cli")
    assert cli.main(list(call.argv())) == 2
    want = capsys.readouterr().err
    assert (res.returncode, res.stderr) == (2, want) and want.count("\n") == 1 and "error:" in want
    assert _tree(tmp_path / "child") == sorted(["step.call.json", *_tree(tmp_path / "cli")])


def test_reproduce_plans_and_builds_configs_without_importing_the_cli():
    code = (
        "import sys; from smoothpolicy.reproduce import build_configs, plan; import smoothpolicy.reproduce.child;"
        "p = build_configs(plan('veronica-table1')); assert p.configs;"
        "assert 'smoothpolicy.cli' not in sys.modules, 'reproduce imported the CLI'"
    )
    subprocess.run([sys.executable, "-c", code], timeout=300, check=True)


ENV = "InvertedPendulum-v5"
TINY_TRPO = (("batch_size", "500"), ("policy_hidden", "16"), ("value_hidden", "16"), ("eval_every", "1"),
             ("eval_episodes", "1"), ("num_envs", "2"), ("value_epochs", "1"))  # fmt: skip
TINY_GAIL = (("trpo.num_envs", "2"), ("trpo.policy_hidden", "16,16"), ("trpo.value_hidden", "16"),
             ("trpo.eval_episodes", "1"), ("trpo.value_epochs", "1"), ("trpo.eval_every", "1"),
             ("final_eval_episodes", "1"), ("j_trajectories", "1"), ("disc_updates", "2"))  # fmt: skip


def _chain(root):
    """expert → demos → perturb-check → train gail, tiny, into ``root`` (the Table 1 chain of SPaCIL)."""
    from smoothpolicy.reproduce.calls import Demos, Expert, TrainImitation

    expert, demos = str(root / "expert"), str(root / "demos.npz")
    return (
        Expert(env=ENV, steps=1000, fields=TINY_TRPO, out=expert, progress=False),
        Demos(expert=expert, episodes=2, out=demos, progress=False),
        PerturbCheck(folder=expert, noise=("0", "0.01"), episodes=2, j_trajectories=2, progress=False),
        TrainImitation(
            algorithm="gail",
            env=ENV,
            demos=demos,
            iterations=1,
            batch_size=400,
            fields=TINY_GAIL,
            out=str(root / "gail"),
            seed=3,
            progress=False,
        ),
    )


def test_a_tiny_chain_through_the_child_gives_the_clis_files(tmp_path, monkeypatch, capsys):
    """Each kind of SPaCIL step (expert, demos, perturb-check, train gail) run by the child equals the same
    command line run by the CLI: the same policies, demonstrations and evaluations."""
    import numpy as np
    import torch

    monkeypatch.chdir(tmp_path)
    for call in _chain(tmp_path / "child"):
        (tmp_path / "child").mkdir(exist_ok=True)
        res = _child(tmp_path / "child", call)
        assert res.returncode == 0, res.stderr[-2000:]
    for call in _chain(tmp_path / "cli"):
        assert cli.main(list(call.argv())) == 0
    capsys.readouterr()

    def policy(root, run):
        return torch.load(root / run / run_files.POLICY, weights_only=True)

    for run in ("expert", "gail"):
        a, b = policy(tmp_path / "child", run), policy(tmp_path / "cli", run)
        sa, sb = a["state_dict"] if "state_dict" in a else a, b["state_dict"] if "state_dict" in b else b
        assert sa.keys() == sb.keys() and all(torch.equal(sa[k], sb[k]) for k in sa)
    da, db = np.load(tmp_path / "child" / "demos.npz"), np.load(tmp_path / "cli" / "demos.npz")
    arrays = [f for f in da.files if f != "__meta__"]  # the metadata names the expert's folder
    assert sorted(da.files) == sorted(db.files) and all(np.array_equal(da[f], db[f]) for f in arrays)
    for run, name in (("expert", "perturb"), ("gail", "final")):
        fa, fb = (
            json.loads((tmp_path / r / run / run_files.eval_file_name(name)).read_text())
            for r in ("child", "cli")
        )
        assert {k: v for k, v in fa.items() if k != "wall_s"} == {
            k: v for k, v in fb.items() if k != "wall_s"
        }
