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
from pathlib import Path

from screening import kept, not_worse, paired_returns, same_training, selection_run, val_record

from smoothpolicy.runio import atomic_write_bytes, atomic_write_json

SEEDS = (10, 11, 12, 13)
PER_ITERATION = Path("docs/tuning/gail-reacher-selection")
MAX_LOWER = 3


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
        if not (run / "eval-val-final.json").is_file():
            continue
        common, m, evals = selection_run(run, s, args.out)
        per_it = val_record(PER_ITERATION / f"reacher-gail-sel20-seed{s}.json", s)
        if common["selection_resets"] != [1_000_000, 1_000_019]:
            raise SystemExit(f"{run}: not chosen on the common resets 10⁶ … 10⁶ + 19")
        kept_c, score_c = kept(evals)
        kept_p, score_p = kept(per_iteration_selection[f"sel20-seed{s}"]["selection_evaluations"])
        selection[f"crn20-seed{s}"] = {"selection_evaluations": evals, "kept_iteration": kept_c}
        if (same_s := same_training(args.runs / f"reacher-gail-sel20-seed{s}", m)) is not None:
            same[s] = same_s
        ra, rb = paired_returns(common, per_it, s)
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
    summary = not_worse(
        rows,
        a_all,
        b_all,
        seeds=SEEDS,
        max_lower=MAX_LOWER,
        new="common",
        old="per_iteration",
        label="common − per-iteration",
    )
    summary["same_training"] = same
    choice, why = summary["choice"], summary["why"]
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
