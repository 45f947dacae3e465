"""`reproduce --dry-run` plans the same commands as before (issue 14 item 7): every step of every experiment ×
preset (default seeds, seeds 0,1, --split val, --backend ray) — kind, argv, identity, folders, done files,
records, dependencies — equals the frozen plan in ``oracles/reproduce_plans.json.gz``, written by
``oracles/make_reproduce_plans.py`` from main at 01aa180 (the same but for the perturb-check steps of
``--split val``, which now get ``--split val`` and ``eval-val-perturb.json``: issue 14, test_reproduce_split), regenerated once
since for one intended change: the smoothness-zoo's SB3 runs gained a spectral-norm row and are resumable
(issue 16), once more for `spacil-perturb`'s added `perturb-check --noise-scale relative` steps (issue 17
item 6; every step of before unchanged, in the same order), and once for `veronica-ppo`'s PPO steps becoming
resumable (`train ppo --resume`: `resumable` False -> True on those 10 steps, every other field of every step
unchanged), and once for `spacil-perturb`'s added `perturb-check --j-states clean` steps of both noise scales
from noise 0 (issue 17 item 6; appended: every step of before unchanged, in the same order), and once for the
smoothness-zoo's PPO runs taking rl-baselines3-zoo's Pendulum-v1 row (issue 16: argv and identity of those 132
steps, in every preset and variant, gain ``--learning-rate 0.001 --n-steps 1024 --n-envs 4 --gamma 0.9 --use-sde
true --sde-sample-freq 4``; every other field of every step unchanged), and once for the added experiment
`spacil-ant` (issue 17 item 3: its four quick variants appended; every plan of before compared equal first), and
once for the added experiment `spacil-halfcheetah` (issue 17 items 3 and 4: the same, its four quick variants),
and once for the added experiment `spacil-walker2d` (issue 17 item 4: the same)."""

from __future__ import annotations

import gzip
import json
from pathlib import Path

import pytest

ORACLE_FILE = Path(__file__).parent / "oracles" / "reproduce_plans.json.gz"
VARIANTS = {
    "default": {},
    "val": {"split": "val"},
    "seeds01": {"seeds": (0, 1)},
    "ray": {"backend": "ray", "address": "auto"},
}


def rows(p) -> list[dict]:
    """What the oracle holds of each step of plan ``p``."""
    return [
        {"kind": s.kind, "name": s.name, "argv": list(s.argv), "identity": list(s.identity), "path": str(s.path),
         "done_files": [str(f) for f in s.done_files], "record": str(s.record), "log": str(s.log),
         "resumable": s.resumable, "home": s.home, "after": [str(a) for a in s.after]}
        for s in p.steps
    ]  # fmt: skip


def all_plans() -> dict[str, list[dict]]:
    from smoothpolicy.reproduce import EXPERIMENTS, plan

    return {
        f"{name}/{preset}/{var}": rows(plan(name, preset, **kw))
        for name, exp in EXPERIMENTS.items()
        for preset in exp.preset_names
        for var, kw in VARIANTS.items()
    }


ORACLE = json.loads(gzip.decompress(ORACLE_FILE.read_bytes())) if ORACLE_FILE.exists() else {}


def test_the_oracle_covers_every_experiment_preset_and_variant():
    from smoothpolicy.reproduce import EXPERIMENTS

    want = {f"{n}/{p}/{v}" for n, e in EXPERIMENTS.items() for p in e.preset_names for v in VARIANTS}
    assert set(ORACLE) == want and sum(map(len, ORACLE.values())) > 1000


@pytest.mark.parametrize("key", sorted(ORACLE))
def test_every_plan_is_the_frozen_one(key):
    from smoothpolicy.reproduce import plan

    name, preset, variant = key.split("/")
    got, want = rows(plan(name, preset, **VARIANTS[variant])), ORACLE[key]
    assert len(got) == len(want)
    for g, w in zip(got, want, strict=True):
        assert g == w, w["name"]
