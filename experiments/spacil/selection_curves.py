"""The model-selection curves of a spacil-table1 page's runs of one task (Reacher by default): each run's selection evaluations
(``[iteration, return]``), the iteration ``policy.pt`` kept (the best of them), its training returns and its
last policy std, read from the runs' ``metrics.jsonl``.

    python experiments/spacil/selection_curves.py runs/reproduce/spacil-table1/quick \\
        --out docs/reproduce/spacil-table1-quick/reacher-selection.json
    python experiments/spacil/selection_curves.py runs/reproduce/spacil-table1/quick --env hopper \\
        --out docs/reproduce/spacil-table1-quick/hopper-selection.json
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

import numpy as np

from smoothpolicy.runio import atomic_write_json


def curves(run: Path) -> dict:
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    evals = [[int(m["iteration"]), float(m["eval_return"])] for m in rows if np.isfinite(m["eval_return"])]
    return {
        "selection_evaluations": evals,
        "kept_iteration": max(evals, key=lambda e: e[1])[0],
        "train_return": [float(m["train_return"]) for m in rows],
        "policy_std_last": float(rows[-1]["policy_std"]),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path, help="the page's run folder (<env>-<gail|spacil>-seed<S>/ inside)")
    ap.add_argument("--env", default="reacher", help="the task's run-name prefix (reacher, hopper)")
    ap.add_argument("--algorithms", nargs="+", default=["gail", "spacil"], choices=["gail", "spacil"])
    ap.add_argument("--seeds", type=int, nargs="+", default=[5, 6, 7, 8, 9])
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    out = {
        f"{args.env}-{a}-seed{s}": curves(args.root / f"{args.env}-{a}-seed{s}")
        for a in args.algorithms
        for s in args.seeds
    }
    atomic_write_json(args.out, out)
    for name, c in out.items():
        print(name, "kept iteration", c["kept_iteration"])


if __name__ == "__main__":
    main()
