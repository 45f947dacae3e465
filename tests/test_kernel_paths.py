"""The comparison behind ``experiments/spacil/kernel_paths.py`` (issue 17, cross-machine reproducibility) on
hand-made run folders: equal policies are called equal, a changed weight is found with its exact size, and
the first iteration whose logged loss differs is the one that was changed."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest
import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments" / "spacil"))
from kernel_paths import compare


def _run(root: Path, name: str, weight: torch.Tensor, losses: list[float]) -> Path:
    run = root / name
    run.mkdir()
    torch.save({"state_dict": {"net": {"w": weight, "steps": torch.tensor(3)}}}, run / "policy-last.pt")
    lines = [json.dumps({"iteration": i + 1, "disc_loss": x, "kl": 0.01}) for i, x in enumerate(losses)]
    (run / "metrics.jsonl").write_text("\n".join(lines) + "\n")
    return run


def test_equal_runs_are_equal_and_a_changed_weight_is_found_with_its_size(tmp_path):
    w = torch.arange(6, dtype=torch.float32).reshape(2, 3)
    ref = _run(tmp_path, "ref", w, [1.0, 0.9, 0.8])
    same = _run(tmp_path, "same", w.clone(), [1.0, 0.9, 0.8])
    assert compare(ref, same) == {
        "weights_equal": True,
        "max_abs_weight_difference": 0.0,
        "first_differing_iteration": None,
    }
    w2 = w.clone()
    w2[1, 2] += 0.25
    other = _run(tmp_path, "other", w2, [1.0, 0.9000001, 0.8])
    got = compare(ref, other)
    assert not got["weights_equal"]
    assert got["max_abs_weight_difference"] == pytest.approx(0.25)
    assert got["first_differing_iteration"] == 2


def test_policies_with_other_tensors_are_refused(tmp_path):
    ref = _run(tmp_path, "ref", torch.zeros(2), [1.0])
    run = tmp_path / "odd"
    run.mkdir()
    torch.save({"state_dict": {"net": {"v": torch.zeros(2)}}}, run / "policy-last.pt")
    (run / "metrics.jsonl").write_text(json.dumps({"iteration": 1, "disc_loss": 1.0}) + "\n")
    with pytest.raises(SystemExit, match="tensors"):
        compare(ref, run)
