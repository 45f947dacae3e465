"""GAIL, a registered candidate against the quick row on unreported seeds, on val (docs/TUNING.md, "GAIL's
discriminator pace on Hopper" and "… on Reacher"): applies the rule registered there.

    python experiments/spacil/summarize_gail_candidate.py runs/hg --candidate disc-lr \\
        --out docs/tuning/gail-hopper-disc-lr
    python experiments/spacil/summarize_gail_candidate.py runs/hg --candidate iterations \\
        --out docs/tuning/gail-hopper-iterations
    python experiments/spacil/summarize_gail_candidate.py runs/gen --candidate reacher-disc-lr \\
        --out docs/tuning/gail-reacher-disc-lr
    python experiments/spacil/summarize_gail_candidate.py runs/r17 --candidate reacher-bc \\
        --reference-dir docs/tuning/gail-reacher-common-resets --out docs/tuning/gail-reacher-bc

Candidates (:data:`CANDIDATES`; run folders ``<runs>/<arm>-seed<S>/``): ``disc-lr``, Hopper, ``disc_lr`` 0.001
(``hopper-gail-lr1e-3``) against the quick row (``disc_lr`` 0.01, 100 iterations: ``hopper-gail-lr1e-2``);
``iterations``, Hopper, 200 iterations (``hopper-gail-200it``) against the same reference; ``reacher-disc-lr``,
Reacher, ``disc_lr`` 0.001 (``reacher-gail-crn20-lr1e-3``) against the quick row (``reacher-gail-crn20``: 200
iterations, every iteration × 20 episodes on common resets); ``reacher-bc``, Reacher, the behaviour-cloning warm
start ``bc_epochs`` 50 with ``trpo.log_std_init`` −2 (``reacher-gail-crn20-bc50std-2``) against the same
reference ("GAIL's warm start on Reacher"). With ``--reference-dir`` the reference runs are read from a
committed screening folder (``<arm>-seed<S>.json``, ``<arm>-seed<S>-config.json`` and ``selection.json``)
instead of run folders; their training returns are then not compared. Each run's val evaluation, config and selection
evaluations are copied into ``--out``. Rule (``screening.better``): the candidate is adopted only if its val
return is higher on at least 3 of the seeds 10–13 and the 95 % percentile-bootstrap interval of the pooled
paired difference candidate − reference (episodes paired by seed and val reset, 10,000 resamples) lies wholly
above 0. J and the normalized score (R_expert: ``<runs>/<env>-expert/eval-val-perturb.json`` at noise 0;
R_random: ``random_policy_return`` on val; both cached in ``--out``/references.json) are reported, not used.
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import numpy as np
import torch
from screening import better, kept, paired_returns, same_training, selection_run, val_record

from smoothpolicy.evaluation.gym import normalized_score, random_policy_return
from smoothpolicy.evaluation.stats import bootstrap_ci
from smoothpolicy.runio import atomic_write_bytes, atomic_write_json

SEEDS = (10, 11, 12, 13)
MIN_HIGHER = 3
# candidate: (environment, TUNING section, (reference arm, iterations, name), (candidate arm, iterations, name))
HOPPER_REF = ("hopper-gail-lr1e-2", 100, "disc_lr 0.01, 100 iterations")
CANDIDATES = {
    "disc-lr": (
        "Hopper-v5",
        "GAIL's discriminator pace on Hopper",
        HOPPER_REF,
        ("hopper-gail-lr1e-3", 100, "disc_lr 0.001, 100 iterations"),
    ),
    "iterations": (
        "Hopper-v5",
        "GAIL's discriminator pace on Hopper",
        HOPPER_REF,
        ("hopper-gail-200it", 200, "disc_lr 0.01, 200 iterations"),
    ),
    "reacher-disc-lr": (
        "Reacher-v5",
        "GAIL's discriminator pace on Reacher",
        ("reacher-gail-crn20", 200, "disc_lr 0.01"),
        ("reacher-gail-crn20-lr1e-3", 200, "disc_lr 0.001"),
    ),
    "reacher-bc": (
        "Reacher-v5",
        "GAIL's warm start on Reacher",
        ("reacher-gail-crn20", 200, "the quick row"),
        ("reacher-gail-crn20-bc50std-2", 200, "bc_epochs 50, log_std_init -2"),
    ),
}


def committed_run(
    ref_dir: Path, arm: str, seed: int, out: Path, iterations: int
) -> tuple[dict, list[list[float]]]:
    """A reference run of a committed screening folder: its val evaluation (checked as
    :func:`screening.val_record` does; copied into ``out``) and its selection evaluations."""
    rec = val_record(ref_dir / f"{arm}-seed{seed}.json", seed, iterations)
    for suffix in (".json", "-config.json"):
        shutil.copyfile(ref_dir / f"{arm}-seed{seed}{suffix}", out / f"{arm}-seed{seed}{suffix}")
    label = arm.split("-gail-")[1]
    sel = json.loads((ref_dir / "selection.json").read_text())[f"{label}-seed{seed}"]
    return rec, [[int(i), float(r)] for i, r in sel["selection_evaluations"]]


def references(runs: Path, out: Path, env: str) -> dict:
    """R_expert and R_random on val (computed once, then read from ``out/references.json``)."""
    f = out / "references.json"
    if f.is_file():
        return json.loads(f.read_text())
    expert = runs / f"{env.split('-')[0].lower()}-expert" / "eval-val-perturb.json"
    perturb = json.loads(expert.read_text())
    if perturb.get("split") != "val" or perturb.get("env_id") != env:
        raise SystemExit(f"{expert} is not a val evaluation of {env}")
    row = next(r for r in perturb["rows"] if r["noise_std"] == 0.0)
    rand = random_policy_return(env, split="val")
    refs = {
        "expert_return": row["return_mean"],
        "expert_length": row["length_mean"],
        "random_return": rand["return_mean"],
        "random_length": rand["length_mean"],
        "random_action_seed": rand["action_seed"],
        "episodes": rand["episodes"],
    }
    atomic_write_json(f, refs)
    return refs


def _mean_ci(values: list[float]) -> str:
    lo, hi = bootstrap_ci(values, "task_error_mean")  # a plain mean; the sign is ours
    return f"{np.mean(values):.3f} [{lo:.3f}, {hi:.3f}]"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("runs", type=Path, help="folder of the runs (<arm>-seed<S>/, <env>-expert/)")
    ap.add_argument("--candidate", choices=sorted(CANDIDATES), required=True)
    ap.add_argument("--out", type=Path, required=True)
    ap.add_argument(
        "--reference-dir",
        type=Path,
        help="read the reference runs from this committed screening folder instead of run folders",
    )
    args = ap.parse_args()
    torch.set_num_threads(1)
    args.out.mkdir(parents=True, exist_ok=True)
    env, section, (old_arm, old_it, old_name), (new_arm, new_it, new_name) = CANDIDATES[args.candidate]
    refs = references(args.runs, args.out, env)
    old_label, new_label = old_arm.split("-gail-")[1], new_arm.split("-gail-")[1]
    e, r = refs["expert_return"], refs["random_return"]
    rows, a_all, b_all, selection, same = [], [], [], {}, {}
    for s in SEEDS:
        new_run = args.runs / f"{new_arm}-seed{s}"
        old_run = args.runs / f"{old_arm}-seed{s}"
        ref = args.reference_dir
        have_old = (ref / f"{old_arm}-seed{s}.json") if ref else (old_run / "eval-val-final.json")
        if not ((new_run / "eval-val-final.json").is_file() and have_old.is_file()):
            continue
        new, m_new, ev_new = selection_run(new_run, s, args.out, new_it)
        if ref:
            (old, ev_old), m_old = committed_run(ref, old_arm, s, args.out, old_it), None
        else:
            old, m_old, ev_old = selection_run(old_run, s, args.out, old_it)
        selection[f"{new_label}-seed{s}"] = ev_new
        selection[f"{old_label}-seed{s}"] = ev_old
        if args.candidate == "iterations":  # the first 100 iterations are the reference's training
            same[s] = [x["train_return"] for x in m_new[:old_it]] == [x["train_return"] for x in m_old]
        elif not args.reference_dir and (other := same_training(old_run, m_new)) is not None:
            same[s] = other  # expected False: the discriminator's pace changes the rewards
        ra, rb = paired_returns(new, old, s)
        a_all.append(ra)
        b_all.append(rb)
        (kept_new, _), (kept_old, _) = kept(ev_new), kept(ev_old)
        rows.append(
            {
                "seed": s,
                "return_old": float(rb.mean()),
                "return_new": float(ra.mean()),
                "difference": float((ra - rb).mean()),
                "score_old": normalized_score(float(rb.mean()), e, r),
                "score_new": normalized_score(float(ra.mean()), e, r),
                "length_old": old["length_mean"],
                "length_new": new["length_mean"],
                "kept_iteration_old": kept_old,
                "kept_iteration_new": kept_new,
                "last_selection_old": ev_old[-1][1],
                "last_selection_new": ev_new[-1][1],
                "J_old": old["J"],
                "J_new": new["J"],
            }
        )
    summary = better(
        rows,
        a_all,
        b_all,
        seeds=SEEDS,
        min_higher=MIN_HIGHER,
        new=new_name,
        old=old_name,
        label=f"{new_label} − {old_label}",
    )
    summary["references"] = refs
    summary["same_training_first_iterations"] = same
    atomic_write_json(args.out / "summary.json", summary)
    atomic_write_json(args.out / "selection.json", selection)
    scores = [(p["score_old"], p["score_new"]) for p in rows]
    d = 2 if env.startswith("Reacher") else 1  # decimals of a return: Reacher's are single digits
    lines = [
        f"# GAIL on {env}: {new_name} against {old_name}, seeds 10–13, val",
        "",
        f"`python experiments/spacil/summarize_gail_candidate.py {args.runs} --candidate {args.candidate} "
        + (f"--reference-dir {args.reference_dir} " if args.reference_dir else "")
        + f'--out {args.out}`; the rule of docs/TUNING.md ("{section}"). Val return over 100 '
        f"episodes (mean length in parentheses); the difference paired by val reset; score = (R − R_random) / "
        f"(R_expert − R_random) with R_expert {e:.2f} (the expert on the same 100 val resets) and R_random "
        f"{r:.2f} (uniform actions, val); kept = the iteration policy.pt holds; last = the last selection "
        "evaluation (the row's selection episodes).",
        "",
        f"| seed | {old_label}: return (length), score | {new_label}: return (length), score | {new_label} − {old_label} "
        f"| kept / last {old_label} | kept / last {new_label} | J {old_label} / {new_label} |",
        "|---|---|---|---|---|---|---|",
        *(
            f"| {p['seed']} | {p['return_old']:.{d}f} ({p['length_old']:.0f}), {p['score_old']:.3f} "
            f"| {p['return_new']:.{d}f} ({p['length_new']:.0f}), {p['score_new']:.3f} | {p['difference']:+.{d}f} "
            f"| {p['kept_iteration_old']} / {p['last_selection_old']:.{d - 1}f} "
            f"| {p['kept_iteration_new']} / {p['last_selection_new']:.{d - 1}f} | {p['J_old']:.3g} / {p['J_new']:.3g} |"
            for p in rows
        ),
        "",
        f"Mean score over the seeds [95 % percentile-bootstrap interval over the {len(rows)} seeds]: "
        f"{old_label} {_mean_ci([a for a, _ in scores])}, {new_label} {_mean_ci([b for _, b in scores])} "
        "(reported, not used).",
        f"Training returns equal over the shared iterations: {same}.",
        "",
        f"**Choice: {summary['choice']}** ({summary['why']}).",
        "",
    ]
    atomic_write_bytes(args.out / "report.md", "\n".join(lines).encode())
    print("\n".join(lines))


if __name__ == "__main__":
    main()
