"""`reproduce --split val`: every evaluation step follows the split — `evaluate` and `perturb-check` (SPaCIL)
alike get `--split val` and own that split's file; the report reads that split's files only. While
perturb-check still writes one file for every split, a val run of its steps is refused (it would overwrite
the test result)."""

from __future__ import annotations

import json

import pytest

from smoothpolicy import cli
from smoothpolicy.reproduce import check_commands, plan

EVAL_COMMANDS = ("evaluate", "perturb-check")


@pytest.mark.parametrize("name", ["spacil-table1", "spacil-perturb", "veronica-table1"])
def test_every_evaluation_step_follows_the_split(name, tmp_path):
    roots = dict(runs_root=tmp_path / "r", reports_root=tmp_path / "p")
    test, val = plan(name, "quick", **roots), plan(name, "quick", split="val", **roots)
    check_commands(val, cli.build_parser())  # the real parser takes --split on each of them
    pairs = [(a, b) for a, b in zip(test.steps, val.steps, strict=True) if a.argv[0] in EVAL_COMMANDS]
    assert pairs
    for a, b in pairs:
        assert "--split" not in a.argv  # test is the default of both commands
        i = b.argv.index("--split")
        assert b.argv[i + 1] == "val" and b.argv[:i] + b.argv[i + 2 :] == a.argv
        assert [f.name for f in b.done_files] == [
            f.name.replace("eval-", "eval-val-", 1) for f in a.done_files
        ]
        assert b.record != a.record  # the val step has its own record
    if name.startswith("spacil"):
        names = {f.name for _, b in pairs if b.argv[0] == "perturb-check" for f in b.done_files}
        relative = (
            {
                "eval-val-perturb-relative.json",
                "eval-val-perturb-clean.json",
                "eval-val-perturb-relative-clean.json",
            }
            if name == "spacil-perturb"
            else set()
        )
        assert names == {"eval-val-perturb.json", *relative}
    trains = [(a, b) for a, b in zip(test.steps, val.steps, strict=True) if a.kind == "train"]
    assert all(a.argv == b.argv for a, b in trains)  # training does not depend on the split


def test_the_report_reads_the_splits_perturb_file(tmp_path):
    from smoothpolicy.reproduce.summary import render_table

    roots = dict(runs_root=tmp_path / "r", reports_root=tmp_path / "p")
    test, val = (
        plan("spacil-perturb", "quick", **roots),
        plan("spacil-perturb", "quick", split="val", **roots),
    )
    run = test.run_path("hopper-spacil", 0)
    run.mkdir(parents=True)

    def rec(split, ret):
        return {"split": split, "rows": [{"noise_std": 0.0, "return_mean": ret, "return_std": 1.0, "J": 2.0}]}

    (run / "eval-perturb.json").write_text(json.dumps(rec("test", 111.0)))
    (run / "eval-val-perturb.json").write_text(json.dumps(rec("val", 222.0)))
    assert "111.00 ± 1.00" in render_table(test.spec.tables[0], test)
    text = render_table(val.spec.tables[0], val)
    assert "222.00 ± 1.00" in text and "111.00" not in text
    (run / "eval-val-perturb.json").write_text(json.dumps(rec("test", 333.0)))  # a file of the wrong split
    assert "333.00" not in render_table(val.spec.tables[0], val)


def test_a_val_page_never_shows_the_trainings_test_evaluation(tmp_path):
    """GAIL/SPaCIL rows read eval-final.json on the test page and eval-val-final.json (a training with
    final_eval_split=val) on the val page, each only if its ``split`` says so."""
    from smoothpolicy.reproduce.summary import render_table

    roots = dict(runs_root=tmp_path / "r", reports_root=tmp_path / "p")
    test, val = plan("spacil-table1", "quick", **roots), plan("spacil-table1", "quick", split="val", **roots)
    run = test.run_path("hopper-gail", 0)
    run.mkdir(parents=True)

    def rec(split, ret):
        return {"split": split, "return_mean": ret, "return_std": 1.0, "J": 2.0}

    (run / "eval-final.json").write_text(json.dumps(rec("test", 111.0)))
    assert "| Hopper | GAIL | 111.00 ± 1.00 |" in render_table(test.spec.tables[0], test)
    text = render_table(val.spec.tables[0], val)
    assert "111.00" not in text and "| Hopper | GAIL | – |" in text and "final_eval_split=val" in text
    (run / "eval-val-final.json").write_text(json.dumps(rec("val", 222.0)))
    assert "| Hopper | GAIL | 222.00 ± 1.00 |" in render_table(val.spec.tables[0], val)
    assert "222.00" not in render_table(test.spec.tables[0], test)
    (run / "eval-final.json").write_text(json.dumps(rec("val", 333.0)))  # a file of the wrong split
    assert "333.00" not in render_table(test.spec.tables[0], test)
    (run / "eval-final.json").write_text(json.dumps({"return_mean": 444.0, "return_std": 1.0, "J": 2.0}))
    assert "444.00" in render_table(test.spec.tables[0], test)  # older files without a split are test's


def test_the_relative_table_reads_the_relative_files_only(tmp_path):
    """spacil-perturb's second table: `perturb-check --noise-scale relative` files of the plan's split; the
    paper's table never shows a relative record, nor the relative table an absolute one."""
    from smoothpolicy.reproduce.summary import render_table

    roots = dict(runs_root=tmp_path / "r", reports_root=tmp_path / "p")
    test = plan("spacil-perturb", "quick", **roots)
    absolute, relative, *_clean = test.spec.tables
    assert (absolute.noise_scale, relative.noise_scale) == ("absolute", "relative")
    run = test.run_path("hopper-spacil", 0)
    run.mkdir(parents=True)

    def rec(scale, ret, level):
        rows = [{"noise_std": lvl, "return_mean": r, "return_std": 1.0, "J": 2.0, "J_raw": 3.0}
                for lvl, r in ((0.0, 100.0), (level, ret))]  # fmt: skip
        return {"split": "test", "noise_scale": scale, "rows": rows}

    assert "| – | – | – | – |" in render_table(relative, test)  # nothing run yet
    (run / "eval-perturb-relative.json").write_text(json.dumps(rec("relative", 55.0, 0.3)))
    text = render_table(relative, test)
    assert "| 0.3 | 55.00 ± 1.00 | 2 | 3 |" in text and "level × its RMS" in text
    assert "55.00" not in render_table(absolute, test)
    (run / "eval-perturb.json").write_text(json.dumps(rec("relative", 66.0, 0.1)))  # wrong scale
    assert "66.00" not in render_table(absolute, test)
    (run / "eval-perturb.json").write_text(json.dumps(rec("absolute", 77.0, 0.1)))
    assert "77.00" in render_table(absolute, test) and "77.00" not in render_table(relative, test)


def test_the_clean_tables_are_over_seeds_and_read_the_clean_files_only(tmp_path):
    """spacil-perturb's third and fourth tables (issue 17 item 6): `--j-states clean` files of each seed,
    per level the mean [interval over seeds] and J against J at noise 0 paired by seed."""
    from smoothpolicy.reproduce.summary import render_table

    roots = dict(runs_root=tmp_path / "r", reports_root=tmp_path / "p")
    test = plan("spacil-perturb", "quick", seeds=(5, 6, 7), **roots)
    _, relative, clean_abs, clean_rel = test.spec.tables
    assert (clean_abs.noise_scale, clean_abs.j_states) == ("absolute", "clean")
    assert (clean_rel.noise_scale, clean_rel.j_states) == ("relative", "clean")
    j0, j1 = (1.0, 1.2, 0.8), (1.5, 1.9, 1.1)  # J at 0.3 above J at 0 on every seed

    def rec(i, states="clean"):
        rows = [{"noise_std": lvl, "return_mean": r, "return_std": 1.0, "J": j, "J_raw": 10 * j, "j_state_set": states}
                for lvl, r, j in ((0.0, 900.0 + i, j0[i]), (0.3, 400.0 + i, j1[i]))]  # fmt: skip
        return {"split": "test", "noise_scale": "relative", "rows": rows}

    assert "| – | – | – | – | – | – | – |" in render_table(clean_rel, test)  # nothing run yet
    for i, seed in enumerate((5, 6, 7)):
        run = test.run_path("hopper-spacil", seed)
        run.mkdir(parents=True)
        (run / "eval-perturb-relative.json").write_text(json.dumps(rec(i, states="own")))
    assert "| 0.3 | 3 |" not in render_table(clean_rel, test)  # an own-states file is not the clean one
    for i, seed in enumerate((5, 6, 7)):
        run = test.run_path("hopper-spacil", seed)
        (run / "eval-perturb-relative-clean.json").write_text(json.dumps(rec(i)))
    text = render_table(clean_rel, test)
    ratio = sum(j1) / sum(j0)
    assert "| 0.3 | 3 | 401.0 [" in text and f"| {ratio:.3f} [" in text and "yes (interval above 1)" in text
    assert "| 0 | 3 | 901.0 [" in text and "level × its RMS" in text
    own = render_table(relative, test)  # the own-states table reads the own files, mean ± std over seeds
    assert "| 0.3 | 401.00 ± 0.82 |" in own and "401.0 [" not in own
    assert "401.0 [" not in render_table(clean_abs, test)  # the absolute clean table reads other files
    (test.run_path("hopper-spacil", 5) / "eval-perturb-relative-clean.json").write_text(
        json.dumps(rec(0, "own"))
    )
    assert "| 0.3 | 2 |" in render_table(clean_rel, test)  # a clean-named file of own states is not read
