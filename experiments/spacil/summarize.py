"""Summarize runs/spacil/<env>/{gail,spacil}-seed*/eval-final.json (mean ± std over seeds) as Markdown."""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np


def main(root: str = "runs/spacil") -> None:
    print(
        "| env | algorithm | seeds | return (mean ± std over seeds) | J (mean ± std over seeds) | per seed (return / J) |"
    )
    print("|---|---|---|---|---|---|")
    for env_dir in sorted(Path(root).iterdir()):
        demos = env_dir / "demos.npz"
        if demos.is_file():
            from smoothpolicy.datasets import DemonstrationDataset

            d = DemonstrationDataset.load(demos)
            print(
                f"| {d.env_id} | expert demos | – | {d.returns.mean():.2f} ± {d.returns.std():.2f} ({d.num_episodes} episodes) | – | – |"
            )
        for algo in ("gail", "spacil"):
            rows = [json.loads(p.read_text()) for p in sorted(env_dir.glob(f"{algo}-seed*/eval-final.json"))]
            if not rows:
                continue
            ret = np.array([r["return_mean"] for r in rows])
            jj = np.array([r["J"] for r in rows])
            per = ", ".join(f"{r['return_mean']:.1f} / {r['J']:.3g}" for r in rows)
            print(
                f"| {rows[0]['env_id']} | {algo} | {len(rows)} | {ret.mean():.2f} ± {ret.std():.2f} | {jj.mean():.4g} ± {jj.std():.2g} | {per} |"
            )


if __name__ == "__main__":
    main(*sys.argv[1:])


def curves(env_dir: str, every: int = 20) -> None:
    """Evaluation return (mean action, mean over seeds) every ``every`` iterations, GAIL vs SPaCIL."""
    from smoothpolicy.runio import read_jsonl

    out = {}
    for algo in ("gail", "spacil"):
        runs = [read_jsonl(p) for p in sorted(Path(env_dir).glob(f"{algo}-seed*/metrics.jsonl"))]
        out[algo] = {
            r["iteration"]: np.mean([run[r["iteration"] - 1]["eval_return"] for run in runs])
            for r in runs[0]
            if r["iteration"] % every == 0 and all(len(run) >= r["iteration"] for run in runs)
        }
    its = sorted(out["gail"])
    print("| iteration | " + " | ".join(str(i) for i in its) + " |")
    print("|---|" + "---|" * len(its))
    for algo in ("gail", "spacil"):
        print(f"| {algo} | " + " | ".join(f"{out[algo].get(i, float('nan')):.1f}" for i in its) + " |")
