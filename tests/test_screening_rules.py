"""The registered screening rules of docs/TUNING.md (``experiments/spacil/screening.py``) on hand-made val
returns: "better" adopts a candidate only when it is higher on enough seeds and the pooled paired interval lies
wholly above 0; "not worse" keeps it unless the interval lies wholly below 0 or it is lower on too many seeds;
with fewer seeds than registered the current value stays under both."""

from __future__ import annotations

import sys
from pathlib import Path

import numpy as np
import pytest

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments" / "spacil"))
from screening import better, not_worse

SEEDS = (10, 11, 12, 13)


def _arms(shifts: list[float], n: int = 100) -> tuple[list[dict], list[np.ndarray], list[np.ndarray]]:
    """Per seed: old returns a reproducible spread, new = old + shift (so the paired difference is exact)."""
    rng = np.random.default_rng(0)
    rows, new, old = [], [], []
    for seed, d in zip(SEEDS, shifts, strict=False):
        b = rng.normal(100.0, 10.0, n)
        new.append(b + d)
        old.append(b)
        rows.append({"seed": seed, "difference": d})
    return rows, new, old


def test_better_adopts_only_with_enough_seeds_and_an_interval_above_zero():
    rows, new, old = _arms([1.0, 2.0, 3.0, 4.0])
    out = better(rows, new, old, seeds=SEEDS, min_higher=3, new="B", old="A", label="B − A")
    assert out["choice"] == "B" and out["higher_on"] == 4
    assert out["pooled_difference"] == pytest.approx(2.5)  # the mean of the four exact shifts
    lo, hi = out["pooled_ci95"]
    assert 1.0 < lo < 2.5 < hi < 4.0  # a percentile interval of the pooled episode differences
    assert out["why"].startswith("B higher on 4 of 4 seeds (rule: >= 3 of 4); pooled B − A +2.50")


def test_better_needs_the_seed_count_even_when_the_interval_is_above_zero():
    rows, new, old = _arms([50.0, 40.0, -1.0, -2.0])  # the Hopper disc_lr pattern: two big gains, two losses
    out = better(rows, new, old, seeds=SEEDS, min_higher=3, new="B", old="A", label="B − A")
    assert out["pooled_ci95"][0] > 0 and out["higher_on"] == 2
    assert out["choice"] == "A"


def test_better_needs_the_interval_even_when_every_seed_is_higher():
    rows, new, old = _arms([0.0, 0.0, 0.0, 0.0])
    rows = [dict(r, difference=1e-9) for r in rows]  # "higher" on each seed by a hair, no pooled gain
    out = better(rows, new, old, seeds=SEEDS, min_higher=3, new="B", old="A", label="B − A")
    assert out["pooled_ci95"][0] <= 0 <= out["pooled_ci95"][1]
    assert out["choice"] == "A"


def test_fewer_seeds_than_registered_keep_the_current_value():
    rows, new, old = _arms([5.0, 5.0, 5.0])
    assert better(rows, new, old, seeds=SEEDS, min_higher=3, new="B", old="A", label="B − A")["choice"] == "A"
    kept = not_worse(rows, new, old, seeds=SEEDS, max_lower=3, new="B", old="A", label="B − A")
    assert kept["choice"] == "A" and "not the registered" in kept["why"]


def test_not_worse_keeps_a_candidate_unless_it_is_significantly_lower_or_lower_on_too_many_seeds():
    rows, new, old = _arms([0.5, -0.5, 0.3, -0.2])
    assert (
        not_worse(rows, new, old, seeds=SEEDS, max_lower=3, new="B", old="A", label="B − A")["choice"] == "B"
    )
    rows, new, old = _arms([-3.0, -4.0, -2.0, 1.0])  # wholly below 0
    assert (
        not_worse(rows, new, old, seeds=SEEDS, max_lower=4, new="B", old="A", label="B − A")["choice"] == "A"
    )
    rows, new, old = _arms([3.0, -0.01, -0.01, -0.01])  # pooled above 0, but lower on 3 seeds
    out = not_worse(rows, new, old, seeds=SEEDS, max_lower=3, new="B", old="A", label="B − A")
    assert out["pooled_ci95"][0] > 0 and out["lower_on"] == 3 and out["choice"] == "A"
