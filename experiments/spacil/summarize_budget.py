"""GAIL's Reacher budget, 60 against 200 iterations on unreported seeds, on val (docs/TUNING.md, "GAIL's
Reacher budget, a choice on four seeds"): applies the rule registered there.

    python experiments/spacil/summarize_budget.py runs/gen --out docs/tuning/gail-reacher-budget

Reads ``<folder>/reacher-gail-<60|200>it-seed<S>.json`` (the committed val evaluations of earlier seeds) and
``<runs>/reacher-gail-<60|200>it-seed<S>/eval-val-final.json`` (new runs; copied into ``--out`` with their
``config.json`` and selection evaluations). Rule: 200 iterations are adopted only if their val return is higher
than 60's on at least 3 of the 4 seeds and the 95 % percentile-bootstrap interval of the mean paired
difference 200 − 60 (episodes paired by seed and val reset, pooled over the seeds, 10,000 resamples,
``smoothpolicy.evaluation.stats.paired_difference``) lies wholly above 0. J is reported, not used. Writes
``summary.json`` and ``report.md`` in ``--out``.
"""

from __future__ import annotations

import argparse
import json
import re
import shutil
from pathlib import Path

import numpy as np
from screening import better

from smoothpolicy.runio import atomic_write_bytes, atomic_write_json

NAME = re.compile(r"^reacher-gail-(?P<it>60|200)it-seed(?P<seed>\d+)$")
SEEDS = (10, 11, 12, 13)
BUDGETS = (60, 200)
MIN_HIGHER = 3


def _check(rec: dict, where: Path, it: int, seed: int) -> dict:
    if rec.get("split") != "val" or int(rec.get("seed", -1)) != seed or int(rec.get("iterations", -1)) != it:
        raise SystemExit(
            f"{where}: split {rec.get('split')!r}, seed {rec.get('seed')}, iterations {rec.get('iterations')}; "
            f"expected val, {seed}, {it}"
        )
    return rec


def selection(run: Path) -> dict:
    """The selection evaluations ``[[iteration, return], ...]`` and the last policy std of a run folder."""
    evals, std = [], None
    for line in (run / "metrics.jsonl").read_text().splitlines():
        m = json.loads(line)
        r = m.get("eval_return")
        if r is not None and np.isfinite(r):
            evals.append([int(m["iteration"]), float(r)])
        std = m.get("policy_std", std)
    return {"selection_evaluations": evals, "policy_std_last": std}


def load(runs: Path, out: Path) -> dict[int, dict[int, dict]]:
    """``{iterations: {seed: val record}}``; new runs under ``runs`` are copied into ``out``."""
    recs: dict[int, dict[int, dict]] = {b: {} for b in BUDGETS}
    for f in sorted(out.glob("reacher-gail-*it-seed*.json")):
        m = NAME.match(f.stem)
        if m:
            it, seed = int(m["it"]), int(m["seed"])
            recs[it][seed] = _check(json.loads(f.read_text()), f, it, seed)
    sel_path = out / "selection.json"
    sel = json.loads(sel_path.read_text()) if sel_path.is_file() else {}
    for d in sorted(p for p in runs.iterdir() if p.is_dir()):
        m = NAME.match(d.name)
        f = d / "eval-val-final.json"
        if not m or not f.is_file():
            continue
        it, seed = int(m["it"]), int(m["seed"])
        if seed in recs[it]:
            continue  # committed already
        recs[it][seed] = _check(json.loads(f.read_text()), f, it, seed)
        shutil.copyfile(f, out / f"{d.name}.json")
        shutil.copyfile(d / "config.json", out / f"{d.name}-config.json")
        sel[f"{it}it-seed{seed}"] = selection(d)
    atomic_write_json(sel_path, sel)
    return recs


def decide(recs: dict[int, dict[int, dict]]) -> dict:
    """The registered rule (module docstring) on the seeds with both budgets."""
    seeds = sorted(set(recs[60]) & set(recs[200]))
    per_seed = []
    a_all, b_all = [], []
    for s in seeds:
        a, b = recs[200][s], recs[60][s]
        if a["reset_seeds"] != b["reset_seeds"]:
            raise SystemExit(f"seed {s}: the two budgets were evaluated on different val resets")
        ra, rb = np.asarray(a["returns"], float), np.asarray(b["returns"], float)
        a_all.append(ra)
        b_all.append(rb)
        per_seed.append(
            {
                "seed": s,
                "return_60": float(rb.mean()),
                "return_200": float(ra.mean()),
                "difference": float((ra - rb).mean()),
                "J_60": b.get("J"),
                "J_200": a.get("J"),
            }
        )
    if not seeds:
        return {"seeds": [], "choice": 60, "why": "no seed finished with both budgets"}
    return better(
        per_seed, a_all, b_all, seeds=SEEDS, min_higher=MIN_HIGHER, new=200, old=60, label="200 − 60"
    )


def report(dec: dict) -> str:
    lines = [
        "# GAIL's Reacher budget: 60 against 200 iterations, seeds 10–13, val",
        "",
        "`python experiments/spacil/summarize_budget.py runs/gen --out docs/tuning/gail-reacher-budget`; the "
        'rule of docs/TUNING.md ("GAIL\'s Reacher budget, a choice on four seeds"). Val return over 100 '
        "episodes; the difference paired by val reset.",
        "",
        "| seed | 60 iterations | 200 iterations | 200 − 60 | J at 60 | J at 200 |",
        "|---|---|---|---|---|---|",
    ]
    for p in dec.get("per_seed", []):
        lines.append(
            f"| {p['seed']} | {p['return_60']:.2f} | {p['return_200']:.2f} | {p['difference']:+.2f} "
            f"| {p['J_60']:.3g} | {p['J_200']:.3g} |"
        )
    lines += ["", f"**Choice: {dec['choice']} iterations** ({dec['why']}).", ""]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, help="folder of the new runs (reacher-gail-<60|200>it-seed<S>/)")
    ap.add_argument(
        "--out", type=Path, required=True, help="the committed folder (earlier seeds' evaluations)"
    )
    args = ap.parse_args()
    recs = load(args.runs, args.out)
    dec = decide(recs)
    atomic_write_json(args.out / "summary.json", dec)
    atomic_write_bytes(args.out / "report.md", report(dec).encode())
    print(report(dec))


if __name__ == "__main__":
    main()
