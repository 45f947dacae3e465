"""Reacher-v5 experts at the zoo (default) and quick presets, training seeds 0-2: per-seed test returns,
intervals over seeds and the paired difference (docs/BENCHMARKS.md, "After the choice"). Reads the
`perturb-check --noise 0` files copied into docs/benchmarks/expert-default/reacher/, writes compare.json there:

    python experiments/spacil/reacher_expert_presets.py
"""

import json
from pathlib import Path

from smoothpolicy.evaluation.stats import bootstrap_ci, paired_difference

D = "docs/benchmarks/expert-default/reacher"
files = {
    ("zoo", 0): f"{D}/zoo-seed0-expert-perturb.json",
    ("quick", 0): "docs/reproduce/spacil-table1-quick/evals/reacher-expert-perturb.json",
}
for p in ("zoo", "quick"):
    for s in (1, 2):
        files[(p, s)] = f"{D}/{p}-seed{s}-expert-perturb.json"
rows = {k: json.loads(Path(v).read_text())["rows"][0] for k, v in files.items()}
seeds = (0, 1, 2)
for k in rows:
    assert rows[k]["reset_seeds"] == rows[("zoo", 0)]["reset_seeds"]
z = [rows[("zoo", s)]["return_mean"] for s in seeds]
q = [rows[("quick", s)]["return_mean"] for s in seeds]
out = {
    "what": "Reacher-v5 experts, zoo (489 x 2048 steps) and quick (100 x 5000 steps), training seeds 0-2 (quick seed 0 is spacil-table1's committed expert), perturb-check --noise 0 --episodes 100 --j-trajectories 150, test split, the same 100 resets; per-seed mean returns; intervals over training seeds (95 % percentile bootstrap, 10,000 resamples), paired by seed",
    "files": {f"{p}-seed{s}": v for (p, s), v in files.items()},
    "zoo_per_seed": z,
    "quick_per_seed": q,
    "zoo_mean": sum(z) / len(z),
    "zoo_ci95": bootstrap_ci(z, "cost_mean"),
    "quick_mean": sum(q) / len(q),
    "quick_ci95": bootstrap_ci(q, "cost_mean"),
    "zoo_minus_quick_by_seed": paired_difference(z, q, "cost_mean"),
    "seed0_by_episode": paired_difference(
        rows[("zoo", 0)]["returns"], rows[("quick", 0)]["returns"], "cost_mean"
    ),
}
Path(f"{D}/compare.json").write_text(json.dumps(out, indent=1))
print(json.dumps({k: v for k, v in out.items() if k not in ("files", "what")}, indent=0))
