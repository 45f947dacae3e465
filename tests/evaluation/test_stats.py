"""Stability and percentile computations against hand-worked arrays."""

from __future__ import annotations

import math

import numpy as np
import pytest

from smoothpolicy.evaluation.stats import (
    as_costs,
    cost_percentiles,
    cost_summary,
    error_summary,
    stability_threshold,
    stable_mask,
)

INF = math.inf


def test_threshold_is_twice_the_largest_finite_baseline_cost():
    assert stability_threshold([1.0, 3.0, 2.0]) == 6.0
    assert stability_threshold([1.0, None, 2.0, float("nan")]) == 4.0  # diverged baseline rows are ignored
    with pytest.raises(ValueError, match="no finite cost"):
        stability_threshold([None, INF])


def test_stable_means_cost_at_most_the_threshold_and_diverged_is_unstable():
    np.testing.assert_array_equal(
        stable_mask([5.0, 6.0, 6.000001, INF, None, float("nan")], 6.0),
        [True, True, False, False, False, False],
    )
    np.testing.assert_array_equal(as_costs([1.0, None, float("nan")]), [1.0, INF, INF])


def test_percentiles_by_hand():
    # sorted [1, 2, 3, 4]; position = q/100 * 3; linear interpolation between neighbours
    got = cost_percentiles([4.0, 1.0, 3.0, 2.0], [0, 10, 25, 50, 100])
    np.testing.assert_allclose(got, [1.0, 1.3, 1.75, 2.5, 4.0])
    np.testing.assert_allclose(got, np.percentile([4.0, 1.0, 3.0, 2.0], [0, 10, 25, 50, 100]))


def test_percentiles_with_an_unstable_rollout_leave_the_plot():
    # sorted [1, 2, 3, inf]: q=50 -> pos 1.5 -> 2.5; q=200/3 -> pos 2 -> exactly 3; q=90 -> between 3 and inf -> inf
    got = cost_percentiles([3.0, None, 1.0, 2.0], [50, 200 / 3, 90, 100])
    assert got[0] == pytest.approx(2.5) and got[1] == pytest.approx(3.0)
    assert got[2] == INF and got[3] == INF
    with pytest.raises(ValueError, match=r"\[0, 100\]"):
        cost_percentiles([1.0], [101])


def test_error_summary_by_hand():
    s = error_summary([0.1, 0.3, None, float("nan")])
    assert s["task_error_mean"] == pytest.approx(0.2)
    assert s["task_error_std"] == pytest.approx(0.1)  # population std
    assert s["task_error_median"] == pytest.approx(0.2)
    assert s["task_error_max"] == pytest.approx(0.3)
    assert s["task_error_missing"] == 2


def test_cost_summary_counts_unstable_and_diverged():
    s = cost_summary([1.0, 2.0, 5.0, None], threshold=4.0)
    assert s["unstable"] == 2 and s["diverged"] == 1
    assert s["cost_mean"] == pytest.approx(8.0 / 3)
    assert s["cost_percentiles"]["100"] is None  # infinite -> null in JSON
    assert s["cost_percentiles"]["50"] == pytest.approx(3.5)
    assert s["stability_threshold"] == 4.0
