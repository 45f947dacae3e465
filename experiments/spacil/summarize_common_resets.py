"""GAIL's model selection on Reacher on common resets (every evaluated iterate scored on the resets 10⁶ + k)
against the paper's selection on per-iteration resets (10⁶ + 1000 · iteration + k), both every iteration × 20
episodes at 200 iterations, on unreported seeds, on val (docs/TUNING.md, "GAIL's model selection on common
resets, Reacher"): applies the rule registered there.

    python experiments/spacil/summarize_common_resets.py runs/gen --out docs/tuning/gail-reacher-common-resets

Reads the common-reset runs from ``<runs>/reacher-gail-crn20-seed<S>/`` (val evaluation, config and every
iteration's selection evaluation, copied into ``--out``) and the per-iteration runs' committed val evaluations
and selection evaluations from ``docs/tuning/gail-reacher-selection/``. Rule: common resets are adopted unless
the 95 % percentile-bootstrap interval of the pooled paired difference common − per-iteration (episodes paired
by seed and val reset, 10,000 resamples, ``smoothpolicy.evaluation.stats.paired_difference``) lies wholly
below 0, or it is lower on 3 or more of the 4 seeds. Also reports each run's kept iteration and optimism (the
kept iterate's selection score − its val return) and checks that the training is the same under both
(training returns of ``<runs>/reacher-gail-sel20-seed<S>/metrics.jsonl``, where present).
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
PER_ITERATION = Path("docs/tuning/gail-reacher-selection")
MAX_LOWER = 3


def _val(f: Path, seed: int) -> dict:
    rec = json.loads(f.read_text())
    if rec.get("split") != "val" or int(rec.get("seed", -1)) != seed or int(rec.get("iterations", -1)) != 200:
        raise SystemExit(f"{f}: not a val evaluation of a 200-iteration run of seed {seed}")
    return rec


def _metrics(run: Path) -> list[dict]:
    return [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]


def _kept(evals: list[list[float]]) -> tuple[int, float]:
    """The iteration policy.pt holds (the first best score: the loop keeps a strictly better one) and its score."""
    it, score = max(evals, key=lambda e: e[1])
    return int(it), float(score)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    per_iteration_selection = json.loads((PER_ITERATION / "selection.json").read_text())
    rows, a_all, b_all, same, selection = [], [], [], {}, {}
    for s in SEEDS:
        run = args.runs / f"reacher-gail-crn20-seed{s}"
        f = run / "eval-val-final.json"
        if not f.is_file():
            continue
        common = _val(f, s)
        per_it = _val(PER_ITERATION / f"reacher-gail-sel20-seed{s}.json", s)
        if common["selection_resets"] != [1_000_000, 1_000_019]:
            raise SystemExit(f"{f}: not chosen on the common resets 10⁶ … 10⁶ + 19")
        if common["reset_seeds"] != per_it["reset_seeds"]:
            raise SystemExit(f"seed {s}: different val resets")
        shutil.copyfile(f, args.out / f"{run.name}.json")
        shutil.copyfile(run / "config.json", args.out / f"{run.name}-config.json")
        m = _metrics(run)
        evals = [[int(x["iteration"]), float(x["eval_return"])] for x in m if np.isfinite(x["eval_return"])]
        kept_c, score_c = _kept(evals)
        kept_p, score_p = _kept(per_iteration_selection[f"sel20-seed{s}"]["selection_evaluations"])
        selection[f"crn20-seed{s}"] = {"selection_evaluations": evals, "kept_iteration": kept_c}
        prun = args.runs / f"reacher-gail-sel20-seed{s}"
        if (prun / "metrics.jsonl").is_file():
            same[s] = bool([x["train_return"] for x in _metrics(prun)] == [x["train_return"] for x in m])
        ra, rb = np.asarray(common["returns"], float), np.asarray(per_it["returns"], float)
        a_all.append(ra)
        b_all.append(rb)
        rows.append(
            {
                "seed": s,
                "return_per_iteration": float(rb.mean()),
                "return_common": float(ra.mean()),
                "difference": float((ra - rb).mean()),
                "kept_iteration_per_iteration": kept_p,
                "kept_iteration_common": kept_c,
                "optimism_per_iteration": score_p - float(rb.mean()),
                "optimism_common": score_c - float(ra.mean()),
                "J_per_iteration": per_it["J"],
                "J_common": common["J"],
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
    choice = "common" if complete and not worse else "per_iteration"
    why = (
        f"common − per-iteration pooled {d['difference']:+.2f} [{lo:+.2f}, {hi:+.2f}] (worse only if wholly "
        f"below 0); lower on {lower} of {len(rows)} seeds (worse if >= {MAX_LOWER})"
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
        "# GAIL's model selection on Reacher: common resets against per-iteration resets (every iteration, 20 episodes)",
        "",
        "`python experiments/spacil/summarize_common_resets.py runs/gen --out docs/tuning/gail-reacher-common-resets`; "
        "200 iterations, val return over 100 episodes, the difference paired by val reset; optimism = the kept "
        "iterate's selection score − its val return.",
        "",
        "| seed | per-iteration (kept iteration, optimism) | common (kept iteration, optimism) | common − per-iteration "
        "| J per-iteration / common |",
        "|---|---|---|---|---|",
        *(
            f"| {r['seed']} | {r['return_per_iteration']:.2f} ({r['kept_iteration_per_iteration']}, "
            f"{r['optimism_per_iteration']:+.2f}) | {r['return_common']:.2f} ({r['kept_iteration_common']}, "
            f"{r['optimism_common']:+.2f}) | {r['difference']:+.2f} "
            f"| {r['J_per_iteration']:.3g} / {r['J_common']:.3g} |"
            for r in rows
        ),
        "",
        f"Training identical under both (training returns equal, where the per-iteration run is here): {same}.",
        "",
        f"**Choice: {choice} resets** ({why}).",
        "",
    ]
    atomic_write_bytes(args.out / "report.md", "\n".join(lines).encode())
    print("\n".join(lines))


if __name__ == "__main__":
    main()
