"""The SPaCIL λ grid on unreported training seeds, on val (docs/TUNING.md, "SPaCIL λ1, λ2 on unreported
training seeds"): applies the rule written there before the runs finished and writes a report.

    python experiments/spacil/summarize_lambda.py runs/tuning/spacil --out docs/tuning/spacil-lambda

Reads ``<root>/<env>-gail-seed<S>/eval-val-final.json`` and ``<root>/<env>-spacil-l1_<L1>-l2_<L2>-seed<S>/
eval-val-final.json``. Return differences are paired episode by episode with GAIL (same seed, same val
reset), pooled over the seeds, with the project's percentile bootstrap (10,000 resamples,
``smoothpolicy.evaluation.stats.paired_difference``). J is one number per seed (no interval).
"""

from __future__ import annotations

import argparse
import json
import re
from pathlib import Path

import numpy as np

from smoothpolicy.evaluation.stats import paired_difference
from smoothpolicy.runio import atomic_write_bytes, atomic_write_json

# the presets when the screening was registered (session 4); Hopper is 1000 since (the rule's choice)
CURRENT = {"hopper": (300.0, 1.0), "reacher": (0.01, 0.001)}
NAME = re.compile(
    r"^(?P<env>[a-z0-9]+)-(?:(?P<gail>gail)|spacil-l1_(?P<l1>[0-9.e+-]+)-l2_(?P<l2>[0-9.e+-]+))-seed(?P<seed>\d+)$"
)


def _load(root: Path) -> dict[str, dict[object, dict[int, dict]]]:
    """``{env: {"gail" | (λ1, λ2): {seed: record}}}`` of the finished runs under ``root``."""
    out: dict[str, dict[object, dict[int, dict]]] = {}
    for d in sorted(p for p in root.iterdir() if p.is_dir()):
        m = NAME.match(d.name)
        f = d / "eval-val-final.json"
        if not m or not f.is_file():
            continue
        rec = json.loads(f.read_text())
        if rec.get("split") not in (None, "val"):
            raise SystemExit(f"{f}: split {rec.get('split')!r}, expected val")
        key = "gail" if m["gail"] else (float(m["l1"]), float(m["l2"]))
        out.setdefault(m["env"], {}).setdefault(key, {})[int(m["seed"])] = rec
    return out


def _returns(rec: dict) -> np.ndarray:
    if "returns" not in rec:
        raise SystemExit("a record without per-episode returns (evaluated before they were recorded)")
    return np.asarray(rec["returns"], dtype=float)


def decide(
    env: str,
    runs: dict[object, dict[int, dict]],
    current_values: dict[str, tuple[float, float]] | None = None,
) -> dict:
    """Apply the registered rule to one environment's runs (the current values: ``current_values``, else
    :data:`CURRENT`); returns the rows and the choice."""
    gail = runs.get("gail", {})
    rows = []
    for key in sorted(k for k in runs if k != "gail"):
        recs = runs[key]
        seeds = sorted(set(recs) & set(gail))
        if not seeds:
            continue
        a = np.concatenate([_returns(recs[s]) for s in seeds])
        b = np.concatenate([_returns(gail[s]) for s in seeds])
        # returns are "higher is better": the statistic of the project's helper is a mean, the sign ours
        diff = paired_difference(a, b, "task_error_mean")
        lo, hi = diff["ci95"]
        significantly_below = hi is not None and hi < 0
        rows.append({
            "lambda1": key[0], "lambda2": key[1], "seeds": seeds,
            "return_mean": float(a.mean()), "gail_return_mean": float(b.mean()),
            "return_per_seed": [recs[s]["return_mean"] for s in seeds],
            "gail_return_per_seed": [gail[s]["return_mean"] for s in seeds],
            "return_difference": diff["difference"], "return_difference_ci95": [lo, hi],
            "J_per_seed": [recs[s]["J"] for s in seeds], "J_mean": float(np.mean([recs[s]["J"] for s in seeds])),
            "J_raw_per_seed": [recs[s].get("J_raw") for s in seeds],
            "gail_J_per_seed": [gail[s]["J"] for s in seeds],
            "admissible": not significantly_below,
        })  # fmt: skip
    current = (current_values or CURRENT).get(env)
    cur = next((r for r in rows if (r["lambda1"], r["lambda2"]) == current), None)
    choice, why = current, "current value kept"
    admissible = [r for r in rows if r["admissible"]]
    if not admissible:
        why = "no admissible candidate (every one significantly below GAIL's return): current value kept"
    elif cur is not None:
        better = [
            r
            for r in admissible
            if r is not cur and all(j < jc for j, jc in zip(r["J_per_seed"], cur["J_per_seed"], strict=True))
        ]
        if better:
            best = min(better, key=lambda r: r["J_mean"])
            choice = (best["lambda1"], best["lambda2"])
            why = "lower J than the current value on every seed, return not significantly below GAIL's"
        elif not cur["admissible"]:
            best = min(admissible, key=lambda r: r["J_mean"])
            choice = (best["lambda1"], best["lambda2"])
            why = "the current value is significantly below GAIL's return; the admissible candidate with the lowest J"
    return {"env": env, "rows": rows, "choice": list(choice) if choice else None, "why": why}


def _md(res: list[dict]) -> str:
    out = [
        "# SPaCIL λ on unreported training seeds (val split)",
        "",
        "Rule (docs/TUNING.md, registered before the runs finished): admissible = val return not significantly",
        "below GAIL's (paired by seed and reset, pooled over the seeds, 95 % percentile bootstrap, 10,000",
        "resamples); the current value is replaced only by an admissible candidate with lower J on every seed.",
        "",
    ]
    for r in res:
        out += [
            f"## {r['env']}",
            "",
            "| λ1, λ2 | return per seed | GAIL per seed | return − GAIL [95 % CI] | J per seed | GAIL J per seed | admissible |",
            "|---|---|---|---|---|---|---|",
        ]
        for x in r["rows"]:
            lo, hi = x["return_difference_ci95"]
            out.append(
                f"| {x['lambda1']:g}, {x['lambda2']:g} | "
                + " / ".join(f"{v:.1f}" for v in x["return_per_seed"])
                + " | "
                + " / ".join(f"{v:.1f}" for v in x["gail_return_per_seed"])
                + f" | {x['return_difference']:+.1f} [{lo:+.1f}, {hi:+.1f}] | "
                + " / ".join(f"{v:.3g}" for v in x["J_per_seed"])
                + " | "
                + " / ".join(f"{v:.3g}" for v in x["gail_J_per_seed"])
                + f" | {'yes' if x['admissible'] else 'no'} |"
            )
        ch = r["choice"]
        out += ["", f"**Choice: λ1 = {ch[0]:g}, λ2 = {ch[1]:g}** ({r['why']}).", ""]
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument(
        "--current",
        action="append",
        metavar="ENV=L1,L2",
        help="the current value of ENV's weights when the screening was registered (default: the session-4 "
        "screening's, hopper=300,1 and reacher=0.01,0.001); repeat per environment",
    )
    args = ap.parse_args()
    current = dict(CURRENT)
    for item in args.current or ():
        env, _, pair = item.partition("=")
        try:
            l1, l2 = (float(v) for v in pair.split(","))
        except ValueError:
            ap.error(f"--current {item!r}: expected ENV=L1,L2 such as hopper=1000,1")
        current[env] = (l1, l2)
    res = [decide(env, runs, current) for env, runs in sorted(_load(args.root).items())]
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(args.out / "summary.json", res)
    atomic_write_bytes(args.out / "report.md", (_md(res) + "\n").encode())
    print(_md(res))


if __name__ == "__main__":
    main()
