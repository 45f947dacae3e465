"""GAIL vs SPaCIL over training seeds: the paired ratio of means against an enumerated bootstrap, and
``imitation_comparison`` on constructed per-seed records (sign, coverage, pairing by seed, the target)."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from smoothpolicy.evaluation import bootstrap_ci, imitation_comparison, normalized_score, paired_ratio

EXPERT, RANDOM = 3000.0, 20.0


def _records(returns, js, j_raws=None, seeds=None):
    """``{seed: final record}`` as ``eval-final.json`` holds them (``J_raw`` left out where ``None``)."""
    seeds = list(range(len(returns))) if seeds is None else seeds
    out = {}
    for i, s in enumerate(seeds):
        rec = {"return_mean": float(returns[i]), "return_std": 1.0, "J": float(js[i]), "episodes": 100}
        if j_raws is not None and j_raws[i] is not None:
            rec["J_raw"] = float(j_raws[i])
        out[s] = rec
    return out


# ------------------------------------------------------------------------------------------ paired_ratio
def test_paired_ratio_equals_the_enumerated_bootstrap_of_four_pairs(exact_interval):
    a, b = np.array([0.3, 0.5, 0.45, 0.7]), np.array([1.0, 0.6, 0.9, 0.8])
    # the exact bootstrap distribution: the ratio of means of all 4^4 equally likely paired resamples
    draws = [a[list(c)].mean() / b[list(c)].mean() for c in itertools.product(range(4), repeat=4)]
    want = exact_interval(draws)
    got = paired_ratio(a, b, resamples=20_000, seed=0)
    assert got["ratio"] == pytest.approx(a.mean() / b.mean())
    assert got["ci95"] == pytest.approx(want, abs=1e-9)
    assert want[1] < 1 and got["verdict"] == "A"  # every pair has a < b


def test_paired_ratio_verdicts_and_errors():
    b = np.array([1.0, 2.0, 4.0, 8.0])
    assert paired_ratio(0.5 * b, b)["ci95"] == pytest.approx([0.5, 0.5])  # proportional pairs: no spread
    assert paired_ratio(2.0 * b, b)["verdict"] == "B"
    mixed = paired_ratio(b * np.array([0.8, 1.2, 0.9, 1.1]), b)
    assert mixed["verdict"] == "none" and mixed["ci95"][0] < 1.0 < mixed["ci95"][1]
    with pytest.raises(ValueError, match="one entry per shared unit"):
        paired_ratio([1.0, 2.0], [1.0])
    with pytest.raises(ValueError, match="strictly positive"):
        paired_ratio([1.0, 2.0], [1.0, 0.0])
    with pytest.raises(ValueError, match="finite"):
        paired_ratio([1.0, np.nan], [1.0, 2.0])


# -------------------------------------------------------------------------------- imitation_comparison
def test_the_return_difference_is_paired_by_seed_and_has_the_right_sign():
    # seeds differ a lot (1000 apart) and both methods share each seed's level: only pairing sees +50
    base = np.array([1000.0, 2000.0, 3000.0, 1500.0, 2500.0])
    noise = np.array([3.0, -2.0, 1.0, -4.0, 2.0])
    gail = _records(base, [1.0] * 5)
    spacil = _records(base + 50.0 + noise, [1.0] * 5)
    out = imitation_comparison(gail, spacil, expert_return=EXPERT, random_return=RANDOM)
    d = out["paired"]["return_difference"]
    assert d["difference"] == pytest.approx(50.0 + noise.mean())
    # the paired interval is the bootstrap of the per-seed differences, with the same resampling
    assert d["ci95"] == pytest.approx(bootstrap_ci(50.0 + noise, "task_error_mean"), abs=1e-9)
    assert d["ci95"][0] > 0 and d["better"] == "SPaCIL"
    assert d["sentence"] == "SPaCIL is better than GAIL"
    # the methods' own intervals over seeds overlap widely: unpaired, no difference would show
    g, s = out["methods"]["GAIL"]["return"], out["methods"]["SPaCIL"]["return"]
    assert s["ci95"][0] < g["ci95"][1]
    flipped = imitation_comparison(spacil, gail, expert_return=EXPERT, random_return=RANDOM)
    fd = flipped["paired"]["return_difference"]
    assert fd["difference"] == pytest.approx(-d["difference"]) and fd["better"] == "GAIL"
    assert fd["sentence"] == "GAIL is better than SPaCIL"


def test_the_difference_interval_contains_the_true_difference():
    # per-seed differences symmetric around the truth 30 (mean exactly 30), spread ±100: no verdict
    truth, spread = 30.0, np.array([-100.0, 100.0, -50.0, 50.0, 0.0])
    gail_ret = np.array([1200.0, 900.0, 1500.0, 1100.0, 1300.0])
    out = imitation_comparison(
        _records(gail_ret, [1.0] * 5),
        _records(gail_ret + truth + spread, [1.0] * 5),
        expert_return=EXPERT,
        random_return=RANDOM,
    )
    d = out["paired"]["return_difference"]
    assert d["difference"] == pytest.approx(truth)
    assert d["ci95"][0] < truth < d["ci95"][1]
    assert d["ci95"][0] < 0 < d["ci95"][1] and d["better"] is None
    assert d["sentence"] == "no significant difference"


def test_means_intervals_and_scores_over_seeds():
    ret = np.array([1000.0, 1400.0, 1200.0])
    out = imitation_comparison(
        _records(ret, [0.8, 1.0, 0.9], [2.0, 2.5, None]),
        _records(ret, [0.8, 1.0, 0.9]),
        expert_return=EXPERT,
        random_return=RANDOM,
    )
    g = out["methods"]["GAIL"]
    assert g["return"]["mean"] == pytest.approx(ret.mean()) and g["return"]["seeds"] == [0, 1, 2]
    assert g["return"]["ci95"] == bootstrap_ci(ret, "task_error_mean")
    assert g["return"]["ci95"][0] < ret.mean() < g["return"]["ci95"][1]
    assert g["score"]["values"] == pytest.approx(normalized_score(ret, EXPERT, RANDOM))
    assert g["score"]["mean"] == pytest.approx(normalized_score(ret.mean(), EXPERT, RANDOM))
    assert g["J"]["mean"] == pytest.approx(0.9)
    assert g["J_raw"]["seeds"] == [0, 1] and g["J_raw"]["mean"] == pytest.approx(2.25)  # seed 2 has none
    assert out["methods"]["SPaCIL"]["J_raw"] is None  # no record has J_raw: nothing to show
    assert out["paired"]["J_raw_ratio"] is None
    # without a scale (R_expert == R_random) or a reference there is no score, and it says why
    same = imitation_comparison(_records(ret, [1.0] * 3), {}, expert_return=5.0, random_return=5.0)
    assert same["methods"]["GAIL"]["score"] is None and "R_expert == R_random" in same["score_error"]
    none = imitation_comparison(_records(ret, [1.0] * 3), {}, expert_return=None, random_return=RANDOM)
    assert none["methods"]["GAIL"]["score"] is None and none["score_error"] is None
    assert none["methods"]["SPaCIL"]["return"] is None


def test_pairing_uses_only_the_seeds_both_methods_have():
    # GAIL has seeds 0-3, SPaCIL lacks seed 2; GAIL's seed 2 is extreme and must not enter the pairs
    gail = _records([1000.0, 1100.0, 99999.0, 1200.0], [1.0, 1.2, 50.0, 1.1])
    spacil = _records([1010.0, 1120.0, 1190.0], [0.5, 0.6, 0.55], seeds=[0, 1, 3])
    out = imitation_comparison(gail, spacil, expert_return=EXPERT, random_return=RANDOM)
    p = out["paired"]
    assert p["seeds"] == [0, 1, 3] and p["return_difference"]["seeds"] == [0, 1, 3]
    assert p["return_difference"]["difference"] == pytest.approx((10.0 + 20.0 - 10.0) / 3)
    assert p["J_ratio"]["ratio"] == pytest.approx((0.5 + 0.6 + 0.55) / (1.0 + 1.2 + 1.1))
    assert out["methods"]["GAIL"]["return"]["seeds"] == [0, 1, 2, 3]  # the method's own row keeps it
    assert out["methods"]["GAIL"]["return"]["mean"] == pytest.approx((1000 + 1100 + 99999 + 1200) / 4)
    # seeds read back from JSON are strings: the same pairs
    as_json = imitation_comparison(
        {str(k): v for k, v in gail.items()}, {str(k): v for k, v in spacil.items()},
        expert_return=EXPERT, random_return=RANDOM,
    )  # fmt: skip
    assert as_json["paired"] == p
    # fewer than two shared seeds: no paired interval and no target verdict
    one = imitation_comparison(gail, {3: spacil[3]}, expert_return=EXPERT, random_return=RANDOM)
    assert one["paired"]["seeds"] == [3] and one["paired"]["return_difference"] is None
    assert one["target"]["met"] is None and "not decided" in one["target"]["text"]


def _target(ratio_per_seed, return_shift, return_noise=(3.0, -3.0, 1.0, -1.0, 0.0)):
    g_ret = np.array([1000.0, 1300.0, 1600.0, 1200.0, 1400.0])
    g_j = np.array([1.0, 1.4, 0.8, 1.2, 1.1])
    gail = _records(g_ret, g_j, 3.0 * g_j)
    spacil = _records(
        g_ret + return_shift + np.asarray(return_noise),
        g_j * np.asarray(ratio_per_seed),
        3.0 * g_j * np.asarray(ratio_per_seed),
    )
    return imitation_comparison(gail, spacil, expert_return=EXPERT, random_return=RANDOM)


def test_the_target_is_met_with_a_clearly_lower_j_at_an_equal_return():
    out = _target([0.5, 0.55, 0.45, 0.5, 0.52], 0.0)
    t, jr = out["target"], out["paired"]["J_ratio"]
    assert jr["ci95"][1] <= 0.75 and jr["better"] == "SPaCIL"
    assert out["paired"]["J_raw_ratio"]["ratio"] == pytest.approx(jr["ratio"])  # J_raw = 3 J in both
    assert out["paired"]["return_difference"]["better"] is None
    assert t["met"] is True and t["j_ok"] and t["return_ok"]
    assert ": met (" in t["text"] and f"{jr['ratio']:.3f}" in t["text"]


def test_the_target_is_not_met_by_either_half():
    # J only 10 % lower: the ratio's upper bound is far above 0.75
    j_short = _target([0.9, 0.92, 0.88, 0.9, 0.91], 0.0)["target"]
    assert j_short["met"] is False and not j_short["j_ok"] and j_short["return_ok"]
    assert ": not met (" in j_short["text"] and "> 0.75" in j_short["text"]
    # J halved, but the return is 200 lower on every seed: significantly below GAIL
    low_return = _target([0.5, 0.55, 0.45, 0.5, 0.52], -200.0)
    assert low_return["paired"]["return_difference"]["better"] == "GAIL"
    t = low_return["target"]
    assert t["met"] is False and t["j_ok"] and not t["return_ok"] and "significantly below GAIL" in t["text"]
    # a point estimate below 0.75 is not enough when the interval reaches above it
    wide = _target([0.3, 1.2, 0.4, 1.1, 0.35], 0.0)
    assert wide["paired"]["J_ratio"]["ratio"] < 0.75 < wide["paired"]["J_ratio"]["ci95"][1]
    assert wide["target"]["met"] is False
    # the limit is a parameter: J 10 % lower on every seed is met at 1.0, not at 0.75
    gail, spacil = _records([1.0, 2.0, 3.0], [1.0, 2.0, 3.0]), _records([1.0, 2.0, 3.0], [0.9, 1.8, 2.7])
    refs = {"expert_return": EXPERT, "random_return": RANDOM}
    loose = imitation_comparison(gail, spacil, j_target=1.0, **refs)["target"]
    assert loose["j_target"] == 1.0 and loose["met"] is True
    assert imitation_comparison(gail, spacil, **refs)["target"]["met"] is False
