"""`smoothpolicy reproduce`: every experiment plans into commands the real parser accepts, shared runs
have one command, a tiny cart-pole reproduction runs end to end, and a rerun skips what is done."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest

from smoothpolicy import cli
from smoothpolicy.reporting import sci
from smoothpolicy.reproduce import EXPERIMENTS, check_commands, describe, is_done, plan
from smoothpolicy.reproduce.calls import call_from_json
from smoothpolicy.reproduce.registry import DISTURBANCES, robustness_eval
from smoothpolicy.reproduce.runner import build_configs, stale_changes, step_file
from smoothpolicy.runio import UsageError

PRESETS = [(name, p) for name, exp in EXPERIMENTS.items() for p in exp.preset_names]


@pytest.mark.parametrize(("name", "preset"), PRESETS)
def test_every_experiment_plans_and_its_commands_parse(name, preset, tmp_path):
    p = plan(name, preset, runs_root=tmp_path / "runs", reports_root=tmp_path / "reports")
    check_commands(
        p, cli.build_parser()
    )  # the real argparse parser (with --resume where it applies) + VERONICA configs
    assert p.steps and {s.kind for s in p.steps} >= {"train"}
    assert len({s.record for s in p.steps}) == len(p.steps)
    listing = describe(p)
    assert all(step.command in listing for step in p.steps)
    assert " done " not in listing  # nothing has run
    assert not (tmp_path / "runs").exists() and not (tmp_path / "reports").exists()  # planning writes nothing


def test_expected_runs():
    hop = plan("veronica-hopper", "quick")
    trains = [s for s in hop.steps if s.kind == "train"]
    assert [(s.argv[s.argv.index("--task") + 1], s.argv[s.argv.index("--reg") + 1]) for s in trains] == [
        ("hopper-hop", "none"),
        ("hopper-hop", "sar"),
    ]
    t1 = plan("veronica-table1", "quick")
    trains = [s for s in t1.steps if s.kind == "train"]
    assert [s.argv[s.argv.index("--reg") + 1] for s in trains] == ["none", "gaussian", "ar", "sar"]
    assert all("--preset" in s.argv and s.argv[s.argv.index("--preset") + 1] == "quick" for s in trains)
    evals = [s for s in t1.steps if s.kind == "evaluate"]
    assert len(evals) == 4 and all(",".join(DISTURBANCES) in s.argv for s in evals)
    assert [s.kind for s in t1.steps][-1] == "report"

    two = plan("veronica-table1", "paper", seeds=(0, 1))
    assert sum(s.kind == "train" for s in two.steps) == 8
    assert all(s.argv[s.argv.index("--preset") + 1] == "paper" for s in two.steps if s.kind == "train")

    quick_envs = {
        s.argv[s.argv.index("--env") + 1] for s in plan("spacil-table1", "quick").steps if "--env" in s.argv
    }
    assert quick_envs == {"Reacher-v5", "Hopper-v5"}
    paper = plan("spacil-table1", "paper")
    assert paper.seeds == (0, 1, 2, 3, 4)
    assert {s.argv[s.argv.index("--env") + 1] for s in paper.steps if "--env" in s.argv} == {
        f"{e}-v5" for e in ("Reacher", "Hopper", "Walker2d", "HalfCheetah", "Ant")
    }
    # spacil-ant (issue 17 item 3): spacil-table1's quick chain for Ant only, in its own folder, GAIL and
    # SPaCIL at the quick preset, the expert at zoo (named, though it is the command's default)
    ant = plan("spacil-ant", "quick", seeds=(5,))
    assert {s.argv[s.argv.index("--env") + 1] for s in ant.steps if "--env" in s.argv} == {"Ant-v5"}
    assert [s.argv[:2] for s in ant.steps if s.kind == "train"] == [
        ("expert", "--env"), ("demos", str(ant.steps[0].path)), ("train", "gail"), ("train", "spacil")
    ]  # fmt: skip
    presets = [s.argv[s.argv.index("--preset") + 1] for s in ant.steps if "--preset" in s.argv]
    assert presets == ["zoo", "quick", "quick"]
    assert all(s.home == "spacil-ant" for s in ant.steps if s.kind != "report")
    assert ant.steps[-1].argv[:2] == ("perturb-check", str(ant.steps[0].path)) and ant.seeds == (5,)
    # the paper budget of Ant is spacil-table1 --preset paper's; the refusal names what is accepted
    with pytest.raises(
        UsageError, match=r"^--preset 'paper' is not a preset of spacil-ant; accepted: quick\.$"
    ):
        plan("spacil-ant", "paper")
    # spacil-halfcheetah (issue 17 items 3 and 4): the same chain for HalfCheetah, every preset quick, GAIL and
    # SPaCIL at 200 iterations (1M steps of the quick batch of 5000), the expert at the quick preset's own
    hc = plan("spacil-halfcheetah", "quick", seeds=(5, 6))
    assert {s.argv[s.argv.index("--env") + 1] for s in hc.steps if "--env" in s.argv} == {"HalfCheetah-v5"}
    train = [s for s in hc.steps if s.argv[0] == "train"]
    assert len(train) == 4 and all(s.argv[s.argv.index("--iterations") + 1] == "200" for s in train)
    assert [s.argv[s.argv.index("--preset") + 1] for s in hc.steps if "--preset" in s.argv] == ["quick"] * 5
    assert "--iterations" not in hc.steps[0].argv and all(s.home == "spacil-halfcheetah" for s in train)
    # the configs these commands build: 200 generator iterations, the quick batch, the quick HalfCheetah weights
    # (λ1 = 500, λ2 = 1: docs/TUNING.md's third HalfCheetah screening; Table 3's 0.01, 0.001 before 2026-12-25)
    built = build_configs(hc)
    cfgs = [built.configs[s.record].config for s in train]
    assert [(c["trpo"]["iterations"], c["trpo"]["batch_size"]) for c in cfgs] == [(200, 5000)] * 4
    assert [(c["lambda1"], c["lambda2"]) for c in cfgs] == [(0.0, 0.0)] * 2 + [(500.0, 1.0)] * 2
    with pytest.raises(
        UsageError, match=r"^--preset 'paper' is not a preset of spacil-halfcheetah; accepted: quick\.$"
    ):
        plan("spacil-halfcheetah", "paper")
    # spacil-walker2d (issue 17 item 4): the same chain for Walker2d at the quick row, every preset quick: the
    # quick expert, GAIL and SPaCIL at the quick row's 100 iterations × 5000 steps with Table 3's Walker2d
    # weights (λ1 = 3000, λ2 = 1 since 2026-12-25: docs/TUNING.md, "SPaCIL λ on Walker2d at the quick budget";
    # Table 3's 0.001, 0.001 before)
    w2d = plan("spacil-walker2d", "quick", seeds=(5, 6))
    assert {s.argv[s.argv.index("--env") + 1] for s in w2d.steps if "--env" in s.argv} == {"Walker2d-v5"}
    train = [s for s in w2d.steps if s.argv[0] == "train"]
    assert len(train) == 4 and not any("--iterations" in s.argv for s in w2d.steps)
    assert [s.argv[s.argv.index("--preset") + 1] for s in w2d.steps if "--preset" in s.argv] == ["quick"] * 5
    assert all(s.home == "spacil-walker2d" for s in w2d.steps if s.kind != "report")
    built = build_configs(w2d)
    cfgs = [built.configs[s.record].config for s in train]
    assert [(c["trpo"]["iterations"], c["trpo"]["batch_size"]) for c in cfgs] == [(100, 5000)] * 4
    assert [(c["lambda1"], c["lambda2"]) for c in cfgs] == [(0.0, 0.0)] * 2 + [(3000.0, 1.0)] * 2
    with pytest.raises(
        UsageError, match=r"^--preset 'paper' is not a preset of spacil-walker2d; accepted: quick\.$"
    ):
        plan("spacil-walker2d", "paper")
    eps = plan("veronica-eps", "quick")
    assert [s.argv[s.argv.index("--eps") + 1] for s in eps.steps if "--eps" in s.argv] == [
        "0.01",
        "0.025",
        "0.05",
    ]
    ppo = next(s for s in plan("veronica-ppo", "quick").steps if s.argv[:2] == ("train", "ppo"))
    assert ppo.argv[ppo.argv.index("--match-samples") + 1].endswith("veronica-table1/quick/kuka3-sar-seed0")
    ray = plan("veronica-table2", "paper", backend="ray", address="auto")
    assert all(
        s.argv[-4:] == ("--backend", "ray", "--address", "auto") for s in ray.steps if s.kind == "train"
    )
    assert all("--backend" not in s.identity for s in ray.steps)
    check_commands(ray, cli.build_parser())


def test_shared_runs_have_one_command():
    """A run folder that several experiments name is trained by exactly one command."""
    for preset in ("quick", "paper"):
        seen: dict[Path, tuple[str, ...]] = {}
        for name in (n for n, e in EXPERIMENTS.items() if preset in e.preset_names):
            for step in plan(name, preset).steps:
                if step.kind == "train":
                    assert seen.setdefault(step.path, step.identity) == step.identity, step.path


def test_evaluation_file_names_match_the_protocol():
    from smoothpolicy.evaluation import eval_path
    from smoothpolicy.sim.disturbances import parse_disturbance

    for d in DISTURBANCES:
        assert d.replace(":", "_") == parse_disturbance(d).slug
    assert robustness_eval("r").outputs == tuple(eval_path("r", d).name for d in DISTURBANCES)
    modes = ("free", "holding")
    want = tuple(eval_path("r", d, m).name for m in modes for d in DISTURBANCES)
    assert robustness_eval("r", modes=modes).outputs == want


def test_list_and_dry_run(tmp_path, capsys):
    assert cli.main(["reproduce", "--list"]) == 0
    out = capsys.readouterr().out
    assert all(name in out for name in EXPERIMENTS) and "quick (seeds 0): ~" in out
    args = [
        "reproduce",
        "veronica-table1",
        "--dry-run",
        "--runs",
        str(tmp_path / "r"),
        "--reports",
        str(tmp_path),
    ]
    assert cli.main(args) == 0
    out = capsys.readouterr().out
    assert out.count(" to run  smoothpolicy ") == 9 and "estimated time" in out
    assert not (tmp_path / "r").exists()


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["nope"], "experiment 'nope' is not known; accepted: veronica-table1"),
        (
            ["veronica-table1", "--preset", "fast"],
            "--preset 'fast' is not a preset of veronica-table1; accepted: quick, paper",
        ),
        (["veronica-table1", "--seeds", "0,x"], "--seeds '0,x' must be comma-separated integers >= 0"),
        (["veronica-table1", "--seeds", "1,1"], "--seeds '1,1' lists a seed twice"),
        (["veronica-table1", "--backend", "slurm"], "--backend 'slurm' is not known; accepted: local, ray"),
        ([], "name an experiment"),
    ],
)
def test_bad_input_is_one_sentence_and_exit_2(argv, message, capsys):
    assert cli.main(["reproduce", *argv, "--dry-run"]) == 2
    err = capsys.readouterr().err
    assert message in err and err.count("\n") == 1


def test_a_run_of_another_command_is_refused(tmp_path):
    p = plan("veronica-cartpole", "tiny", runs_root=tmp_path, reports_root=tmp_path)
    step = p.steps[0]
    step.record.parent.mkdir(parents=True)
    step.record.write_text(json.dumps({"identity": ["train", "veronica", "--task", "kuka3-reach"]}))
    with pytest.raises(UsageError, match="was made by another command"):
        is_done(step)


def test_tiny_cartpole_end_to_end_then_rerun_skips(tmp_path, capsys):
    runs, reports = tmp_path / "runs", tmp_path / "reports"
    argv = [
        "reproduce",
        "veronica-cartpole",
        "--preset",
        "tiny",
        "--runs",
        str(runs),
        "--reports",
        str(reports),
    ]
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    assert out.count(": running") == 3 and out.count(": done in ") == 3
    report = reports / "veronica-cartpole" / "tiny" / "report.md"
    text = report.read_text()
    assert "Command: `smoothpolicy reproduce veronica-cartpole --preset tiny`" in text
    assert "CPUs" in text and "| Undisturbed |" in text and "## Steps" in text
    assert (report.parent / "seed0" / "torque_profiles.png").is_file()
    assert "](seed0/torque_profiles.png)" in text

    p = plan("veronica-cartpole", "tiny", runs_root=runs, reports_root=reports)
    assert all(is_done(s) for s in p.steps)
    assert [s.kind for s in p.steps] == ["train", "evaluate", "report"]
    for s in p.steps:  # each ran as its call in the child process: the call file beside its log, as recorded
        sent = json.loads(step_file(s.log).read_text())
        assert call_from_json(sent["call"]) == s.call
        assert sent["argv"] == list(s.argv) == json.loads(s.record.read_text())["argv"]
    # the config.json the real training wrote is the config its command builds: not stale
    checked = check_commands(p, cli.build_parser())
    assert checked.configs and not any(stale_changes(checked, s) for s in p.steps)
    watched = [s.record for s in p.steps] + [s.path / "policy.pt" for s in p.steps if s.kind == "train"]
    watched += [f for s in p.steps if s.kind == "evaluate" for f in s.done_files]
    before = {f: f.stat().st_mtime_ns for f in watched}

    assert cli.main(argv) == 0  # rerun: every step is skipped, nothing is rewritten
    out = capsys.readouterr().out
    assert out.count("done already, skipped") == 3 and ": running" not in out
    assert {f: f.stat().st_mtime_ns for f in watched} == before

    # An interrupted training (no record, no final evaluation, a checkpoint) resumes; what reads it reruns.
    # (The planning and shared-run tests above cover skipping the untouched steps of several runs.)
    sar = next(s for s in p.steps if s.name == "train cartpole-sar-seed0")
    sar.record.unlink()
    (sar.path / "eval-model.json").unlink()
    assert cli.main(argv) == 0
    out = capsys.readouterr().out
    assert "train cartpole-sar-seed0: running (resuming)" in out
    assert "evaluate cartpole-sar-seed0: running" in out and "compare seed0: running" in out
    assert "--resume" in sar.log.read_text()
    assert call_from_json(json.loads(step_file(sar.log).read_text())["call"]).resume  # the child resumed it


def _write(path: Path, obj) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text(json.dumps(obj))


def _eval(errors, costs):
    n = len(errors)
    episodes = {
        "task_error": errors,
        "cost": costs,
        "stable": [False] * n,
        "failed": [e is None for e in errors],
    }
    return {
        "split": "test",
        "episodes": {**episodes, "x0": [[float(i)] for i in range(n)], "goal": [[0.0]] * n},
    }


def test_report_tables_render_from_result_files(tmp_path):
    """The tables of the experiments the tiny run does not reach, from hand-written result files."""
    from smoothpolicy.reproduce.summary import render_table

    root = dict(runs_root=tmp_path / "runs", reports_root=tmp_path / "reports")
    t2 = plan("veronica-table2", "quick", seeds=(0, 1), **root)
    for step in (s for s in t2.steps if s.kind == "train"):
        _write(step.path / "eval-none.json", _eval([0.1, 0.2, None], [1.0, 2.0, None]))
    median = render_table(t2.spec.tables[0], t2)
    ours = next(ln for ln in median.splitlines() if ln.startswith("| ours (SAR)"))
    assert [c.split(" [")[0] for c in ours.split(" | ")[1:]] == [
        "1.50e-1"
    ] * 3  # pooled over both seeds' episodes
    assert "| paper (SAR) | 6.39e-2 | 1.23e-1 | 1.32e-1 |" in median and "pooled over 2 seeds" in median
    table = render_table(t2.spec.tables[1], t2)
    assert (
        "| Undisturbed | 1.50e-1 ± 5.00e-2 [1.00e-1, 2.00e-1] (2 diverged) |" in table
        and "| Sensor error (ζ = 0.01) | – |" in table
    )

    t1 = plan("veronica-table1", "quick", **root)
    text = render_table(t1.spec.tables[0], t1)
    assert "paper VERONICA-SAR" in text and "6.39e-2 ± 2.70e-2" in text and "2.14e-1 ± 8.26e-2" in text

    pp = plan("veronica-pickplace", "quick", **root)
    run = pp.run_path(pp.spec.runs[0].name, 0)
    _write(
        run / "eval-model.json",
        {"modes": {"free": {"task_error": [0.1, 0.3]}, "holding": {"task_error": [0.2]}}},
    )
    _write(run / "eval-holding-none.json", _eval([0.5, 0.7], [1.0, 1.0]))
    modes = render_table(pp.spec.tables[0], pp)
    assert "| holding | 2.00e-1 / 2.00e-1 ± 0 | 6.00e-1 ± 1.00e-1 | not evaluated" in modes
    assert "| free | 2.00e-1 / 2.00e-1 ± 1.00e-1 | not evaluated" in modes

    hop = plan("veronica-hopper", "quick", **root)
    base_cost = np.array([4.0, 1.0, 3.0, 2.0, np.inf])  # one diverged replay
    cache = tmp_path / "runs" / ".to-baseline"
    cache.mkdir(parents=True, exist_ok=True)
    np.savez(cache / "to-baseline-hopper-hop-test-seed0-n5.npz", cost=base_cost)
    _write(hop.run_path("hopper-sar", 0) / "eval-none.json", _eval([0.1] * 4, [1.0, 2.0, 3.0, 5.0]))
    text = render_table(hop.spec.tables[0], hop)
    want = [1.2, 2.0, 3.0, 4.0]  # linear interpolation over the sorted costs 1, 2, 3, 4, inf by hand
    row = next(ln for ln in text.splitlines() if ln.startswith("| TO baseline"))
    assert row.split(" | ")[1:5] == [sci(v) for v in want] and "| – | –" in row  # 95th reaches the inf
    sar_row = next(ln for ln in text.splitlines() if ln.startswith("| SAR"))
    assert sar_row.split(" | ")[3] == sci(2.5) and sar_row.endswith("| 4/4 |")
    assert "| none | – | – | – | – | – | – |" in text  # not evaluated yet

    sp = plan("spacil-table1", "quick", **root)
    _write(sp.run_path("hopper-expert", None) / "eval-perturb.json",
           {"rows": [{"noise_std": 0.0, "return_mean": 3000.0, "return_std": 5.0, "J": 3.0}]})  # fmt: skip
    _write(
        sp.run_path("hopper-gail", 0) / "eval-final.json",
        {"return_mean": 2500.0, "return_std": 40.0, "J": 1.5},
    )
    text = render_table(sp.spec.tables[0], sp)
    assert "| Hopper | Expert | 3000.00 ± 5.00 | 3562.04 ± 26.61 | 3 | 12.34 ± 0.089 |" in text
    assert "| Hopper | GAIL | 2500.00 ± 40.00 | – | 1.5 | – |" in text
    assert "| Reacher | SPaCIL | – | -4.18 ± 1.79 (Table 4) | – | 2.69e-5 ± 2.02e-5 |" in text

    pt = plan("spacil-perturb", "quick", **root)
    _write(pt.run_path("hopper-spacil", 0) / "eval-perturb.json",
           {"rows": [{"noise_std": 0.0, "return_mean": 1000.0, "return_std": 1.0, "J": 2.0},
                     {"noise_std": 0.1, "return_mean": 3.0, "return_std": 0.5, "J": 0.9}]})  # fmt: skip
    text = render_table(pt.spec.tables[0], pt)
    assert "| 0.1 | 3.00 ± 0.50 | 79.73±73.48 | 0.9 | 18.24±3.01 |" in text
    assert "| 0.09 | – | 4.69±0.033 | – | 18.34±0.0162 |" in text


def test_report_only_writes_the_page_from_what_is_there_and_runs_nothing(tmp_path, capsys):
    """`--report-only`: the page from the result files present (a step run by hand into its folder counts),
    the other cells '–', no run folder created or changed; with --dry-run it is refused before any work."""
    runs, reports = tmp_path / "runs", tmp_path / "reports"
    t2 = plan("veronica-table2", "quick", seeds=(0,), runs_root=runs, reports_root=reports)
    sar3 = next(s for s in t2.steps if s.kind == "train")
    _write(sar3.path / "eval-none.json", _eval([0.1, 0.2], [1.0, 2.0]))
    before = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*"))
    argv = ["reproduce", "veronica-table2", "--seeds", "0", "--runs", str(runs), "--reports", str(reports)]
    assert cli.main([*argv, "--report-only"]) == 0
    out = capsys.readouterr().out
    page = (reports / "veronica-table2" / "quick" / "report.md").read_text()
    assert f"0 of {len(t2.steps)} steps have their outputs" in out  # eval-none alone is not a step's outputs
    assert "1.50e-1" in page and "| – |" in page and "--report-only" in page
    after = sorted(p.relative_to(tmp_path) for p in tmp_path.rglob("*") if not p.is_relative_to(reports))
    assert after == before  # nothing ran, nothing was written under runs/
    assert cli.main([*argv, "--report-only", "--dry-run"]) == 2
    assert "give one of them" in capsys.readouterr().err
