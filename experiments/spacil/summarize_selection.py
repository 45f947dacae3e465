"""GAIL's model selection on Reacher, the paper's (every iteration, 20 episodes) against the quick preset's
(every 5 iterations, 5 episodes), at 200 iterations on unreported seeds, on val (docs/TUNING.md, "GAIL's
model selection on Reacher"): applies the rule registered there.

    python experiments/spacil/summarize_selection.py runs/gen --out docs/tuning/gail-reacher-selection

Reads the quick selection's val evaluations from ``docs/tuning/gail-reacher-budget/reacher-gail-200it-seed<S>.json``
and the paper selection's from ``<runs>/reacher-gail-sel20-seed<S>/eval-val-final.json`` (copied into ``--out``
with their config and selection evaluations). Rule: the paper's selection is adopted unless the 95 %
percentile-bootstrap interval of the pooled paired difference paper − quick (episodes paired by seed and val
reset, 10,000 resamples, ``smoothpolicy.evaluation.stats.paired_difference``) lies wholly below 0, or it is
lower on 3 or more of the 4 seeds. Also checks that the training itself is the same under both selections
where the quick run's metrics are here (``<runs>/reacher-gail-200it-seed<S>/metrics.jsonl``).
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import numpy as np

from smoothpolicy.evaluation.stats import paired_difference
from smoothpolicy.runio import atomic_write_bytes, atomic_write_json

SEEDS = (10, 11, 12, 13)
QUICK = Path("docs/tuning/gail-reacher-budget")
MAX_LOWER = 3


def _val(f: Path, seed: int) -> dict:
    rec = json.loads(f.read_text())
    if rec.get("split") != "val" or int(rec.get("seed", -1)) != seed or int(rec.get("iterations", -1)) != 200:
        raise SystemExit(f"{f}: not a val evaluation of a 200-iteration run of seed {seed}")
    return rec


def _metrics(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rows, a_all, b_all, same, selection = [], [], [], {}, {}
    for s in SEEDS:
        run = args.runs / f"reacher-gail-sel20-seed{s}"
        f = run / "eval-val-final.json"
        if not f.is_file():
            continue
        paper = _val(f, s)
        quick = _val(QUICK / f"reacher-gail-200it-seed{s}.json", s)
        shutil.copyfile(f, args.out / f"{run.name}.json")
        shutil.copyfile(run / "config.json", args.out / f"{run.name}-config.json")
        m = _metrics(run)
        evals = [[int(x["iteration"]), float(x["eval_return"])] for x in m if np.isfinite(x["eval_return"])]
        best = max(evals, key=lambda e: e[1])
        selection[f"sel20-seed{s}"] = {"selection_evaluations": evals, "kept_iteration": best[0]}
        qrun = args.runs / f"reacher-gail-200it-seed{s}"
        if (qrun / "metrics.jsonl").is_file():
            qa = [x["train_return"] for x in _metrics(qrun)]
            same[s] = bool(qa == [x["train_return"] for x in m])
        if paper["reset_seeds"] != quick["reset_seeds"]:
            raise SystemExit(f"seed {s}: different val resets")
        ra, rb = np.asarray(paper["returns"], float), np.asarray(quick["returns"], float)
        a_all.append(ra)
        b_all.append(rb)
        rows.append(
            {
                "seed": s,
                "return_quick": float(rb.mean()),
                "return_paper": float(ra.mean()),
                "difference": float((ra - rb).mean()),
                "J_quick": quick["J"],
                "J_paper": paper["J"],
                "kept_iteration_paper": best[0],
            }
        )
    if not rows:
        raise SystemExit("no finished run")
    # "task_error_mean" is the helper's name for a plain mean statistic; the sign is ours (higher is better)
    d = paired_difference(np.concatenate(a_all), np.concatenate(b_all), "task_error_mean")
    lo, hi = d["ci95"]
    lower = sum(r["difference"] < 0 for r in rows)
    complete = [r["seed"] for r in rows] == list(SEEDS)
    worse = (hi is not None and hi < 0) or lower >= MAX_LOWER
    choice = "paper" if complete and not worse else "quick"
    why = (
        f"paper − quick pooled {d['difference']:+.2f} [{lo:+.2f}, {hi:+.2f}] (worse only if wholly below 0); "
        f"lower on {lower} of {len(rows)} seeds (worse if >= {MAX_LOWER})"
        + ("" if complete else f"; seeds {[r['seed'] for r in rows]}, not the registered {list(SEEDS)}")
    )
    summary = {
        "per_seed": rows,
        "pooled_difference": d["difference"],
        "pooled_ci95": [lo, hi],
        "lower_on": lower,
        "same_training": same,
        "choice": choice,
        "why": why,
    }
    atomic_write_json(args.out / "summary.json", summary)
    atomic_write_json(args.out / "selection.json", selection)
    lines = [
        "# GAIL's model selection on Reacher: the paper's (every iteration, 20 episodes) against quick's (every 5, 5)",
        "",
        "`python experiments/spacil/summarize_selection.py runs/gen --out docs/tuning/gail-reacher-selection`; "
        "200 iterations, val return over 100 episodes, the difference paired by val reset.",
        "",
        "| seed | quick selection | paper selection (kept iteration) | paper − quick | J quick / paper |",
        "|---|---|---|---|---|",
        *(
            f"| {r['seed']} | {r['return_quick']:.2f} | {r['return_paper']:.2f} ({r['kept_iteration_paper']}) "
            f"| {r['difference']:+.2f} | {r['J_quick']:.3g} / {r['J_paper']:.3g} |"
            for r in rows
        ),
        "",
        f"Training identical under both selections (training returns equal, where the quick run is here): {same}.",
        "",
        f"**Choice: the {choice} selection** ({why}).",
        "",
    ]
    atomic_write_bytes(args.out / "report.md", "\n".join(lines).encode())
    print("\n".join(lines))


if __name__ == "__main__":
    main()
