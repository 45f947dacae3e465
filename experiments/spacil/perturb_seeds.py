"""Table 4 over training seeds from run folders that `reproduce` did not train (issue 17 item 6).

`reproduce spacil-perturb` writes these tables for the runs it trained itself; SPaCIL arms trained with
`train spacil` directly (a new λ on the reported seeds, e.g. `runs/reproduce/spacil-table1-l3000/quick/`) have
no step records, so this reads their `perturb-check --j-states clean` files (``RUN/eval-perturb-clean.json``,
``RUN/eval-perturb-relative-clean.json``) and summarizes them over the seeds with
`smoothpolicy.evaluation.perturbation_over_seeds` (per level the mean and 95 % bootstrap interval over seeds,
and J at the level over J at noise 0 paired by seed):

    python experiments/spacil/perturb_seeds.py runs/reproduce/spacil-table1-l3000/quick/hopper-spacil-seed{5,6,7,8,9} \\
        --out docs/reproduce/spacil-perturb-quick-hopper-l3000 --title "Hopper-v5, SPaCIL (3000, 1)"

Writes OUT/report.md, OUT/summary.json and copies every file read to OUT/evals/RUNNAME-perturb[-relative]-clean.json.
A run folder without the files of a scale is named and the script exits with code 2 before writing anything.
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

from smoothpolicy.evaluation import perturbation_over_seeds
from smoothpolicy.reproduce.summary import perturb_seeds_header, perturb_seeds_row
from smoothpolicy.runio import atomic_write_bytes, atomic_write_json

SCALES = {"absolute": "eval-perturb-clean.json", "relative": "eval-perturb-relative-clean.json"}
_SEED = re.compile(r"seed(\d+)$")


def _seed_of(run: Path) -> int:
    return int(_SEED.search(run.name).group(1))


def table(summary: dict, n_seeds: int) -> list[str]:
    """Markdown rows of one scale's summary (the layout of `reproduce spacil-perturb`'s five-seed tables)."""
    return perturb_seeds_header(summary["noise_scale"]) + [
        perturb_seeds_row(lv, n_seeds) for lv in summary["levels"]
    ]


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("runs", nargs="+", type=Path, help="run folders, one per training seed (…-seedN)")
    ap.add_argument("--out", type=Path, required=True, help="report folder")
    ap.add_argument("--title", default="SPaCIL runs", help="what the runs are, for the report's heading")
    args = ap.parse_args(argv)

    records: dict[str, dict[int, dict]] = {s: {} for s in SCALES}
    for run in args.runs:
        if _SEED.search(run.name) is None:
            ap.error(f"run folder {str(run)!r}: its name must end in seedN (the training seed)")
        for scale, name in SCALES.items():
            f = run / name
            if not f.is_file():
                ap.error(
                    f"run folder {str(run)!r} has no {name}: run `smoothpolicy perturb-check {run} --j-states clean"
                    + (" --noise-scale relative" if scale == "relative" else "")
                    + "` first"
                )
            rec = json.loads(f.read_text())
            if rec.get("j_states") != "clean":
                ap.error(f"{f}: j_states is {rec.get('j_states')!r}; this table needs 'clean'")
            records[scale][_seed_of(run)] = rec

    summaries = {scale: perturbation_over_seeds(recs) for scale, recs in records.items()}
    seeds = sorted(records["absolute"])
    lines = [
        f"# SPaCIL Table 4 over training seeds: {args.title}",
        "",
        f"Command: `python experiments/spacil/perturb_seeds.py {' '.join(map(str, args.runs))} --out {args.out}`  ",
        f"Seeds: {', '.join(map(str, seeds))}. Every level's J on the unperturbed policy's states (`perturb-check "
        "--j-states clean`, test split); mean [95 % bootstrap interval over training seeds]; 'J rises' only where "
        "the paired ratio to noise 0 lies above 1.",
        "",
        "**N(0, std²) on every parameter (the paper's):**",
        "",
        *table(summaries["absolute"], len(seeds)),
        "",
        "**Noise std of each weight/bias tensor = level × its RMS:**",
        "",
        *table(summaries["relative"], len(seeds)),
        "",
    ]
    evals = args.out / "evals"
    for scale, recs in records.items():
        for run in args.runs:
            suffix = "-perturb-relative-clean.json" if scale == "relative" else "-perturb-clean.json"
            atomic_write_json(evals / f"{run.name}{suffix}", recs[_seed_of(run)])
    atomic_write_json(args.out / "summary.json", summaries)
    atomic_write_bytes(args.out / "report.md", "\n".join(lines).encode())
    print(f"wrote {args.out / 'report.md'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
