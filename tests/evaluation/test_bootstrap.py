"""95 % percentile-bootstrap intervals and paired differences against hand-worked and enumerated cases."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from smoothpolicy.evaluation.stats import (
    BOOTSTRAP_RESAMPLES,
    bootstrap_ci,
    ci_summary,
    paired_difference,
    verdict_sentence,
)


def test_mean_interval_of_a_hand_worked_example():
    # n = 4 values 0, 0, 0, 1: a resample's mean is K/4 with K ~ Binomial(4, 1/4).
    # P(K = 0) = 81/256 = 0.316 > 0.025, so the 2.5 % percentile is 0; P(K >= 3) = 13/256 = 0.0508 and
    # P(K = 4) = 1/256 = 0.0039, so the 97.5 % percentile is 3/4. Far from the steps: any seed gives it.
    for seed in (0, 1, 12345):
        assert bootstrap_ci([0.0, 0.0, 0.0, 1.0], "task_error_mean", seed=seed) == [0.0, 0.75]
    # a constant sample has a zero-width interval; the default is >= 10,000 resamples
    assert bootstrap_ci([0.3] * 7, "task_error_median") == [0.3, 0.3]
    assert BOOTSTRAP_RESAMPLES >= 10_000


def test_fixed_generator_gives_the_same_interval():
    x = np.random.default_rng(3).exponential(size=50)
    a = bootstrap_ci(x, "task_error_mean", seed=7)
    assert a == bootstrap_ci(x, "task_error_mean", seed=7)
    assert a != bootstrap_ci(x, "task_error_mean", seed=8)
    assert a[0] < x.mean() < a[1]


def _exact_draws(values, stat):
    """The exact bootstrap distribution: the statistic of all n^n resamples (equally likely), sorted."""
    return np.sort([stat(np.asarray(c)) for c in itertools.product(values, repeat=len(values))])


def test_median_interval_equals_the_enumerated_bootstrap_distribution(exact_interval):
    values = [0.01, 0.02, 0.05, 0.07, 0.2]  # 5^5 = 3125 equally likely resamples
    want = exact_interval(_exact_draws(values, np.median))
    assert bootstrap_ci(values, "task_error_median", resamples=20_000, seed=0) == want


def test_mean_interval_approaches_the_enumerated_bootstrap_distribution():
    values = [0.01, 0.02, 0.05, 0.07, 0.2]
    draws = _exact_draws(values, np.mean)
    want = np.quantile(draws, [0.025, 0.975])
    got = bootstrap_ci(values, "task_error_mean", resamples=20_000, seed=0)
    assert got == pytest.approx(want, abs=0.03 * (draws[-1] - draws[0]))


def test_interval_agrees_with_scipy_percentile_bootstrap():
    from scipy.stats import bootstrap

    x = np.random.default_rng(5).lognormal(size=80)
    ref = bootstrap(
        (x,), np.mean, n_resamples=20_000, method="percentile", random_state=1
    ).confidence_interval
    got = bootstrap_ci(x, "task_error_mean", resamples=20_000, seed=2)
    width = ref.high - ref.low
    assert got[0] == pytest.approx(ref.low, abs=0.05 * width)
    assert got[1] == pytest.approx(ref.high, abs=0.05 * width)


def test_diverged_episodes_follow_the_summaries_conventions():
    # task error: mean over the finite values; cost median keeps inf (sorting last)
    e = [0.1, None, 0.1, 0.1]
    assert bootstrap_ci(e, "task_error_mean") == pytest.approx([0.1, 0.1])
    c = [1.0, math.inf, math.inf, math.inf, math.inf]
    # a resample's median is finite (1.0) only with 3 or more 1.0s of 5: P = 0.058 (Binomial(5, 0.2)),
    # so the 2.5 % percentile is 1.0 and the 97.5 % one is inf (no finite upper bound: None)
    assert bootstrap_ci(c, "cost_median") == [1.0, None]
    s = ci_summary([0.1, 0.2, 0.3], [1.0, 2.0, 3.0])
    assert set(s) >= {"task_error_mean_ci95", "task_error_median_ci95", "cost_mean_ci95", "cost_median_ci95"}
    assert s["ci_resamples"] >= 10_000
    assert s["cost_mean_ci95"][0] <= 2.0 <= s["cost_mean_ci95"][1]


def test_paired_difference_sign_and_interval_on_constructed_arrays():
    rng = np.random.default_rng(0)
    base = rng.uniform(0.0, 100.0, size=100)  # large variation between problems
    # A is 0.1 lower on every episode: a paired interval of exactly [-0.1, -0.1], although the
    # unpaired intervals of the two means overlap almost completely
    res = paired_difference(base - 0.1, base, "task_error_mean")
    assert res["difference"] == pytest.approx(-0.1) and res["ci95"] == pytest.approx([-0.1, -0.1])
    assert res["verdict"] == "A"
    ci_a, ci_b = bootstrap_ci(base - 0.1, "task_error_mean"), bootstrap_ci(base, "task_error_mean")
    assert ci_a[1] > ci_b[0]  # overlapping
    assert verdict_sentence("SAR", "AR", res["verdict"]) == "SAR is better than AR"
    # B lower: the sign flips
    res = paired_difference(base + 0.5 + rng.normal(0, 0.05, 100), base, "task_error_median")
    assert res["verdict"] == "B" and res["ci95"][0] > 0 and res["ci95"][0] < 0.5 < res["ci95"][1]
    assert verdict_sentence("SAR", "AR", res["verdict"]) == "AR is better than SAR"
    # differences of ±1 in equal numbers: the interval contains 0
    d = np.where(np.arange(100) % 2 == 0, 1.0, -1.0)
    res = paired_difference(base + d, base, "task_error_mean")
    assert res["difference"] == pytest.approx(0.0, abs=1e-12)
    assert res["ci95"][0] < 0 < res["ci95"][1] and res["verdict"] == "none"
    assert verdict_sentence("SAR", "AR", res["verdict"]) == "no significant difference"
    with pytest.raises(ValueError, match="one entry per shared episode"):
        paired_difference([1.0, 2.0], [1.0], "task_error_mean")


def test_paired_difference_of_costs_with_diverged_roll_outs():
    a = [1.0, 1.0, 1.0, 1.0]
    b = [2.0, 2.0, 2.0, math.inf]  # B diverged once: its median cost is still 2 in most resamples
    res = paired_difference(a, b, "cost_median")
    assert res["difference"] == pytest.approx(-1.0)
    assert res["ci95"][1] is not None and res["ci95"][1] < 0 and res["verdict"] == "A"
