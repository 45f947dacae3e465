"""J of GAIL and SPaCIL on one common state set, in both spaces (issue 17 item 5).

A policy's own J trajectories favour a policy that falls early (fewer, easier states), so here every run of
an environment is scored on the **same states: the expert's demonstrations** (`perturb-check RUN --noise 0
--j-states DEMOS`, which writes ``RUN/eval-perturb-states-<digest>.json``), in the normalized space (``J``:
the ε-ball scaled by each run's own observation std) and in raw observation units (``J_raw``). The returns
are those of the runs' final evaluations (``eval-final.json``, test split). SPaCIL against GAIL is paired by
training seed (``smoothpolicy.evaluation.imitation_comparison``: ratio of the means, 95 % paired bootstrap
over seeds).

    python experiments/spacil/common_states_j.py runs/reproduce/spacil-table1/quick --envs hopper reacher \\
        --seeds 0 1 2 3 4 --out docs/reproduce/spacil-common-states

Runs ``perturb-check`` where its file is missing (seconds per run: one episode, J on the demonstrations).
``--gail-from SUMMARY`` takes GAIL's per-seed records from an earlier ``summary.json`` of this script (scored
on the same states, checked by their sha256), to score a new SPaCIL arm against committed GAIL runs:

    python experiments/spacil/common_states_j.py runs/reproduce/spacil-table1-l3000/quick --envs hopper \\
        --seeds 5 6 7 8 9 --gail-from docs/reproduce/spacil-common-states-hopper200/summary.json --out OUT
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

import numpy as np

from smoothpolicy.datasets import DemonstrationDataset
from smoothpolicy.evaluation import imitation_comparison
from smoothpolicy.evaluation.gym import states_digest
from smoothpolicy.runio import atomic_write_bytes, atomic_write_json


def _states_record(run: Path, demos: Path, digest: str) -> dict:
    """Row 0 (noise 0) of ``run``'s perturb-check on ``demos``; runs the command when its file is missing."""
    f = run / f"eval-perturb-states-{digest[:12]}.json"
    if not f.is_file():
        cmd = [sys.executable, "-m", "smoothpolicy", "perturb-check", str(run), "--noise", "0", "--episodes", "1",
               "--j-states", str(demos), "--no-progress"]  # fmt: skip
        subprocess.run(cmd, check=True)
    rec = json.loads(f.read_text())
    if rec.get("j_states_sha256") != digest:
        raise SystemExit(f"{f}: scored on other states than {demos}")
    return rec["rows"][0]


def _gail_from(summary: Path, env: str, digest: str) -> dict[int, dict]:
    """GAIL's per-seed records of ``env`` from an earlier ``summary.json`` of this script, scored on the same
    states (its ``states_sha256`` must be ``digest``)."""
    for entry in json.loads(summary.read_text()):
        if entry.get("env") == env:
            if entry.get("states_sha256") != digest:
                raise SystemExit(
                    f"--gail-from {summary}: {env}'s GAIL was scored on other states than this root's demos"
                )
            return {int(s): r for s, r in entry["per_seed"]["gail"].items()}
    raise SystemExit(f"--gail-from {summary}: no {env!r} entry")


def _env(root: Path, env: str, seeds: list[int], gail_from: Path | None = None) -> dict:
    demos = root / f"{env}-demos.npz"
    dd = DemonstrationDataset.load(demos)
    digest = states_digest(np.asarray(dd.observations, dtype=np.float32))
    recs: dict[str, dict[int, dict]] = {"gail": {}, "spacil": {}}
    if gail_from is not None:
        recs["gail"] = {s: r for s, r in _gail_from(gail_from, env, digest).items() if s in seeds}
    for algo in ("spacil",) if gail_from is not None else ("gail", "spacil"):
        for s in seeds:
            run = root / f"{env}-{algo}-seed{s}"
            if not (run / "eval-final.json").is_file():
                continue
            final = json.loads((run / "eval-final.json").read_text())
            row = _states_record(run, demos, digest)
            recs[algo][s] = {"return_mean": final["return_mean"], "J": row["J"], "J_raw": row["J_raw"]}
    expert = _states_record(root / f"{env}-expert", demos, digest)
    cmp = imitation_comparison(recs["gail"], recs["spacil"], expert_return=None, random_return=None)
    return {
        "env": env,
        "demos": str(demos),
        "states": int(dd.observations.shape[0]),
        "states_sha256": digest,
        "expert": {"J": expert["J"], "J_raw": expert["J_raw"]},
        "per_seed": {a: {str(s): r for s, r in v.items()} for a, v in recs.items()},
        "comparison": cmp,
    }


def _fmt_ci(block: dict | None, key: str = "mean") -> str:
    if not block:
        return "–"
    lo, hi = block.get("ci95") or (None, None)
    v = block[key]
    return f"{v:.3g}" + ("" if lo is None else f" [{lo:.3g}, {hi:.3g}]")


def _md(res: list[dict]) -> str:
    out = [
        "# J of GAIL and SPaCIL on the expert's states, in both spaces (issue 17 item 5)",
        "",
        "Every run of an environment scored on the same states, the expert's demonstrations",
        "(`perturb-check RUN --noise 0 --j-states DEMOS`); J: the ε-ball in each policy's normalized input",
        "space (per-dimension std units), J_raw: in raw observation units. Mean over training seeds",
        "[95 % bootstrap interval over seeds]; ratio SPaCIL/GAIL paired by seed.",
        "",
    ]
    for r in res:
        c = r["comparison"]
        m, p = c["methods"], c["paired"]
        out += [
            f"## {r['env']} ({r['states']} states, sha256 {r['states_sha256'][:12]})",
            "",
            "| | seeds | J (normalized) | J_raw |",
            "|---|---|---|---|",
            f"| expert | – | {r['expert']['J']:.3g} | {r['expert']['J_raw']:.3g} |",
        ]
        for name in ("GAIL", "SPaCIL"):
            mm = m.get(name) or {}
            seeds = (mm.get("J") or {}).get("seeds", [])
            out.append(f"| {name} | {len(seeds)} | {_fmt_ci(mm.get('J'))} | {_fmt_ci(mm.get('J_raw'))} |")
        for key, label in (("J_ratio", "J"), ("J_raw_ratio", "J_raw")):
            q = p.get(key)
            if q:
                lo, hi = q["ci95"]
                out.append(f"\n{label} SPaCIL/GAIL: {q['ratio']:.3f} [{lo:.3f}, {hi:.3f}] — {q['sentence']}.")
        out.append("")
    return "\n".join(out)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path)
    ap.add_argument("--envs", nargs="+", default=["hopper", "reacher"])
    ap.add_argument("--seeds", type=int, nargs="+", default=[0, 1, 2, 3, 4])
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument(
        "--gail-from",
        type=Path,
        default=None,
        help="take GAIL's per-seed records from this earlier summary.json (same states, checked by their "
        "sha256) instead of run folders under ROOT: a new SPaCIL arm against committed GAIL runs",
    )
    args = ap.parse_args()
    res = [
        _env(args.root, e, args.seeds, args.gail_from)
        for e in args.envs
        if (args.root / f"{e}-demos.npz").is_file()
    ]
    args.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(args.out / "summary.json", res)
    atomic_write_bytes(args.out / "report.md", (_md(res) + "\n").encode())
    print(_md(res))


if __name__ == "__main__":
    main()
