"""TRPO and GAIL/SPaCIL presets are named, frozen config instances (issue 14 item 2), not dicts merged into a
default: every environment × preset resolves field for field, types included, to what the dict-merge presets
gave (``oracles/imitation_presets.json``, written by ``oracles/make_imitation_presets.py`` from main at
afa586b, before the change; fields added since are edited in at their default, the behaviour before them:
``eval_resets``, the warm start's ``bc_epochs`` (0), ``bc_lr``, ``bc_batch``; values a registered choice of docs/TUNING.md changed since are edited to the new value: the
quick Reacher rows' iterations and selection, the quick Hopper rows' iterations), and the tables cannot be
changed behind a caller's back."""

from __future__ import annotations

import dataclasses
import json
import sys
from pathlib import Path

import pytest

from smoothpolicy.algorithms import gail, trpo
from smoothpolicy.runio import UsageError

ORACLES = Path(__file__).parent / "oracles"
ORACLE = json.loads((ORACLES / "imitation_presets.json").read_text())
sys.path.insert(0, str(ORACLES))
from make_imitation_presets import ENVS, PRESETS, resolved  # noqa: E402


@pytest.fixture(scope="module")
def now() -> dict[str, dict]:
    return resolved()


@pytest.mark.parametrize("key", sorted(ORACLE))
def test_every_environment_and_preset_resolves_as_before(key, now):
    got, want = now[key], ORACLE[key]
    assert sorted(got) == sorted(want)  # the same fields (nested ones as trpo.x), none added or lost
    assert {k: v for k, v in got.items() if v != want[k]} == {}  # [type name, value]: 1e-3 stays a float


def test_the_oracle_covers_every_preset_environment_and_algorithm():
    assert len(ORACLE) == 114
    for preset in PRESETS:
        for env in ENVS:
            assert {f"trpo/{preset}/{env}", f"gail/{preset}/{env}", f"spacil/{preset}/{env}"} <= set(ORACLE)
    assert PRESETS == gail.PRESETS and trpo.TRPO_PRESETS.names == (*PRESETS, "zoo")  # zoo: the expert's only


def test_the_leaves_record_types():
    row = ORACLE["spacil/quick/Hopper-v5"]
    assert row["lambda1"] == ["float", 3000.0] and row["trpo.iterations"] == ["int", 200]
    assert row["trpo.policy_hidden"] == ["tuple", [400, 300]] and row["trpo.normalize_obs"] == ["bool", True]


def test_presets_are_frozen_instances_and_overrides_make_new_ones():
    for table, cls in ((trpo.TRPO_QUICK, trpo.TRPOConfig), (trpo.TRPO_PAPER, trpo.TRPOConfig),
                       (gail.QUICK, gail.GAILConfig), (gail.PAPER, gail.GAILConfig)):  # fmt: skip
        assert set(table) == {*gail.TABLE3, trpo.OTHER_ENVS}
        assert all(type(c) is cls for c in table.values())
        with pytest.raises(TypeError):
            table["Hopper"] = cls()  # type: ignore[index]
    with pytest.raises(dataclasses.FrozenInstanceError):
        trpo.TRPO_QUICK["Hopper"].iterations = 1  # type: ignore[misc]
    assert gail.PAPER["Walker2d"].trpo is trpo.TRPO_PAPER["Walker2d"]  # the generator is TRPO's row
    cfg = trpo.trpo_preset("paper", "Hopper-v4", seed=3)
    assert cfg == dataclasses.replace(trpo.TRPO_PAPER["Hopper"], env_id="Hopper-v4", seed=3)
    assert trpo.TRPO_PAPER["Hopper"].seed == 0  # the table's row is untouched
    assert trpo.env_family("Hopper-v4") == "Hopper" and trpo.env_family("Swimmer-v5") == trpo.OTHER_ENVS
    g = gail.gail_preset("quick", "Reacher-v5", smooth=False, seed=2, demos="d.npz", reg_batch=64)
    assert (g.lambda1, g.lambda2, g.trpo.seed, g.demos, g.reg_batch, g.algorithm) == (
        0.0,
        0.0,
        2,
        "d.npz",
        64,
        "gail",
    )
    assert dataclasses.replace(g, lambda1=0.01, lambda2=0.001, trpo=gail.QUICK["Reacher"].trpo, demos="",
                               reg_batch=0) == gail.QUICK["Reacher"]  # fmt: skip
    with pytest.raises(UsageError, match="max_kl must be > 0"):
        trpo.trpo_preset("quick", "Hopper-v5", max_kl=0.0)  # an override is validated like any config
    with pytest.raises(UsageError, match="lambda1 must be a finite number >= 0"):
        gail.gail_preset("paper", "Hopper-v5", smooth=True, lambda1=-1.0)
