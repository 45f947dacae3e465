"""``experiments/spacil/perturb_seeds.py`` summarizes perturb-check files of run folders that ``reproduce`` did
not train. Its tables must equal those ``reproduce spacil-perturb`` wrote from the same files (the committed
five-seed page, made by another code path, ``reproduce/summary.py``), and missing input is refused with exit 2
before anything is written."""

from __future__ import annotations

import shutil
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "experiments" / "spacil"))
from perturb_seeds import main  # noqa: E402

PAGE = ROOT / "docs" / "reproduce" / "spacil-perturb-quick-5seeds"
SEEDS = (5, 6, 7, 8, 9)


def _runs(tmp_path: Path, seeds=SEEDS) -> list[Path]:
    runs = []
    for s in seeds:
        run = tmp_path / f"hopper-spacil-seed{s}"
        run.mkdir()
        shutil.copy(
            PAGE / "evals" / f"hopper-spacil-seed{s}-perturb-clean.json", run / "eval-perturb-clean.json"
        )
        shutil.copy(
            PAGE / "evals" / f"hopper-spacil-seed{s}-perturb-relative-clean.json",
            run / "eval-perturb-relative-clean.json",
        )
        runs.append(run)
    return runs


def _tables(text: str, is_heading) -> list[list[str]]:
    """The data rows of each table that follows a line ``is_heading`` accepts, in page order."""
    tables, inside = [], False
    for line in text.splitlines():
        if is_heading(line):
            inside = True
            tables.append([])
        elif inside and line.startswith("| ") and not line.startswith("| noise"):
            tables[-1].append(line)
        elif inside and not line.strip() and tables[-1]:
            inside = False
    return tables


def test_the_tables_equal_those_reproduce_wrote_from_the_same_files(tmp_path):
    out = tmp_path / "out"
    assert main([*map(str, _runs(tmp_path)), "--out", str(out)]) == 0
    ours = _tables((out / "report.md").read_text(), lambda line: line.startswith(("**N(0", "**Noise std")))
    committed = _tables(
        (PAGE / "report.md").read_text(),
        lambda line: line.startswith("**Hopper** (SPaCIL runs,") and "--j-states clean" in line,
    )
    assert len(committed) == 2 and len(ours) == 2
    assert ours == committed
    assert sorted(p.name for p in (out / "evals").iterdir()) == sorted(
        f"hopper-spacil-seed{s}-perturb{x}-clean.json" for s in SEEDS for x in ("", "-relative")
    )


def test_reproduces_row_writer_with_its_own_cells_gives_the_committed_rows():
    """The row both writers share (``perturb_seeds_row``, all five planned seeds present) gives the committed
    page's rows, which ``reproduce`` wrote before the row was shared."""
    import json

    from smoothpolicy.evaluation import perturbation_over_seeds
    from smoothpolicy.reproduce import summary as reproduce_summary

    committed = _tables(
        (PAGE / "report.md").read_text(),
        lambda line: line.startswith("**Hopper** (SPaCIL runs,") and "--j-states clean" in line,
    )
    for rows, suffix in zip(committed, ("", "-relative"), strict=True):
        records = {
            s: json.loads((PAGE / "evals" / f"hopper-spacil-seed{s}-perturb{suffix}-clean.json").read_text())
            for s in SEEDS
        }
        levels = perturbation_over_seeds(records)["levels"]
        assert [reproduce_summary.perturb_seeds_row(lv, len(SEEDS)) for lv in levels] == rows


def test_a_run_without_the_relative_file_is_refused_before_anything_is_written(tmp_path, capsys):
    runs = _runs(tmp_path, seeds=(5, 6))
    (runs[1] / "eval-perturb-relative-clean.json").unlink()
    out = tmp_path / "out"
    with pytest.raises(SystemExit) as e:
        main([*map(str, runs), "--out", str(out)])
    assert e.value.code == 2
    assert "hopper-spacil-seed6" in capsys.readouterr().err
    assert not out.exists()
