"""Summarize the issue-13 kuka3 runs: precision per method, VERONICA vs BC, paired intervals.

Usage::

    python experiments/veronica/summarize_issue13.py --out docs/reproduce/issue13-kuka3-quick \\
        --method "VERONICA SAR=runs/reproduce/veronica-table1/quick/kuka3-sar-seed{0,1,2},runs/final/kuka3-sar-seed{3,4}" \\
        --method "BC SAR=runs/final/kuka3-bc-sar-seed{0..4}" --pair "VERONICA SAR:BC SAR"

Each ``--method NAME=FOLDERS`` lists run folders (comma-separated; shell braces expand first), one per
training seed, each holding ``eval-<disturbance>.json`` of the **test** split (``eval-val-…`` with ``--split val``) written by
``smoothpolicy evaluate`` with the same evaluation seed and episodes (so the starts and noise are paired
across methods and seeds). Per method and disturbance the episodes are pooled over seeds (concatenated) and
summarized with the library's percentile bootstrap (``smoothpolicy.evaluation.bootstrap_ci``, 10,000
resamples); each ``--pair A:B`` gets the paired difference of the mean and of the median task error
(``paired_difference``; "A is better" only when the interval lies below 0). Writes ``OUT/summary.json``
(every per-episode task error, failure flag and the starts' digest behind the table) and ``OUT/report.md``.
"""

from __future__ import annotations

import argparse
import hashlib
import json
from pathlib import Path

import numpy as np

from smoothpolicy.evaluation import bootstrap_ci, paired_difference
from smoothpolicy.runs import eval_file_name

DISTURBANCES = ("none", "sensor:0.01", "sensor:0.05", "transition:0.01", "mass:-0.25")


def slug(d: str) -> str:
    return d.replace(":", "_")


def load(folder: str, disturbance: str, split: str = "test") -> dict | None:
    path = Path(folder) / eval_file_name(slug(disturbance), split=split)
    if not path.exists():
        return None
    data = json.loads(path.read_text())
    if data.get("split") != split:
        raise SystemExit(f"{path} is not a {split}-split evaluation (split {data.get('split')!r}).")
    return data


def starts_digest(data: dict) -> str:
    return hashlib.sha256(
        json.dumps([data["episodes"]["x0"], data["episodes"]["goal"]]).encode()
    ).hexdigest()[:16]


def as_array(values: list) -> np.ndarray:
    return np.array([np.inf if v is None else float(v) for v in values])


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("--method", action="append", required=True, help="NAME=FOLDER,FOLDER,...")
    ap.add_argument("--pair", action="append", default=[], help="A:B (paired A − B)")
    ap.add_argument("--disturbances", default=",".join(DISTURBANCES))
    ap.add_argument("--out", required=True)
    ap.add_argument("--title", default="kuka3-reach quick", help="the report's heading (task and preset)")
    ap.add_argument("--split", default="test", help="test (reported numbers) or val (tuning, docs/TUNING.md)")
    args = ap.parse_args()
    methods = {}
    for spec in args.method:
        name, folders = spec.split("=", 1)
        methods[name] = [f for f in folders.split(",") if f]
    disturbances = args.disturbances.split(",")
    summary: dict = {"methods": {m: f for m, f in methods.items()}, "rows": {}, "pairs": {}}
    pooled: dict = {}
    for m, folders in methods.items():
        for d in disturbances:
            evals = [load(f, d, args.split) for f in folders]
            if any(e is None for e in evals):
                continue
            err = np.concatenate([as_array(e["episodes"]["task_error"]) for e in evals])  # diverged: inf
            failed = np.concatenate([np.asarray(e["episodes"]["failed"], dtype=bool) for e in evals])
            pooled[m, d] = (err, [starts_digest(e) for e in evals])
            finite = err[np.isfinite(err)]
            summary["rows"][f"{m}|{d}"] = {
                "seeds": len(evals),
                "episodes": int(err.size),
                "mean": float(np.mean(err)) if np.isfinite(err).all() else float("inf"),
                "mean_ci95": bootstrap_ci(err, "task_error_mean"),
                "median": float(np.median(err)),
                "median_ci95": bootstrap_ci(err, "task_error_median"),
                "worst": float(np.max(err)),
                "worst_per_seed": [float(np.max(as_array(e["episodes"]["task_error"]))) for e in evals],
                "median_per_seed": [float(np.median(as_array(e["episodes"]["task_error"]))) for e in evals],
                "failed": int(failed.sum()),
                "diverged": int((~np.isfinite(err)).sum()),
                "finite_mean": float(np.mean(finite)) if finite.size else None,
                "task_error": [None if not np.isfinite(v) else float(v) for v in err],
                "failed_flags": failed.astype(int).tolist(),
            }
    for spec in args.pair:
        a, b = spec.split(":")
        for d in disturbances:
            if (a, d) not in pooled or (b, d) not in pooled:
                continue
            (ea, sa), (eb, sb) = pooled[a, d], pooled[b, d]
            if sa != sb:
                raise SystemExit(f"{a} and {b} under {d} were not evaluated on the same starts; cannot pair.")
            summary["pairs"][f"{a}|{b}|{d}"] = {
                s: paired_difference(ea, eb, f"task_error_{s}") for s in ("mean", "median")
            }
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    lines = [f"# {args.title}: precision and VERONICA vs BC ({args.split} split)", ""]
    lines.append(
        "Per method and disturbance, episodes pooled over training seeds; 95 % percentile-bootstrap "
        "intervals (10,000 resamples). Task error in m; diverged roll-outs count as +inf."
    )
    lines += [
        "",
        "| method | disturbance | seeds | median [95 % CI] | mean [95 % CI] | worst | worst per seed | failed |",
        "|---|---|---|---|---|---|---|---|",
    ]
    fmt = lambda v: "inf" if v is None or not np.isfinite(v) else f"{v:.4f}"  # noqa: E731
    for key, r in summary["rows"].items():
        m, d = key.split("|")
        lines.append(
            f"| {m} | {d} | {r['seeds']} | {fmt(r['median'])} [{fmt(r['median_ci95'][0])}, {fmt(r['median_ci95'][1])}] "
            f"| {fmt(r['mean'])} [{fmt(r['mean_ci95'][0])}, {fmt(r['mean_ci95'][1])}] | {fmt(r['worst'])} "
            f"| {', '.join(fmt(w) for w in r['worst_per_seed'])} | {r['failed']}/{r['episodes']} |"
        )
    if summary["pairs"]:
        lines += [
            "",
            "## Paired differences (A − B; same starts, noise and seeds)",
            "",
            "| A | B | disturbance | Δ mean [95 % CI] | verdict | Δ median [95 % CI] | verdict |",
            "|---|---|---|---|---|---|---|",
        ]
        word = {"A": "A is better", "B": "B is better", "none": "no significant difference"}
        for key, p in summary["pairs"].items():
            a, b, d = key.split("|")
            pm, pd = p["mean"], p["median"]
            lines.append(
                f"| {a} | {b} | {d} | {fmt(pm['difference'])} [{fmt(pm['ci95'][0])}, {fmt(pm['ci95'][1])}] | "
                f"{word[pm['verdict']]} | {fmt(pd['difference'])} [{fmt(pd['ci95'][0])}, {fmt(pd['ci95'][1])}] | "
                f"{word[pd['verdict']]} |"
            )
    (out / "report.md").write_text("\n".join(lines) + "\n")
    print("\n".join(lines))


if __name__ == "__main__":
    main()
