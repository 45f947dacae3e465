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
from pathlib import Path

from screening import not_worse, paired_returns, same_training, selection_run, val_record

from smoothpolicy.runio import atomic_write_bytes, atomic_write_json

SEEDS = (10, 11, 12, 13)
QUICK = Path("docs/tuning/gail-reacher-budget")
MAX_LOWER = 3


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    rows, a_all, b_all, same, selection = [], [], [], {}, {}
    for s in SEEDS:
        run = args.runs / f"reacher-gail-sel20-seed{s}"
        if not (run / "eval-val-final.json").is_file():
            continue
        paper, m, evals = selection_run(run, s, args.out)
        quick = val_record(QUICK / f"reacher-gail-200it-seed{s}.json", s)
        best = max(evals, key=lambda e: e[1])
        selection[f"sel20-seed{s}"] = {"selection_evaluations": evals, "kept_iteration": best[0]}
        if (same_s := same_training(args.runs / f"reacher-gail-200it-seed{s}", m)) is not None:
            same[s] = same_s
        ra, rb = paired_returns(paper, quick, s)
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
    summary = not_worse(
        rows, a_all, b_all, seeds=SEEDS, max_lower=MAX_LOWER, new="paper", old="quick", label="paper − quick"
    )
    summary["same_training"] = same
    choice, why = summary["choice"], summary["why"]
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
