"""The pieces the registered screenings of docs/TUNING.md share (imported by the ``summarize_*.py`` scripts
beside this file, which Python runs with this folder on its path).

"Not worse" (:func:`not_worse`): the candidate ``new`` replaces ``old`` unless the 95 % percentile-bootstrap
interval of the pooled paired difference new − old (episodes paired by seed and val reset, 10,000 resamples,
``smoothpolicy.evaluation.stats.paired_difference``) lies wholly below 0, or ``new`` is lower on
``max_lower`` or more seeds; with fewer seeds than registered, ``old`` stays. "Better" (:func:`better`): the
candidate replaces ``old`` only if that interval lies wholly above 0 and ``new`` is higher on ``min_higher``
or more seeds.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np

from smoothpolicy.evaluation.stats import paired_difference


def val_record(f: Path, seed: int, iterations: int = 200) -> dict:
    """``f``'s val evaluation, checked to be of a run of ``seed`` at ``iterations`` iterations."""
    rec = json.loads(f.read_text())
    if (
        rec.get("split") != "val"
        or int(rec.get("seed", -1)) != seed
        or int(rec.get("iterations", -1)) != iterations
    ):
        raise SystemExit(f"{f}: not a val evaluation of a {iterations}-iteration run of seed {seed}")
    return rec


def metrics(run: Path) -> list[dict]:
    """The records of ``run/metrics.jsonl``."""
    return [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]


def selection_run(
    run: Path, seed: int, out: Path, iterations: int = 200
) -> tuple[dict, list[dict], list[list[float]]]:
    """``run``'s val evaluation (checked to be of ``seed`` at ``iterations``; copied into ``out`` as
    ``<run>.json`` with its config as ``<run>-config.json``), its metrics and its selection evaluations
    ``[iteration, return]``."""
    f = run / "eval-val-final.json"
    rec = val_record(f, seed, iterations)
    shutil.copyfile(f, out / f"{run.name}.json")
    shutil.copyfile(run / "config.json", out / f"{run.name}-config.json")
    m = metrics(run)
    return (
        rec,
        m,
        [[int(x["iteration"]), float(x["eval_return"])] for x in m if np.isfinite(x["eval_return"])],
    )


def same_training(other: Path, m: list[dict]) -> bool | None:
    """Whether run ``other`` has the training returns of metrics ``m`` at every iteration (None: not here)."""
    if not (other / "metrics.jsonl").is_file():
        return None
    return bool([x["train_return"] for x in metrics(other)] == [x["train_return"] for x in m])


def paired_returns(new: dict, old: dict, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """The val returns of two evaluations of ``seed``, checked to be on the same resets."""
    if new["reset_seeds"] != old["reset_seeds"]:
        raise SystemExit(f"seed {seed}: different val resets")
    return np.asarray(new["returns"], float), np.asarray(old["returns"], float)


def kept(evals: list[list[float]]) -> tuple[int, float]:
    """The iteration ``policy.pt`` holds among selection evaluations ``[iteration, score]`` (the first best
    score: the loop keeps only a strictly better one) and its score."""
    it, score = max(evals, key=lambda e: e[1])
    return int(it), float(score)


def _pooled(
    rows: list[dict], new_returns: list[np.ndarray], old_returns: list[np.ndarray], seeds: tuple[int, ...]
) -> tuple[float, float | None, float | None, list[int], bool]:
    """Both rules' common step: the pooled paired difference new − old with its 95 % interval, the seeds of
    ``rows`` and whether they are the registered ``seeds``."""
    if not rows:
        raise SystemExit("no finished run")
    # "task_error_mean" is the helper's name for a plain mean statistic; the sign is ours (higher is better)
    d = paired_difference(np.concatenate(new_returns), np.concatenate(old_returns), "task_error_mean")
    lo, hi = d["ci95"]
    got = [r["seed"] for r in rows]
    return d["difference"], lo, hi, got, got == list(seeds)


def not_worse(
    rows: list[dict],
    new_returns: list[np.ndarray],
    old_returns: list[np.ndarray],
    *,
    seeds: tuple[int, ...],
    max_lower: int,
    new: str,
    old: str,
    label: str,
) -> dict:
    """The rule (module docstring) on per-seed ``rows`` (each with ``seed`` and ``difference`` = new − old)
    and the seeds' val returns in the same order; ``label`` names the difference in ``why``. Returns the
    summary's fields: ``per_seed``, ``pooled_difference``, ``pooled_ci95``, ``lower_on``, ``choice``, ``why``."""
    diff, lo, hi, got, complete = _pooled(rows, new_returns, old_returns, seeds)
    lower = sum(r["difference"] < 0 for r in rows)
    worse = (hi is not None and hi < 0) or lower >= max_lower
    why = (
        f"{label} pooled {diff:+.2f} [{lo:+.2f}, {hi:+.2f}] (worse only if wholly below 0); "
        f"lower on {lower} of {len(rows)} seeds (worse if >= {max_lower})"
        + ("" if complete else f"; seeds {got}, not the registered {list(seeds)}")
    )
    return {
        "per_seed": rows,
        "pooled_difference": diff,
        "pooled_ci95": [lo, hi],
        "lower_on": lower,
        "choice": new if complete and not worse else old,
        "why": why,
    }


def better(
    rows: list[dict],
    new_returns: list[np.ndarray],
    old_returns: list[np.ndarray],
    *,
    seeds: tuple[int, ...],
    min_higher: int,
    new: object,
    old: object,
    label: str,
) -> dict:
    """The registered "better" rule: ``new`` replaces ``old`` only if it is higher on at least ``min_higher``
    of the registered ``seeds`` (``rows``: per seed, ``seed`` and ``difference`` = new − old) **and** the 95 %
    percentile-bootstrap interval of the pooled paired difference (episodes paired by seed and val reset,
    10,000 resamples) lies wholly above 0; with fewer seeds than registered, ``old`` stays. ``label`` names
    the difference in ``why`` (e.g. ``"200 − 60"``: ``"200 higher on …; pooled 200 − 60 …"``). Returns the
    summary's fields: ``seeds``, ``per_seed``, ``pooled_difference``, ``pooled_ci95``, ``higher_on``,
    ``choice``, ``why``."""
    diff, lo, hi, got, complete = _pooled(rows, new_returns, old_returns, seeds)
    higher = sum(r["difference"] > 0 for r in rows)
    adopt = complete and higher >= min_higher and lo is not None and lo > 0
    why = (
        f"{label.split(' − ')[0]} higher on {higher} of {len(rows)} seeds (rule: >= {min_higher} of "
        f"{len(seeds)}); pooled {label} {diff:+.2f} [{lo:+.2f}, {hi:+.2f}] (rule: wholly above 0)"
        + ("" if complete else f"; seeds {got}, not the registered {list(seeds)}")
    )
    return {
        "seeds": got,
        "per_seed": rows,
        "pooled_difference": diff,
        "pooled_ci95": [lo, hi],
        "higher_on": higher,
        "choice": new if adopt else old,
        "why": why,
    }
