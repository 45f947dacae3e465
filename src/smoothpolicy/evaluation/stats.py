"""Pure statistics of the robustness protocol: stability, cost percentiles, task-error summaries.

Conventions: a diverged episode has cost ``inf`` and task error NaN; a missing cost (``None`` in JSON)
is read as ``inf``.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

SUMMARY_PERCENTILES: tuple[int, ...] = (5, 10, 25, 50, 75, 90, 95, 100)
STABILITY_FACTOR = 2.0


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


__all__ = [
    "STABILITY_FACTOR",
    "SUMMARY_PERCENTILES",
    "as_costs",
    "cost_percentiles",
    "cost_summary",
    "error_summary",
    "stability_threshold",
    "stable_mask",
]
