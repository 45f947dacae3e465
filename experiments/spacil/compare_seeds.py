"""GAIL against SPaCIL over training seeds from final-evaluation files alone (no run folders needed).

    python experiments/spacil/compare_seeds.py \\
        --gail docs/reproduce/spacil-halfcheetah-quick/evals/halfcheetah-gail-seed{5,6,7,8,9}.json \\
        --spacil runs/x/halfcheetah-spacil-seed{5,6,7,8,9}/eval-test-final.json \\
        --references docs/reproduce/spacil-halfcheetah-quick/imitation.json --out docs/reproduce/NAME

Each file is one training seed's final evaluation (``eval-<split>-final.json``: ``seed``, ``split``,
``return_mean``, ``J``, ``J_raw``). ``R_expert`` and ``R_random`` of the normalized score are read from a
reproduce page's ``imitation.json`` (the same environment and split; of a page with several environments, such
as ``spacil-table1``'s, the entry of the GAIL files' one), so a new SPaCIL arm is scored against
the same references as the page it is compared with. The numbers are those of the reproduce pages
(:func:`smoothpolicy.evaluation.imitation_comparison`: means over seeds with 95 % percentile-bootstrap
intervals, the paired return difference and J ratios, the issue 17 target). Writes ``comparison.json`` and
``report.md`` under ``--out``.
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from smoothpolicy.evaluation import imitation_comparison
from smoothpolicy.runio import atomic_write_bytes, atomic_write_json


def _records(paths: list[Path], split: str, env: str) -> dict[int, dict]:
    out: dict[int, dict] = {}
    for p in paths:
        rec = json.loads(p.read_text())
        if rec.get("split") != split:
            raise SystemExit(f"{p}: split {rec.get('split')!r}; the references are on {split!r}.")
        if rec.get("env_id") != env:
            raise SystemExit(f"{p}: env_id {rec.get('env_id')!r}; the references are for {env!r}.")
        seed = int(rec["seed"])
        if seed in out:
            raise SystemExit(f"{p}: training seed {seed} given twice.")
        out[seed] = rec
    return out


def _cell(stat: dict | None, spec: str) -> str:
    if stat is None:
        return "–"
    if stat["ci95"] is None:
        return f"{stat['mean']:{spec}} (1 seed)"
    lo, hi = stat["ci95"]
    return f"{stat['mean']:{spec}} [{lo:{spec}}, {hi:{spec}}]"


def _paired(q: dict | None, key: str, spec: str) -> str:
    if q is None:
        return "–"
    lo, hi = q["ci95"]
    return f"{q[key]:{spec}} [{lo:{spec}}, {hi:{spec}}]: {q['sentence']}"


def report(nums: dict, title: str, gail: dict[int, dict], spacil: dict[int, dict]) -> str:
    m, p = nums["methods"], nums["paired"]
    lines = [
        f"# {title}",
        "",
        f"{nums['env']}, {nums['split']} split; R_expert = {nums['expert_return']:.2f}, R_random = "
        f"{nums['random_return']:.2f} (from the references' page). Mean over training seeds [95 % "
        "percentile-bootstrap interval over seeds]; SPaCIL − GAIL and SPaCIL / GAIL paired by seed.",
        "",
        "| method | seeds | return | normalized score | J | J_raw |",
        "|---|---|---|---|---|---|",
    ]
    for name, recs in (("GAIL", gail), ("SPaCIL", spacil)):
        s = m[name]
        lines.append(
            f"| {name} | {', '.join(map(str, sorted(recs)))} | {_cell(s['return'], '.1f')} | "
            f"{_cell(s['score'], '.3f')} | {_cell(s['J'], '.3g')} | {_cell(s['J_raw'], '.3g')} |"
        )
    t = nums["target"]
    lines += [
        "",
        f"- return SPaCIL − GAIL: {_paired(p.get('return_difference'), 'difference', '.1f')}",
        f"- J SPaCIL / GAIL: {_paired(p.get('J_ratio'), 'ratio', '.3f')}",
        f"- J_raw SPaCIL / GAIL: {_paired(p.get('J_raw_ratio'), 'ratio', '.3f')}",
        f"- target (J ≤ {t['j_target']}× GAIL's, the interval's upper bound, at a return not significantly "
        f"below GAIL's): **{'met' if t['met'] else 'not met' if t['met'] is not None else 'not decided'}**",
        "",
        "Per seed (return / J): "
        + "; ".join(
            f"{name} "
            + ", ".join(f"{s}: {r['return_mean']:.1f} / {r['J']:.3g}" for s, r in sorted(recs.items()))
            for name, recs in (("GAIL", gail), ("SPaCIL", spacil))
        ),
        "",
    ]
    return "\n".join(lines)


def pick_reference(refs: object, env_id: str | None) -> dict | None:
    """The entry of a reproduce page's ``imitation.json`` (a list, one entry per environment family) for
    ``env_id``: the only entry of a one-environment page, else the one whose ``env`` is ``env_id``'s family
    (``Hopper`` for ``Hopper-v5``); ``None`` when there is none."""
    if not isinstance(refs, list) or not refs:
        return None
    if len(refs) == 1:
        return refs[0]
    family = (env_id or "").split("-")[0]
    hits = [r for r in refs if isinstance(r, dict) and r.get("env") == family]
    return hits[0] if len(hits) == 1 else None


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--gail", type=Path, nargs="+", required=True, help="GAIL's final-evaluation files")
    ap.add_argument("--spacil", type=Path, nargs="+", required=True, help="SPaCIL's final-evaluation files")
    ap.add_argument("--references", type=Path, required=True, help="a reproduce page's imitation.json")
    ap.add_argument("--out", type=Path, required=True, help="folder for comparison.json and report.md")
    ap.add_argument("--title", default="GAIL against SPaCIL over training seeds")
    a = ap.parse_args(argv)
    refs = json.loads(a.references.read_text())
    env_id = json.loads(a.gail[0].read_text()).get("env_id")
    ref = pick_reference(refs, env_id)
    if ref is None:
        print(
            f"--references {a.references}: no entry for {env_id!r} (expected an imitation.json whose 'env' is "
            "that environment's family, e.g. Hopper for Hopper-v5).",
            file=sys.stderr,
        )
        return 2
    gail = _records(a.gail, ref["split"], env_id)
    spacil = _records(a.spacil, ref["split"], env_id)
    nums = imitation_comparison(
        gail, spacil, expert_return=ref["expert_return"], random_return=ref["random_return"]
    )
    nums = {"env": ref["env"], "split": ref["split"], **nums}
    a.out.mkdir(parents=True, exist_ok=True)
    atomic_write_json(a.out / "comparison.json", nums)
    atomic_write_bytes(a.out / "report.md", report(nums, a.title, gail, spacil).encode())
    print(report(nums, a.title, gail, spacil))
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
