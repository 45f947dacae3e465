"""Pure statistics of the robustness protocol: stability, cost percentiles, task-error summaries,
95 % percentile-bootstrap intervals and paired differences.

Conventions: a diverged episode has cost ``inf`` and task error NaN; a missing cost (``None`` in JSON)
is read as ``inf``. The statistics are those of the summaries: the task-error mean and median and the
cost mean are over the finite values, the cost median over all costs (``inf`` sorting last).

Intervals: the percentile bootstrap (Efron & Tibshirani 1993, §13.3): ``resamples`` draws of n
episodes with replacement from a seeded ``numpy.random.Generator``, the statistic of each, and the
2.5 % / 97.5 % percentiles of those (linear interpolation, ``numpy.quantile``). Pooled seeds are
resampled as one set of episodes (episodes × seeds). A paired difference resamples the *same* episode
indices for both methods (same starts, same noise), so the variation between problems cancels; a paired
ratio of means (:func:`paired_ratio`, e.g. SPaCIL's J over GAIL's across training seeds) does the same.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np

SUMMARY_PERCENTILES: tuple[int, ...] = (5, 10, 25, 50, 75, 90, 95, 100)
STABILITY_FACTOR = 2.0
BOOTSTRAP_RESAMPLES = 10_000
BOOTSTRAP_SEED = 20_240_601  # the intervals' own stream, fixed so that a summary is reproducible
CI_LEVEL = 0.95


def as_costs(costs: Sequence[float | None] | np.ndarray) -> np.ndarray:
    """``(n,)`` float64 costs with NaN and ``None`` mapped to ``inf`` (a diverged episode)."""
    arr = np.asarray([np.inf if c is None else c for c in costs], dtype=float)
    return np.where(np.isnan(arr), np.inf, arr)


def stability_threshold(
    baseline_costs: Sequence[float] | np.ndarray, factor: float = STABILITY_FACTOR
) -> float:
    """``factor`` × the largest finite cost of the undisturbed TO baseline (VERONICA Fig. 3's cap).

    Raises:
        ValueError: the baseline has no finite cost.
    """
    c = as_costs(baseline_costs)
    finite = c[np.isfinite(c)]
    if finite.size == 0:
        raise ValueError("the TO baseline has no finite cost; it cannot define the stability threshold.")
    return float(factor * finite.max())


def stable_mask(costs: Sequence[float] | np.ndarray, threshold: float) -> np.ndarray:
    """``(n,)`` bool: a rollout is stable when its cost is at most ``threshold`` (diverged: unstable)."""
    return as_costs(costs) <= float(threshold)


def cost_percentiles(costs: Sequence[float] | np.ndarray, qs: Sequence[float] | np.ndarray) -> np.ndarray:
    """Percentiles ``qs`` (0..100) of ``costs`` with linear interpolation; ``inf`` costs sort last.

    Interpolating between a finite cost and ``inf`` gives ``inf`` (the curve leaves the plot).

    Returns:
        ``(len(qs),)`` float64.
    """
    c = np.sort(as_costs(costs))
    if c.size == 0:
        raise ValueError("cost_percentiles needs at least one cost.")
    qs = np.asarray(qs, dtype=float)
    if np.any((qs < 0) | (qs > 100)):
        raise ValueError(f"percentiles must lie in [0, 100], got {qs.tolist()}.")
    pos = qs / 100.0 * (c.size - 1)
    lo = np.floor(pos).astype(int)
    hi = np.minimum(lo + 1, c.size - 1)
    frac = pos - lo
    out = np.empty(qs.shape)
    for k in range(qs.size):
        a, b = c[lo[k]], c[hi[k]]
        if frac[k] == 0:
            out[k] = a
        elif np.isinf(b):
            out[k] = np.inf
        else:
            out[k] = a + frac[k] * (b - a)
    return out


def error_summary(task_errors: Sequence[float | None] | np.ndarray) -> dict[str, float | int]:
    """Mean, population std (ddof 0), median, max of the finite task errors, and how many were not finite."""
    e = np.asarray([np.nan if v is None else v for v in task_errors], dtype=float)
    f = e[np.isfinite(e)]
    nan = float("nan")
    return {
        "task_error_mean": float(f.mean()) if f.size else nan,
        "task_error_std": float(f.std()) if f.size else nan,
        "task_error_median": float(np.median(f)) if f.size else nan,
        "task_error_max": float(f.max()) if f.size else nan,
        "task_error_missing": int(e.size - f.size),
    }


def cost_summary(costs: Sequence[float] | np.ndarray, threshold: float | None) -> dict[str, object]:
    """Cost mean/median (finite costs), percentiles (``inf`` kept), unstable and diverged counts."""
    c = as_costs(costs)
    f = c[np.isfinite(c)]
    nan = float("nan")
    pct = cost_percentiles(c, SUMMARY_PERCENTILES)
    out: dict[str, object] = {
        "cost_mean": float(f.mean()) if f.size else nan,
        "cost_median": float(np.median(c)) if c.size else nan,
        "cost_percentiles": {
            str(q): (float(v) if np.isfinite(v) else None) for q, v in zip(SUMMARY_PERCENTILES, pct)
        },
        "diverged": int(c.size - f.size),
    }
    if threshold is not None:
        out["stability_threshold"] = float(threshold)
        out["unstable"] = int(np.sum(~stable_mask(c, threshold)))
    return out


def as_errors(values: Sequence[float | None] | np.ndarray) -> np.ndarray:
    """``(n,)`` float64 task errors with ``None`` and ``inf`` mapped to NaN (a diverged episode)."""
    arr = np.asarray([np.nan if v is None else v for v in values], dtype=float)
    return np.where(np.isfinite(arr), arr, np.nan)


def _finite_mean(a: np.ndarray) -> np.ndarray:
    """Mean over the last axis of the finite entries (NaN where none)."""
    ok = np.isfinite(a)
    n = ok.sum(axis=-1)
    total = np.where(ok, a, 0.0).sum(axis=-1)
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where(n > 0, total / np.maximum(n, 1), np.nan)


def _finite_median(a: np.ndarray) -> np.ndarray:
    """Median over the last axis of the finite entries (NaN where none)."""
    b = np.where(np.isfinite(a), a, np.nan)
    out = np.full(b.shape[:-1], np.nan)
    ok = np.isfinite(b).any(axis=-1)
    if ok.any():
        out[ok] = np.nanmedian(b[ok], axis=-1)
    return out


def _median_inf_last(a: np.ndarray) -> np.ndarray:
    """Median over the last axis with ``inf`` entries kept (they sort last; NaN is read as ``inf``)."""
    b = np.where(np.isnan(a), np.inf, a)
    with np.errstate(invalid="ignore"):
        return np.median(b, axis=-1)


STATISTICS = {
    "task_error_mean": (as_errors, _finite_mean),
    "task_error_median": (as_errors, _finite_median),
    "cost_mean": (as_costs, _finite_mean),
    "cost_median": (as_costs, _median_inf_last),
}


def _resample_indices(n: int, resamples: int, seed: int) -> np.ndarray:
    if n < 1:
        raise ValueError("a bootstrap needs at least one episode.")
    if int(resamples) < 1:
        raise ValueError(f"resamples must be >= 1, got {resamples!r}.")
    rng = np.random.default_rng(int(seed))
    return rng.integers(0, n, size=(int(resamples), n))


def _quantiles(draws: np.ndarray, qs: Sequence[float]) -> list[float]:
    """Linear-interpolation quantiles (``numpy.quantile``'s default) of draws that may hold ``±inf``:
    a quantile between a finite draw and an infinite one is that infinity (the conservative side)."""
    d = np.sort(np.asarray(draws, dtype=float).ravel())
    out = []
    for q in qs:
        pos = float(q) * (d.size - 1)
        lo_i = math.floor(pos)
        hi_i = min(lo_i + 1, d.size - 1)
        frac = pos - lo_i
        a, b = d[lo_i], d[hi_i]
        if frac == 0 or a == b:
            out.append(float(a))
        elif np.isfinite(a) and np.isfinite(b):
            out.append(float(a + frac * (b - a)))
        else:
            out.append(float(a) if np.isneginf(a) else float(b))
    return out


def _interval(draws: np.ndarray, level: float) -> list[float | None]:
    """Percentile interval of bootstrap draws; a bound that is not finite is ``None`` (JSON ``null``)."""
    lo_q, hi_q = (1.0 - level) / 2.0, 1.0 - (1.0 - level) / 2.0
    d = np.where(np.isnan(draws), np.inf, draws)  # a resample without a finite value sorts last
    if np.all(np.isinf(d)):
        return [None, None]
    return [v if math.isfinite(v) else None for v in _quantiles(d, [lo_q, hi_q])]


def bootstrap_ci(
    values: Sequence[float | None] | np.ndarray,
    statistic: str,
    *,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
    level: float = CI_LEVEL,
) -> list[float | None]:
    """95 % percentile-bootstrap interval ``[lo, hi]`` of a summary statistic of per-episode values.

    Args:
        values: ``(n,)`` per-episode task errors or costs (pooled over seeds: concatenated).
        statistic: ``task_error_mean``, ``task_error_median``, ``cost_mean`` or ``cost_median``.
        resamples: bootstrap resamples (>= 10,000 in every summary).
        seed: seed of the resampling stream (the same seed gives the same interval).
        level: coverage (0.95).
    """
    convert, stat = STATISTICS[statistic]
    a = convert(values)
    idx = _resample_indices(a.size, resamples, seed)
    return _interval(stat(a[idx]), level)


def ci_summary(
    task_errors: Sequence[float | None] | np.ndarray,
    costs: Sequence[float | None] | np.ndarray,
    *,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
) -> dict[str, object]:
    """``task_error_mean_ci95``, ``task_error_median_ci95``, ``cost_mean_ci95``, ``cost_median_ci95``
    (each ``[lo, hi]``), plus ``ci_resamples``/``ci_seed``; one shared resampling of the episodes."""
    e, c = as_errors(task_errors), as_costs(costs)
    if e.size != c.size:
        raise ValueError(f"task_errors ({e.size}) and costs ({c.size}) must have one entry per episode.")
    idx = _resample_indices(e.size, resamples, seed)
    out: dict[str, object] = {}
    for key, (_convert, stat) in STATISTICS.items():
        a = e if key.startswith("task_error") else c
        out[f"{key}_ci95"] = _interval(stat(a[idx]), CI_LEVEL)
    out["ci_resamples"] = int(resamples)
    out["ci_seed"] = int(seed)
    return out


def paired_difference(
    a: Sequence[float | None] | np.ndarray,
    b: Sequence[float | None] | np.ndarray,
    statistic: str,
    *,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
    level: float = CI_LEVEL,
) -> dict[str, object]:
    """The paired difference ``stat(A) − stat(B)`` over the same episodes and its 95 % interval.

    ``a[i]`` and ``b[i]`` must be the same episode (same start, goal and noise). Each resample draws one
    set of episode indices and applies it to both, so the interval is that of the paired design.

    Returns:
        ``{"statistic", "difference", "ci95": [lo, hi], "verdict"}`` where ``verdict`` is ``"A"`` (A is
        lower, i.e. better: the interval lies below 0), ``"B"`` (above 0) or ``"none"`` (the interval
        contains 0, or a bound is not finite: no significant difference).
    """
    convert, stat = STATISTICS[statistic]
    x, y = convert(a), convert(b)
    if x.size != y.size:
        raise ValueError(f"paired arrays must have one entry per shared episode, got {x.size} and {y.size}.")
    idx = _resample_indices(x.size, resamples, seed)
    with np.errstate(invalid="ignore"):
        draws = stat(x[idx]) - stat(y[idx])
        point = float(stat(x[None])[0] - stat(y[None])[0])
    lo_q, hi_q = (1.0 - level) / 2.0, 1.0 - (1.0 - level) / 2.0
    undefined = np.isnan(draws)  # inf − inf: both sides without a finite statistic in that resample
    lo = hi = math.nan
    if undefined.mean() <= (1.0 - level) / 2.0:
        # an undefined draw is a difference of unknown sign: put half of them at each end (conservative)
        d = draws.copy()
        d[undefined] = np.where(np.arange(int(undefined.sum())) % 2 == 0, -np.inf, np.inf)
        lo, hi = _quantiles(d, [lo_q, hi_q])
    if hi < 0:  # NaN compares False: no verdict
        verdict = "A"
    elif lo > 0:
        verdict = "B"
    else:
        verdict = "none"
    ci = [v if math.isfinite(v) else None for v in (lo, hi)]
    return {
        "statistic": statistic,
        "difference": point if math.isfinite(point) else None,
        "ci95": ci,
        "verdict": verdict,
    }


def paired_ratio(
    a: Sequence[float] | np.ndarray,
    b: Sequence[float] | np.ndarray,
    *,
    resamples: int = BOOTSTRAP_RESAMPLES,
    seed: int = BOOTSTRAP_SEED,
    level: float = CI_LEVEL,
) -> dict[str, object]:
    """The paired ratio of means ``mean(A) / mean(B)`` and its 95 % percentile-bootstrap interval.

    ``a[i]`` and ``b[i]`` must belong to the same unit (e.g. the same training seed on the same
    demonstrations). Each resample draws one set of unit indices and applies it to both, so the
    interval is that of the paired design (as in :func:`paired_difference`).

    Args:
        a: ``(n,)`` finite values of A.
        b: ``(n,)`` finite, strictly positive values of B (so every resample's mean of B is > 0).
        resamples: bootstrap resamples (>= 10,000 in every summary).
        seed: seed of the resampling stream; for the same ``n`` and seed the indices are those of
            :func:`paired_difference` and :func:`bootstrap_ci`.
        level: coverage (0.95).

    Returns:
        ``{"ratio", "ci95": [lo, hi], "verdict"}`` where ``verdict`` is ``"A"`` (A is lower: the interval
        lies below 1), ``"B"`` (above 1) or ``"none"`` (the interval contains 1).

    Raises:
        ValueError: ``a`` and ``b`` differ in length, are empty, hold a value that is not finite, or ``b``
            holds a value <= 0.
    """
    x, y = np.asarray(a, dtype=float).ravel(), np.asarray(b, dtype=float).ravel()
    if x.size != y.size:
        raise ValueError(f"paired arrays must have one entry per shared unit, got {x.size} and {y.size}.")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("paired_ratio needs finite values.")
    if np.any(y <= 0):
        raise ValueError("paired_ratio needs a strictly positive denominator (every value of b > 0).")
    idx = _resample_indices(x.size, resamples, seed)
    draws = x[idx].mean(axis=-1) / y[idx].mean(axis=-1)
    lo_q, hi_q = (1.0 - level) / 2.0, 1.0 - (1.0 - level) / 2.0
    lo, hi = _quantiles(draws, [lo_q, hi_q])
    verdict = "A" if hi < 1.0 else ("B" if lo > 1.0 else "none")
    return {"ratio": float(x.mean() / y.mean()), "ci95": [lo, hi], "verdict": verdict}


def verdict_sentence(name_a: str, name_b: str, verdict: str) -> str:
    """``"A is better than B"`` only when the paired interval excludes 0, else ``"no significant difference"``."""
    if verdict == "A":
        return f"{name_a} is better than {name_b}"
    if verdict == "B":
        return f"{name_b} is better than {name_a}"
    return "no significant difference"


__all__ = [
    "BOOTSTRAP_RESAMPLES",
    "BOOTSTRAP_SEED",
    "CI_LEVEL",
    "STABILITY_FACTOR",
    "STATISTICS",
    "SUMMARY_PERCENTILES",
    "as_costs",
    "as_errors",
    "bootstrap_ci",
    "ci_summary",
    "cost_percentiles",
    "cost_summary",
    "error_summary",
    "paired_difference",
    "paired_ratio",
    "stability_threshold",
    "stable_mask",
    "verdict_sentence",
]
