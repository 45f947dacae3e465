"""Print Markdown tables of VERONICA run folders: Q_BC per ADMM iteration, phase wall times, and the
closed-loop task error on the TO model (eval-model.json).

    python experiments/summarize_veronica.py runs/kuka3-none runs/kuka3-sar
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np


def main(paths: list[str]) -> None:
    runs = {}
    for p in paths:
        path = Path(p)
        cfg = json.loads((path / "config.json").read_text())
        records = [
            json.loads(line) for line in (path / "metrics.jsonl").read_text().splitlines() if line.strip()
        ]
        ev = json.loads((path / "eval-model.json").read_text()) if (path / "eval-model.json").exists() else {}
        runs[path.name] = (cfg, records, ev)
    n_iter = max(len(r) for _, r, _ in runs.values())
    print("| run | reg | " + " | ".join(f"Q_BC it {i + 1}" for i in range(n_iter)) + " |")
    print("|---|---|" + "---|" * n_iter)
    for name, (cfg, recs, _) in runs.items():
        cells = [f"{r['q_bc']:.4g}" for r in recs] + ["–"] * (n_iter - len(recs))
        print(f"| {name} | {cfg['reg']} | " + " | ".join(cells) + " |")
    print()
    print(
        "| run | reg | median task error (m) | mean ± std (m) | diverged | TO s | policy s | PL s | total s |"
    )
    print("|---|---|---|---|---|---|---|---|---|")
    for name, (cfg, recs, ev) in runs.items():
        err = np.array([e for e in ev.get("task_error", []) if e is not None], dtype=float)
        t = {k: sum(r[k] for r in recs) for k in ("time_to", "time_policy", "time_pl", "time_total")}
        stats = f"{np.mean(err):.4f} ± {np.std(err):.4f}" if err.size else "–"
        med = f"{ev['median_task_error']:.4f}" if ev else "–"
        print(
            f"| {name} | {cfg['reg']} | {med} | {stats} | {ev.get('diverged', '–')} | {t['time_to']:.0f} | "
            f"{t['time_policy']:.0f} | {t['time_pl']:.0f} | {t['time_total']:.0f} |"
        )


if __name__ == "__main__":
    main(sys.argv[1:])
