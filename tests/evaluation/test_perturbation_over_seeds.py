"""perturbation_over_seeds: SPaCIL Table 4 over training seeds, J at each noise level against J at noise 0
paired by seed (issue 17 item 6)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from smoothpolicy.evaluation import paired_ratio, perturbation_over_seeds


def _record(j: dict[float, float], ret: dict[float, float], *, scale="relative", states="clean") -> dict:
    rows = [
        {"noise_std": lvl, "J": j[lvl], "J_raw": 10 * j[lvl], "return_mean": ret[lvl], "j_state_set": states}
        for lvl in sorted(j, reverse=True)  # out of order on purpose: the summary sorts the levels
    ]
    return {"noise_scale": scale, "rows": rows}


J0 = [1.0, 1.2, 0.8]
J1 = [1.5, 1.9, 1.1]  # higher than J0 on every seed
J2 = [0.9, 1.3, 0.85]  # higher on two seeds, lower on one
RECORDS = {
    s: _record({0.0: J0[i], 0.1: J1[i], 0.3: J2[i]}, {0.0: 900.0 + i, 0.1: 500.0 + i, 0.3: 100.0 + i})
    for i, s in enumerate((5, 6, 7))
}


def test_levels_are_sorted_and_each_holds_the_seeds_mean():
    out = perturbation_over_seeds(RECORDS, resamples=10_000, seed=0)
    assert out["seeds"] == [5, 6, 7] and out["noise_scale"] == "relative" and out["j_state_sets"] == ["clean"]
    assert [lv["noise_std"] for lv in out["levels"]] == [0.0, 0.1, 0.3]
    lv1 = out["levels"][1]
    assert lv1["J"]["values"] == J1 and lv1["J"]["mean"] == pytest.approx(np.mean(J1))
    assert lv1["J_raw"]["mean"] == pytest.approx(10 * np.mean(J1))
    assert lv1["return"]["mean"] == pytest.approx(501.0)
    assert out["levels"][0]["J_ratio"] is None  # noise 0 against itself: no ratio


def test_the_ratio_to_noise_zero_is_paired_by_seed(exact_interval):
    out = perturbation_over_seeds(RECORDS, resamples=20_000, seed=3)
    r1, r2 = out["levels"][1]["J_ratio"], out["levels"][2]["J_ratio"]
    assert r1["ratio"] == pytest.approx(np.mean(J1) / np.mean(J0)) and r1["seeds"] == [5, 6, 7]
    assert r1["ci95"] == pytest.approx(paired_ratio(J1, J0, resamples=20_000, seed=3)["ci95"])
    # the exact paired bootstrap: every one of the 27 resamples of 3 seeds, one index set for both arrays
    draws = [
        np.mean([J1[k] for k in ix]) / np.mean([J0[k] for k in ix])
        for ix in itertools.product(range(3), repeat=3)
    ]
    lo, hi = exact_interval(draws)
    assert r1["ci95"] == pytest.approx([lo, hi], abs=1e-9)
    assert r1["rises"] is True  # every resample's ratio > 1: J rises with the noise
    assert r2["rises"] is None  # J2 / J0 straddles 1: no significant change


def test_a_ratio_below_one_says_j_falls():
    falling = {
        s: _record({0.0: 2.0 + i, 0.5: 1.0 + 0.1 * i}, {0.0: 1.0, 0.5: 1.0}) for i, s in enumerate(range(4))
    }
    r = perturbation_over_seeds(falling, resamples=10_000, seed=0)["levels"][1]["J_ratio"]
    assert r["rises"] is False and r["ci95"][1] < 1.0


def test_no_ratio_without_a_level_zero_or_with_one_seed():
    no_zero = {s: _record({0.1: 1.0 + s, 0.3: 2.0 + s}, {0.1: 1.0, 0.3: 1.0}) for s in (0, 1)}
    assert all(lv["J_ratio"] is None for lv in perturbation_over_seeds(no_zero, resamples=10_000)["levels"])
    one = perturbation_over_seeds({5: RECORDS[5]}, resamples=10_000)
    assert one["levels"][1]["J_ratio"] is None and one["levels"][1]["J"]["ci95"] is None


def test_records_of_two_noise_scales_are_refused():
    mixed = {0: RECORDS[5], 1: _record({0.0: 1.0, 0.1: 1.0}, {0.0: 1.0, 0.1: 1.0}, scale="absolute")}
    with pytest.raises(ValueError, match="different noise scales"):
        perturbation_over_seeds(mixed)
