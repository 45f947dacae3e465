"""GAIL's generator on Hopper, quick against quick + ``SB3_MATCHING`` on unreported seeds, on val
(docs/TUNING.md, "GAIL's generator on Hopper"): applies the rule registered there before the runs started.

    python experiments/spacil/summarize_generator.py runs/gen --out docs/tuning/gail-generator

Reads ``<root>/hopper-gail-<quick|sb3m>-seed<S>/eval-val-final.json``. The return difference sb3m − quick is
paired episode by episode (same seed, same val reset), pooled over the seeds both generators finished, with
the project's percentile bootstrap (``smoothpolicy.evaluation.stats.paired_difference``, 10,000 resamples).
J is one number per seed (reported, not used).
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import numpy as np

from smoothpolicy.evaluation.stats import paired_difference
from smoothpolicy.runio import atomic_write_bytes, atomic_write_json

NAME = re.compile(r"^(?P<env>[a-z0-9]+)-gail-(?P<gen>quick|sb3m)-seed(?P<seed>\d+)$")


def load(root: Path) -> dict[str, dict[int, dict]]:
    """``{"quick" | "sb3m": {seed: val record}}`` of the finished Hopper runs under ``root``."""
    out: dict[str, dict[int, dict]] = {"quick": {}, "sb3m": {}}
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        m = NAME.match(d.name)
        f = d / "eval-val-final.json"
        if not m or m["env"] != "hopper" or not f.is_file():
            continue
        rec = json.loads(f.read_text())
        if rec.get("split") != "val":
            raise SystemExit(f"{f}: split {rec.get('split')!r}, expected val")
        out[m["gen"]][int(m["seed"])] = rec
    return out


def decide(runs: dict[str, dict[int, dict]]) -> dict:
    """The registered rule: sb3m preferred only if higher on every seed and the pooled paired interval > 0."""
    seeds = sorted(set(runs["quick"]) & set(runs["sb3m"]))
    if not seeds:
        return {"seeds": [], "choice": "quick", "why": "no seed finished with both generators"}
    a = np.concatenate([np.asarray(runs["sb3m"][s]["returns"], float) for s in seeds])
    b = np.concatenate([np.asarray(runs["quick"][s]["returns"], float) for s in seeds])
    # "task_error_mean" is the helper's name for a plain mean statistic; the sign is ours (higher is better)
    diff = paired_difference(a, b, "task_error_mean")
    lo, hi = diff["ci95"]
    higher_everywhere = all(runs["sb3m"][s]["return_mean"] > runs["quick"][s]["return_mean"] for s in seeds)
    above = lo is not None and lo > 0
    prefer = higher_everywhere and above and len(seeds) == 2
    why = (
        "higher on both seeds and the paired interval above 0"
        if prefer
        else "not higher on every seed"
        if not higher_everywhere
        else "the paired interval does not lie above 0"
        if not above
        else "fewer than the two registered seeds"
    )
    per = {
        g: {
            str(s): {k: runs[g][s].get(k) for k in ("return_mean", "return_std", "length_mean", "J", "J_raw")}
            for s in seeds
        }
        for g in ("quick", "sb3m")
    }
    return {
        "seeds": seeds,
        "per_seed": per,
        "return_mean": {"quick": float(b.mean()), "sb3m": float(a.mean())},
        "difference": diff["difference"],
        "difference_ci95": [lo, hi],
        "choice": "sb3m" if prefer else "quick",
        "why": why,
    }


def markdown(res: dict) -> str:
    lines = [
        "# GAIL's generator on Hopper-v5: quick against quick + SB3_MATCHING (val split, unreported seeds)",
        "",
        "Rule (docs/TUNING.md, registered before the runs started): SB3_MATCHING preferred only if GAIL's val",
        "return with it is higher on both seeds and the paired difference (pooled over seeds × 100 episodes,",
        "paired by seed and reset, 95 % percentile bootstrap, 10,000 resamples) lies wholly above 0.",
        "",
        "| seed | quick: return (length) | quick: J | sb3m: return (length) | sb3m: J |",
        "|---|---|---|---|---|",
    ]
    for s in res["seeds"]:
        q, m = res["per_seed"]["quick"][str(s)], res["per_seed"]["sb3m"][str(s)]
        lines.append(
            f"| {s} | {q['return_mean']:.1f} ({q['length_mean']:.0f}) | {q['J']:.3g} | "
            f"{m['return_mean']:.1f} ({m['length_mean']:.0f}) | {m['J']:.3g} |"
        )
    if res["seeds"]:
        lo, hi = res["difference_ci95"]
        lines += [
            "",
            f"Pooled: quick {res['return_mean']['quick']:.1f}, sb3m {res['return_mean']['sb3m']:.1f}; "
            f"sb3m − quick {res['difference']:+.1f} [{lo:+.1f}, {hi:+.1f}].",
        ]
    lines += ["", f"**Preferred: {res['choice']}** ({res['why']}).", ""]
    return "\n".join(lines)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    res = decide(load(args.root))
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(args.out / "summary.json", res)
    atomic_write_bytes(args.out / "report.md", (markdown(res) + "\n").encode())
    print(markdown(res))


if __name__ == "__main__":
    main()
