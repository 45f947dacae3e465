"""Shared helper of the bootstrap tests: the exact percentile interval of an enumerated distribution."""

from __future__ import annotations

import numpy as np
import pytest


def _exact_interval(draws) -> list[float]:
    """The 2.5 % and 97.5 % quantiles of equally likely ``draws`` (every resample enumerated), each checked
    to lie off a step of the CDF, so a Monte-Carlo bootstrap of enough resamples lands on the same values."""
    levels, counts = np.unique(np.round(np.asarray(draws, dtype=float), 12), return_counts=True)
    cdf = np.cumsum(counts) / counts.sum()
    out = []
    for q in (0.025, 0.975):
        k = int(np.searchsorted(cdf, q))
        assert abs(cdf[k] - q) > 0.004 and (k == 0 or abs(cdf[k - 1] - q) > 0.004)  # not on a step
        out.append(float(levels[k]))
    return out


@pytest.fixture
def exact_interval():
    return _exact_interval
