"""VERONICA presets are named, frozen config instances (issue 14 item 2), not dicts merged into a default:
every task × preset resolves field for field to what the dict-merge presets gave (``oracles/veronica_presets.json``,
written once from that code before the change; since then one deliberate change: ``quick/kuka7-reach`` took the
val-chosen issue-13 levers, docs/TUNING.md "kuka7 precision"), and the tables cannot be changed behind a caller's
back."""

from __future__ import annotations

import dataclasses
import json
from pathlib import Path

import pytest

from smoothpolicy.algorithms.veronica import PAPER, PRESETS, QUICK, VeronicaConfig, preset
from smoothpolicy.runio import UsageError
from smoothpolicy.tasks import TASKS

ORACLE = json.loads((Path(__file__).parent / "oracles" / "veronica_presets.json").read_text())


@pytest.mark.parametrize("key", sorted(ORACLE))
def test_every_task_and_preset_resolves_as_before(key):
    name, task = key.split("/")
    want = ORACLE[key]
    if "error" in want:
        with pytest.raises(UsageError) as err:
            preset(task, name)
        assert str(err.value) == want["error"]
        return
    cfg = preset(task, name)
    got = json.loads(json.dumps(cfg.to_json()))
    assert sorted(got) == sorted(want)  # the same fields, none added or lost
    assert {k: v for k, v in got.items() if v != want[k]} == {}
    assert {type(v) for v in got.values()} <= {str, int, float, bool, list, type(None)}
    assert all(type(got[k]) is type(want[k]) for k in want)  # 1e-3 stays a float, 300 an int


def test_the_oracle_covers_every_registered_task_and_preset():
    assert set(ORACLE) == {f"{n}/{t}" for n in PRESETS for t in TASKS}


def test_presets_are_frozen_instances_and_overrides_make_new_ones():
    for table in (QUICK, PAPER):
        assert all(isinstance(c, VeronicaConfig) and c.task == t for t, c in table.items())
        with pytest.raises(TypeError):
            table["kuka3-reach"] = VeronicaConfig()  # type: ignore[index]
    with pytest.raises(dataclasses.FrozenInstanceError):
        QUICK["kuka3-reach"].alpha = 1.0  # type: ignore[misc]
    sar = preset("kuka3-reach", "quick", reg="sar", seed=3)
    assert (sar.reg, sar.seed, sar.action_scale) == ("sar", 3, "limits")
    assert QUICK["kuka3-reach"].seed == 0 and sar is not QUICK["kuka3-reach"]
    assert dataclasses.replace(sar, reg=QUICK["kuka3-reach"].reg, seed=0) == QUICK["kuka3-reach"]
    with pytest.raises(UsageError, match="epochs must be an integer >= 0"):
        preset("kuka3-reach", "paper", epochs=-1)  # an override is validated like any config
    with pytest.raises(UsageError, match="preset must be one of quick, paper"):
        preset("kuka3-reach", "medium")
