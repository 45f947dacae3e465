"""GAIL's generator, quick against quick + ``SB3_MATCHING`` on unreported seeds, on val (docs/TUNING.md,
"GAIL's generator on Hopper"; Reacher added before its runs): applies the rules registered there.

    python experiments/spacil/summarize_generator.py runs/gen --out docs/tuning/gail-generator

Reads ``<root>/<env>-gail-<quick|sb3m>-seed<S>/eval-val-final.json`` (env: hopper, reacher). Hopper:
sb3m preferred only if higher on both seeds and the paired interval lies above 0. Reacher (its GAIL already
meets issue 17's 0.8): sb3m acceptable unless the paired interval lies wholly below 0. A switch needs both. The return difference sb3m − quick is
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


ENVS = ("hopper", "reacher")


def load(root: Path) -> dict[str, dict[str, dict[int, dict]]]:
    """``{env: {"quick" | "sb3m": {seed: val record}}}`` of the finished runs under ``root``."""
    out: dict[str, dict[str, dict[int, dict]]] = {e: {"quick": {}, "sb3m": {}} for e in ENVS}
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        m = NAME.match(d.name)
        f = d / "eval-val-final.json"
        if not m or m["env"] not in ENVS or not f.is_file():
            continue
        rec = json.loads(f.read_text())
        if rec.get("split") != "val":
            raise SystemExit(f"{f}: split {rec.get('split')!r}, expected val")
        out[m["env"]][m["gen"]][int(m["seed"])] = rec
    return out


def decide(env: str, runs: dict[str, dict[int, dict]]) -> dict:
    """One environment's registered rule (module docstring) on its runs."""
    seeds = sorted(set(runs["quick"]) & set(runs["sb3m"]))
    if not seeds:
        return {"env": env, "seeds": [], "choice": "quick", "why": "no seed finished with both generators"}
    a = np.concatenate([np.asarray(runs["sb3m"][s]["returns"], float) for s in seeds])
    b = np.concatenate([np.asarray(runs["quick"][s]["returns"], float) for s in seeds])
    # "task_error_mean" is the helper's name for a plain mean statistic; the sign is ours (higher is better)
    diff = paired_difference(a, b, "task_error_mean")
    lo, hi = diff["ci95"]
    if len(seeds) < 2:
        prefer, why = False, "fewer than the two registered seeds"
    elif env == "reacher":
        below = hi is not None and hi < 0
        prefer = not below
        why = "the paired interval lies wholly below 0" if below else "not significantly below quick"
    else:
        higher_everywhere = all(
            runs["sb3m"][s]["return_mean"] > runs["quick"][s]["return_mean"] for s in seeds
        )
        above = lo is not None and lo > 0
        prefer = higher_everywhere and above
        why = (
            "higher on both seeds and the paired interval above 0"
            if prefer
            else "not higher on every seed"
            if not higher_everywhere
            else "the paired interval does not lie above 0"
        )
    per = {
        g: {
            str(s): {k: runs[g][s].get(k) for k in ("return_mean", "return_std", "length_mean", "J", "J_raw")}
            for s in seeds
        }
        for g in ("quick", "sb3m")
    }
    return {
        "env": env,
        "seeds": seeds,
        "per_seed": per,
        "return_mean": {"quick": float(b.mean()), "sb3m": float(a.mean())},
        "difference": diff["difference"],
        "difference_ci95": [lo, hi],
        "choice": "sb3m" if prefer else "quick",
        "why": why,
    }


def markdown(results: list[dict]) -> str:
    lines = [
        "# GAIL's generator: quick against quick + SB3_MATCHING (sb3m; val split, unreported seeds 10, 11)",
        "",
        "Rules (docs/TUNING.md, registered before the runs started): on Hopper sb3m is preferred only if GAIL's",
        "val return with it is higher on both seeds and the paired difference (pooled over seeds × 100 episodes,",
        "paired by seed and reset, 95 % percentile bootstrap, 10,000 resamples) lies wholly above 0; on Reacher",
        "it must not lie wholly below 0. A switch needs both.",
        "",
    ]
    for res in results:
        lines += _env_md(res)
    ok = {r["env"]: r["choice"] == "sb3m" for r in results}
    switch = all(ok.get(e, False) for e in ENVS)
    lines += [
        f"**Switch the generator: {'yes' if switch else 'no'}** ("
        + ", ".join(f"{r['env']}: {r['choice']}" for r in results)
        + ").",
        "",
    ]
    return "\n".join(lines)


def _env_md(res: dict) -> list[str]:
    lines = [
        f"## {res['env']}",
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
    lines += ["", f"Preferred on {res['env']}: **{res['choice']}** ({res['why']}).", ""]
    return lines


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    res = [decide(env, runs) for env, runs in load(args.root).items()]
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(args.out / "summary.json", res)
    atomic_write_bytes(args.out / "report.md", (markdown(res) + "\n").encode())
    print(markdown(res))


if __name__ == "__main__":
    main()
