"""GAIL's records taken from an earlier summary by ``experiments/spacil/common_states_j.py --gail-from``: the
environment's per-seed records when the states' sha256 matches, a clear refusal when it does not or the
environment is missing."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments" / "spacil"))
from common_states_j import _gail_from

REC = {"return_mean": 3361.5, "J": 1.48, "J_raw": 9.12}


def _summary(tmp_path: Path) -> Path:
    f = tmp_path / "summary.json"
    entry = {"env": "hopper", "states_sha256": "ab" * 32, "per_seed": {"gail": {"5": REC}, "spacil": {}}}
    f.write_text(
        json.dumps([{"env": "reacher", "states_sha256": "cd" * 32, "per_seed": {"gail": {}}}, entry])
    )
    return f


def test_the_environments_gail_records_come_back_keyed_by_integer_seed(tmp_path):
    assert _gail_from(_summary(tmp_path), "hopper", "ab" * 32) == {5: REC}


def test_other_states_or_a_missing_environment_are_refused(tmp_path):
    f = _summary(tmp_path)
    with pytest.raises(SystemExit, match="other states"):
        _gail_from(f, "hopper", "ef" * 32)
    with pytest.raises(SystemExit, match="no 'walker2d' entry"):
        _gail_from(f, "walker2d", "ab" * 32)
