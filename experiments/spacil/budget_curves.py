"""What budget GAIL and SPaCIL need for 0.8 of the expert on a task outside the quick table (issue 17 item 3):
one long run per method and task, read as a learning curve.

Each run's selection evaluations (``metrics.jsonl``: the mean-action return of the iterate on the selection
resets, every ``eval_every`` iterations) are put on the normalized score (R − R_random) / (R_expert − R_random)
with the test split's R_expert (the expert's ``perturb-check --noise 0`` file) and R_random
(:func:`~smoothpolicy.evaluation.gym.random_policy_return`, test); the report gives the first environment step
at which a selection evaluation reached 0.8 and the first from which every later one stayed there, the kept
policy's test score (``eval-final.json``), and a figure of the curves. The selection episodes are few (5 in the
quick row) and are not the test resets, so a crossing is an estimate of the budget, not a test result.

    python experiments/spacil/budget_curves.py runs/budget --envs walker2d halfcheetah \\
        --runs gail-400it-seed5 spacil-400it-seed5 --out docs/reproduce/spacil-budget-quick
"""

from __future__ import annotations

import argparse
import json
import shutil
from pathlib import Path

import numpy as np

from smoothpolicy.evaluation.gym import normalized_score, random_policy_return
from smoothpolicy.runio import atomic_write_bytes, atomic_write_json

TARGET = 0.8


def first_crossing(steps: list[int], scores: list[float], target: float = TARGET) -> int | None:
    """The first of ``steps`` whose score is ≥ ``target`` (None if none is)."""
    return next((s for s, v in zip(steps, scores, strict=True) if v >= target), None)


def stays_from(steps: list[int], scores: list[float], target: float = TARGET) -> int | None:
    """The first of ``steps`` from which every later score is ≥ ``target`` (None if the last one is below)."""
    at = None
    for s, v in zip(steps, scores, strict=True):
        at = (s if at is None else at) if v >= target else None
    return at


def _env(root: Path, env: str, run_name: str, out: Path) -> dict:
    expert = json.loads((root / f"{env}-expert" / "eval-perturb.json").read_text())
    run = root / f"{env}-{run_name}"
    cfg = json.loads((run / "config.json").read_text())
    done = (run / "eval-final.json").is_file()  # a run stopped early has its curve and no final evaluation
    final = json.loads((run / "eval-final.json").read_text()) if done else {}
    env_id = cfg["config"]["trpo"]["env_id"]
    if (
        expert.get("env_id") != env_id
        or "test" != expert.get("split")
        or final.get("split", "test") != "test"
    ):
        raise SystemExit(
            f"{run}: the expert file and the run's final evaluation must both be {env_id}, test split"
        )
    r_expert = next(r for r in expert["rows"] if r["noise_std"] == 0.0)["return_mean"]
    r_random = random_policy_return(env_id, split="test")["return_mean"]
    rows = [json.loads(line) for line in (run / "metrics.jsonl").read_text().splitlines()]
    sel = [(int(m["env_steps"]), float(m["eval_return"])) for m in rows if np.isfinite(m["eval_return"])]
    steps = [s for s, _ in sel]
    scores = [float(normalized_score(v, r_expert, r_random)) for _, v in sel]
    if done:
        shutil.copyfile(run / "eval-final.json", out / f"{env}-{run_name}.json")
    shutil.copyfile(run / "config.json", out / f"{env}-{run_name}-config.json")
    shutil.copyfile(root / f"{env}-expert" / "eval-perturb.json", out / f"{env}-expert-perturb.json")
    return {
        "env": env_id,
        "run": str(run),
        "method": cfg["algorithm"],
        "expert_return": r_expert,
        "random_return": r_random,
        "env_steps_total": int(rows[-1]["env_steps"]),
        "selection_steps": steps,
        "selection_returns": [v for _, v in sel],
        "selection_scores": scores,
        "first_selection_at_target": first_crossing(steps, scores),
        "selection_at_target_from": stays_from(steps, scores),
        "max_selection_score": max(scores),
        "max_selection_step": steps[int(np.argmax(scores))],
        "final_return": final.get("return_mean"),
        "final_length": final.get("length_mean"),
        "final_score": float(normalized_score(final["return_mean"], r_expert, r_random)) if done else None,
        "final_J": final.get("J"),
        "final_J_raw": final.get("J_raw"),
        "train_return": [float(m["train_return"]) for m in rows],
    }


def _figure(res: list[dict], path: Path) -> None:
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(6.4, 3.6))
    colors = {env: f"C{i}" for i, env in enumerate(dict.fromkeys(r["env"] for r in res))}
    styles = {"gail": "-", "spacil": "--"}
    for r in res:
        ax.plot(np.array(r["selection_steps"]) / 1e6, r["selection_scores"], label=f"{r['env']} {r['method']}",
                color=colors[r["env"]], ls=styles.get(r["method"], ":"), lw=1.2)  # fmt: skip
    ax.axhline(TARGET, color="k", ls="--", lw=0.8, label=f"{TARGET} of the expert")
    ax.set_xlabel("environment steps (millions)")
    ax.set_ylabel("normalized score (selection evaluations)")
    ax.set_title("quick row, one training seed: the score along training")
    ax.legend(fontsize=8)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("root", type=Path, help="folder with <env>-expert/ and <env>-<run>/")
    ap.add_argument("--envs", nargs="+", required=True)
    ap.add_argument(
        "--runs", nargs="+", required=True, help="the runs' names after '<env>-', e.g. gail-400it-seed5"
    )
    ap.add_argument("--out", type=Path, required=True)
    args = ap.parse_args()
    args.out.mkdir(parents=True, exist_ok=True)
    pairs = [(e, run) for e in args.envs for run in args.runs if (args.root / f"{e}-{run}").is_dir()]
    if not pairs:
        raise SystemExit(
            f"no run folder <env>-<run> under {args.root} for --envs {args.envs} --runs {args.runs}"
        )
    res = [_env(args.root, e, run, args.out) for e, run in pairs]  # a task lacking one of the runs skips it
    atomic_write_json(args.out / "summary.json", res)
    _figure(res, args.out / "curves.png")
    lines = [
        "# What budget GAIL and SPaCIL need for 0.8 of the expert (issue 17 item 3), one run per method and task",
        "",
        f"`python experiments/spacil/budget_curves.py {args.root} --envs {' '.join(args.envs)} --runs {' '.join(args.runs)} "
        f"--out {args.out}`. Score = (R − R_random) / (R_expert − R_random), test R_expert and R_random; the "
        "curve is the selection evaluations (the quick row's 5 episodes every 5 iterations, on the selection "
        "resets), so a crossing estimates the budget; the kept policy's score is on the 100 test episodes.",
        "",
        "![curves](curves.png)",
        "",
        "| task | method | R_expert | R_random | steps run | first selection ≥ 0.8 | every selection ≥ 0.8 from "
        "| best selection (at) | kept policy: test return (length), score | J / J_raw |",
        "|---|---|---|---|---|---|---|---|---|---|",
    ]
    for r in res:
        first, stays = r["first_selection_at_target"], r["selection_at_target_from"]
        lines.append(
            f"| {r['env']} | {r['method']} | {r['expert_return']:.1f} | {r['random_return']:.1f} | {r['env_steps_total']:,} "
            f"| {f'{first:,}' if first is not None else 'not reached'} "
            f"| {f'{stays:,}' if stays is not None else 'not reached'} "
            f"| {r['max_selection_score']:.3f} ({r['max_selection_step']:,}) "
            + (
                f"| {r['final_return']:.1f} ({r['final_length']:.0f}), {r['final_score']:.3f} "
                f"| {r['final_J']:.3g} / {r['final_J_raw']:.3g} |"
                if r["final_score"] is not None
                else "| not evaluated (stopped before its last iteration) | – |"
            )
        )
    lines.append("")
    atomic_write_bytes(args.out / "report.md", "\n".join(lines).encode())
    print("\n".join(lines))


if __name__ == "__main__":
    main()
