"""``benchmarks/trpo_parity.py``'s learning curves measure the training without changing it: evaluating at more
budget points, or training to a larger budget, leaves every shared point of the curve equal (its docstring's
"the training's random streams are not touched"), for our loop and for sb3-contrib's. Otherwise curves from
runs with another ``--every`` or ``--steps`` (the 250k and 1M settings) would not be the same training."""

from __future__ import annotations

import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "benchmarks"))
import trpo_parity as tp  # noqa: E402

ENV, BATCH = "Pendulum-v1", 1000


def _curve(tmp_path: Path, arm: str, steps: int, every: int) -> dict[int, list[float]]:
    setting = tp.Setting(ENV, steps, (0,), (arm,), every, 1, batch_size=BATCH)
    out = tmp_path / f"{arm}-{steps}-{every}"
    run = tp.run_sb3 if arm == "sb3" else tp.run_ours
    return {c["point"]: c["returns"] for c in run(setting, arm, 0, out)["curve"]}


@pytest.mark.parametrize("arm", ["ours", "ours-sb3", "sb3"])
def test_evaluation_points_and_budget_leave_the_training_unchanged(tmp_path, arm):
    dense = _curve(tmp_path, arm, 3 * BATCH, BATCH)
    assert sorted(dense) == [BATCH, 2 * BATCH, 3 * BATCH]
    # the policy changes over the run, so equal points below are the same training, not a constant
    assert dense[BATCH] != dense[3 * BATCH]
    sparse = _curve(tmp_path, arm, 3 * BATCH, 3 * BATCH)
    assert sparse == {3 * BATCH: dense[3 * BATCH]}
    shorter = _curve(tmp_path, arm, 2 * BATCH, BATCH)
    assert shorter == {p: dense[p] for p in (BATCH, 2 * BATCH)}
