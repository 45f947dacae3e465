"""The report page of a reproduction: ``reports/<experiment>/<preset>/report.md``.

Reads only what the steps wrote (evaluation JSON files, ``eval-model.json``, ``eval-final.json``,
``eval-perturb.json``, demonstration files, the ``compare`` reports' PNGs and the step records) and puts
our numbers beside the paper's. Several seeds are pooled: task errors and costs over all seeds' episodes;
imitation returns, normalized scores and J as the mean over seeds with a 95 % bootstrap interval over seeds,
and GAIL vs SPaCIL paired by seed (one seed: mean ± std over episodes, no interval).
"""

from __future__ import annotations

import json
import math
import shutil
from pathlib import Path
from typing import Any

import numpy as np

from smoothpolicy import runs as run_files
from smoothpolicy.reproduce.spec import (
    CostTable,
    ImitationTable,
    MedianErrorTable,
    ModeTable,
    PerturbTable,
    RobustnessCurves,
    Table,
    TaskErrorTable,
    ZooTable,
    format_seconds,
    level_label,
    run_by_name,
)
from smoothpolicy.runio import atomic_write_bytes, atomic_write_json

MISSING = "–"


def _sci(v: float | None) -> str:
    from smoothpolicy.reporting import sci

    return MISSING if v is None or not math.isfinite(v) else sci(v)


def _row_name(label: str, task: str | None = None) -> str:
    from smoothpolicy.reporting import row_name

    return row_name(label, task)


def _read(path: Path) -> dict[str, Any] | None:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError):
        return None


class _Ctx:
    def __init__(self, plan) -> None:
        self.plan = plan

    def dirs(self, run: str) -> list[Path]:
        return [self.plan.run_path(run, s) for s in self.plan.seeds_of(run)]

    def label(self, run: str) -> str:
        return run_by_name(self.plan.spec, run).label

    def task(self, runs) -> str | None:
        """The task of the first of ``runs`` whose folder has a config (``None`` if none has yet)."""
        from smoothpolicy.runio import UsageError
        from smoothpolicy.runs import open_run

        for run in runs:
            for d in self.dirs(run):
                try:
                    return open_run(d).config.get("task")
                except UsageError:
                    continue
        return None

    def perturb(self, run_dir: Path, noise_scale: str = "absolute", j_states: str = "own") -> dict | None:
        """The run's ``perturb-check`` result on the plan's split, of ``noise_scale`` and of the J state set
        ``j_states`` (``own`` or ``clean``; ``None`` if absent or of another split, scale or state set; files
        without a ``split``, ``noise_scale`` or ``j_state_set`` are of the test split, the absolute scale and
        the own states, the only ones they had)."""
        from smoothpolicy.evaluation.gym import perturb_file_name

        split = getattr(self.plan, "split", "test")
        rec = _read(run_dir / perturb_file_name(split, noise_scale, j_states))
        if rec is None or rec.get("split", "test") != split:
            return None
        if any(row.get("j_state_set", "own") != j_states for row in rec.get("rows", [])):
            return None
        return rec if rec.get("noise_scale", "absolute") == noise_scale else None

    def final(self, run_dir: Path) -> dict | None:
        """A GAIL/SPaCIL training's ``eval-final.json`` on the plan's split (``eval-val-final.json`` for val;
        ``None`` if absent or of another split; files without a ``split`` are of the test split). Training
        steps are the same on both splits and evaluate on test, so a val page has none of these."""
        split = getattr(self.plan, "split", "test")
        rec = _read(run_dir / run_files.eval_file_name("final", split=split))
        return rec if rec is not None and rec.get("split", "test") == split else None

    def episodes(self, run: str, label: str, mode: str = "free") -> dict[str, list] | None:
        """Per-episode lists pooled over the run's seeds, in seed order (``None`` if any seed lacks the
        file, or it is of another split or of an older version without per-episode starts)."""
        from smoothpolicy.reporting import eval_file_name

        split = getattr(self.plan, "split", "test")
        pooled: dict[str, list] = {k: [] for k in ("task_error", "cost", "stable", "failed", "x0", "goal")}
        for d in self.dirs(run):
            rec = _read(d / eval_file_name(label, mode, split))
            if rec is None or rec.get("split") != split or "x0" not in rec.get("episodes", {}):
                return None
            for key in pooled:
                pooled[key] += list(rec["episodes"].get(key, []))
        return pooled


def _ci(values: list, costs: list | None = None) -> dict[str, Any]:
    from smoothpolicy.evaluation.stats import ci_summary

    return ci_summary(values, costs if costs is not None else [0.0] * len(values))


def _bracket(ci: list | None) -> str:
    lo, hi = ci or (None, None)
    return f"[{_sci(lo)}, {_sci(hi)}]"


def _with_ci(v: float | None, ci: list | None) -> str:
    return f"{_sci(v)} {_bracket(ci)}"


def _paired_section(t: TaskErrorTable, ctx: _Ctx) -> list[str]:
    """Paired differences of the mean and median task error between every two runs, pooled over seeds."""
    from smoothpolicy.evaluation import check_paired, paired_table
    from smoothpolicy.reporting import paired_rows_table

    if len(t.runs) < 2:
        return []
    per_label = []
    for d in t.disturbances:
        eps = {ctx.label(r): ctx.episodes(r, d, t.mode) for r in t.runs}
        eps = {k: v for k, v in eps.items() if v is not None}
        if len(eps) < 2:
            continue
        check_paired({k: {"episodes": v} for k, v in eps.items()}, what="pooled evaluations")
        per_label.append((d, paired_table(eps, ("task_error_mean", "task_error_median"))))
    if not per_label:
        return []
    return [
        "",
        f"Paired differences of the task error (m), A − B over the same episodes{_pooled(ctx, t.runs)}, with the "
        '95 % paired-bootstrap interval; "A is better than B" only when the interval excludes 0:',
        "",
        paired_rows_table(per_label),
    ]


def _task_error_table(t: TaskErrorTable, ctx: _Ctx) -> str:
    from smoothpolicy.evaluation.stats import error_summary

    cols = [ctx.label(r) for r in t.runs] + [c for c, _ in t.paper]
    mean_rows = ["| Disturbance | " + " | ".join(cols) + " |", "|---|" + "---|" * len(cols)]
    med_rows = [
        "| Disturbance | " + " | ".join(ctx.label(r) for r in t.runs) + " |",
        "|---|" + "---|" * len(t.runs),
    ]
    for d in t.disturbances:
        cells, meds = [], []
        for r in t.runs:
            ep = ctx.episodes(r, d, t.mode)
            if ep is None:
                cells.append(MISSING)
                meds.append(MISSING)
                continue
            s = error_summary(ep["task_error"])
            ci = _ci(ep["task_error"], ep["cost"])
            miss = f" ({s['task_error_missing']} diverged)" if s["task_error_missing"] else ""
            cells.append(
                f"{_sci(s['task_error_mean'])} ± {_sci(s['task_error_std'])} "
                f"{_bracket(ci['task_error_mean_ci95'])}{miss}"
            )
            fails = sum(bool(f) for f in ep["failed"])
            meds.append(
                f"{_with_ci(s['task_error_median'], ci['task_error_median_ci95'])} · {fails}/{len(ep['failed'])}"
            )
        cells += [dict(vals).get(d, MISSING) for _, vals in t.paper]
        mean_rows.append(f"| {_row_name(d, ctx.task(t.runs))} | " + " | ".join(cells) + " |")
        med_rows.append(f"| {_row_name(d, ctx.task(t.runs))} | " + " | ".join(meds) + " |")
    mode = "" if t.mode == "free" else f", {t.mode} mode"
    return "\n".join(
        [
            f"Task error (m), {ctx.plan.split} split, mean ± std over the episodes{_pooled(ctx, t.runs)}{mode} "
            "and the mean's 95 % bootstrap interval (VERONICA Table 1 layout):",
            "",
            *mean_rows,
            "",
            "Median task error (m) [95 % bootstrap interval] · failed roll-outs (the task's failure rule, "
            "docs/EVALUATION.md):",
            "",
            *med_rows,
            *_paired_section(t, ctx),
        ]
    )


def _pooled(ctx: _Ctx, runs) -> str:
    n = max(len(ctx.plan.seeds_of(r)) for r in runs)
    return f", pooled over {n} seeds" if n > 1 else ""


def _cost_table(t: CostTable, ctx: _Ctx) -> str:
    from smoothpolicy.evaluation.stats import as_costs, cost_percentiles

    head = " | ".join(f"{q}th-percentile cost" if q != 50 else "median cost" for q in t.percentiles)
    rows = [f"| run | {head} | unstable roll-outs |", "|---|" + "---|" * (len(t.percentiles) + 1)]
    blank = " | ".join(MISSING for _ in t.percentiles)
    if t.baseline_task is not None:
        split = getattr(ctx.plan, "split", "test")
        files = sorted(
            (ctx.plan.runs_root / ".to-baseline").glob(f"to-baseline-{t.baseline_task}-{split}-seed*-n*.npz")
        )
        cost = None
        if files:
            try:
                with np.load(files[0], allow_pickle=False) as z:
                    cost = as_costs(np.array(z["cost"]))
            except (OSError, KeyError, ValueError):
                cost = None
        cells = (
            blank
            if cost is None
            else " | ".join(_sci(v) for v in cost_percentiles(cost, list(t.percentiles)))
        )
        rows.append(f"| TO baseline (open-loop replay, undisturbed) | {cells} | – |")
    for r in t.runs:
        ep = ctx.episodes(r, t.disturbance)
        if ep is None:
            rows.append(f"| {ctx.label(r)} | {blank} | {MISSING} |")
            continue
        c = as_costs(ep["cost"])
        cells = " | ".join(_sci(v) for v in cost_percentiles(c, list(t.percentiles)))
        unstable = sum(not s for s in ep["stable"])
        rows.append(f"| {ctx.label(r)} | {cells} | {unstable}/{len(ep['stable'])} |")
    return "\n".join(
        [
            f"Episode cost, {_row_name(t.disturbance).lower()} (stability: cost ≤ 2 × the TO "
            "baseline's largest; docs/EVALUATION.md):",
            "",
            *rows,
        ]
    )


def _median_table(t: MedianErrorTable, ctx: _Ctx) -> str:
    from smoothpolicy.evaluation.stats import error_summary

    ours = []
    for r in t.runs:
        ep = ctx.episodes(r, t.disturbance)
        ours.append(
            MISSING
            if ep is None
            else _with_ci(
                error_summary(ep["task_error"])["task_error_median"],
                _ci(ep["task_error"], ep["cost"])["task_error_median_ci95"],
            )
        )
    label = ctx.label(t.runs[0])
    rows = [
        "| | " + " | ".join(t.columns) + " |",
        "|---|" + "---|" * len(t.columns),
        f"| ours ({label}) | " + " | ".join(ours) + " |",
    ]
    if t.paper:
        rows.append(f"| paper ({label}) | " + " | ".join(v or MISSING for v in t.paper) + " |")
    return "\n".join(
        [
            f"Median task error (m) [95 % bootstrap interval], {ctx.plan.split} split, "
            f"{_row_name(t.disturbance).lower()}{_pooled(ctx, t.runs)}:",
            "",
            *rows,
        ]
    )


def _mode_table(t: ModeTable, ctx: _Ctx) -> str:
    rows = [
        "| mode | TO model: median / mean ± std (m) | "
        + " | ".join(f"MuJoCo {_row_name(d)}: mean ± std (m)" for d in t.disturbances)
        + " |",
        "|---|---|" + "---|" * len(t.disturbances),
    ]
    from smoothpolicy.evaluation.stats import error_summary

    for mode in ("free", "holding"):
        model = []
        for d in ctx.dirs(t.run):
            m = (_read(d / run_files.eval_file_name("model")) or {}).get("modes", {}).get(mode)
            if m:
                model += [e for e in m["task_error"] if e is not None]
        if model:
            s = error_summary(model)
            cell0 = (
                f"{_sci(s['task_error_median'])} / {_sci(s['task_error_mean'])} ± {_sci(s['task_error_std'])}"
            )
        else:
            cell0 = MISSING
        cells = []
        for d in t.disturbances:
            ep = ctx.episodes(t.run, d, mode)
            if ep is None:
                cells.append("not evaluated")
            else:
                s = error_summary(ep["task_error"])
                cells.append(f"{_sci(s['task_error_mean'])} ± {_sci(s['task_error_std'])}")
        rows.append(f"| {mode} | {cell0} | " + " | ".join(cells) + " |")
    return "\n".join(
        ["Task error per grasp mode (the same initial states and goals in both modes):", "", *rows]
    )


def _mean_std(values: list[float], per_episode_std: float | None = None) -> str:
    if not values:
        return MISSING
    if len(values) == 1:
        return f"{values[0]:.2f}" + ("" if per_episode_std is None else f" ± {per_episode_std:.2f}")
    return f"{np.mean(values):.2f} ± {np.std(values):.2f}"


def _j(values: list[float]) -> str:
    if not values:
        return MISSING
    if len(values) == 1:
        return f"{values[0]:.4g}"
    return f"{np.mean(values):.4g} ± {np.std(values):.2g}"


def _imitation_table(t: ImitationTable, ctx: _Ctx) -> str:
    """SPaCIL Tables 1–2: with one seed, mean ± std over episodes; with more, intervals over seeds and the
    paired GAIL-vs-SPaCIL block (:func:`_imitation_seeds_table`)."""
    if len(ctx.plan.seeds) >= 2:
        return _imitation_seeds_table(t, ctx)
    ret, jj = dict(t.paper_return), dict(t.paper_j)
    rows = ["| env | | return (ours) | return (paper) | J (ours) | J (paper) |", "|---|---|---|---|---|---|"]
    for env, expert, demos, gail, spacil in t.envs:
        pr, pj = ret.get(env, ("", "", "")), jj.get(env, ("", "", ""))
        row0 = _expert_row(ctx, expert)
        rows.append(
            f"| {env} | Expert | {_mean_std([row0['return_mean']], row0['return_std']) if row0 else MISSING} "
            f"| {pr[0] or MISSING} | {_j([row0['J']]) if row0 else MISSING} | {pj[0] or MISSING} |"
        )
        rows.append(
            f"| {env} | Demonstrations | {_demo_cell(ctx, demos)} | {MISSING} | {MISSING} | {MISSING} |"
        )
        for k, (name, run) in enumerate((("GAIL", gail), ("SPaCIL", spacil)), 1):
            recs = [r for r in (ctx.final(d) for d in ctx.dirs(run)) if r]
            rs = [r["return_mean"] for r in recs]
            std = recs[0].get("return_std") if len(recs) == 1 else None
            rows.append(
                f"| {env} | {name} | {_mean_std(rs, std)} | {pr[k] or MISSING} | {_j([r['J'] for r in recs])} "
                f"| {pj[k] or MISSING} |"
            )
    head = (
        "Average return and smoothness J (SPaCIL Tables 1 and 2); ours: mean ± std over episodes (one seed, "
        "no interval); '–': not given (paper) or not run."
    )
    return "\n".join([_imitation_head(head, ctx), "", *rows])


def _imitation_head(head: str, ctx: _Ctx) -> str:
    if getattr(ctx.plan, "split", "test") != "test":
        head += (
            f" {ctx.plan.split} split: the GAIL/SPaCIL rows read eval-{ctx.plan.split}-final.json, which the "
            "trainings write only with `--set final_eval_split=val` (their eval-final.json is the test split's)."
        )
    return head


def _expert_row(ctx: _Ctx, expert: str) -> dict[str, Any]:
    """The noise-0 row of the expert's ``perturb-check`` on the plan's split (``{}`` if not run yet)."""
    ex = ctx.perturb(ctx.dirs(expert)[0])
    return (ex or {}).get("rows", [{}])[0]


def _demo_cell(ctx: _Ctx, demos: str) -> str:
    path = ctx.dirs(demos)[0]
    if not path.is_file():
        return MISSING
    from smoothpolicy.datasets import DemonstrationDataset

    dd = DemonstrationDataset.load(path)
    return f"{dd.returns.mean():.2f} ± {dd.returns.std():.2f} ({dd.num_episodes} episodes)"


IMITATION_JSON = "imitation.json"
_REFERENCE_RETURNS: dict[tuple[str, str, str, int], dict[str, Any]] = {}  # one computation per process


def _reference_return(
    kind: str, env_id: str | None, split: str, episodes: int
) -> tuple[dict[str, Any] | None, str | None]:
    """``(record, None)`` or ``(None, why not)`` of a reference policy, ``kind`` ``"random"``
    (``R_random``, :func:`~smoothpolicy.evaluation.random_policy_return`) or ``"zero"``
    (:func:`~smoothpolicy.evaluation.zero_action_return`); computed once per kind, env, split and count."""
    import gymnasium as gym

    from smoothpolicy.evaluation import random_policy_return, zero_action_return
    from smoothpolicy.runio import UsageError

    if not env_id:
        return None, "the environment id is not known"
    key = (kind, env_id, split, int(episodes))
    if key not in _REFERENCE_RETURNS:
        fn = random_policy_return if kind == "random" else zero_action_return
        try:
            _REFERENCE_RETURNS[key] = fn(env_id, episodes=episodes, split=split)
        except (ImportError, UsageError, ValueError, gym.error.Error) as exc:
            return None, f"{type(exc).__name__}: {exc}"
    return dict(_REFERENCE_RETURNS[key]), None


def _zero_block(
    zero: dict[str, Any] | None, recs: dict[str, dict[int, dict]], expert: float | None, random: float | None
) -> dict[str, Any] | None:
    """The zero action's record with its normalized score and each method's gain over it, paired by reset
    (:func:`~smoothpolicy.evaluation.gain_over_reference`); ``None`` without the zero action's return."""
    from smoothpolicy.evaluation import gain_over_reference, normalized_score

    if zero is None:
        return None
    score = None
    if expert is not None and random is not None:
        try:
            score = float(normalized_score(zero["return_mean"], expert, random))
        except ValueError:
            score = None
    return {
        **zero,
        "score": score,
        "gain": {name: gain_over_reference(r, zero) for name, r in recs.items()},
    }


def imitation_numbers(t: ImitationTable, ctx: _Ctx) -> list[dict[str, Any]]:
    """Per environment: the expert's noise-0 perturb-check row, ``R_random`` and the zero action's return on
    the plan's split (computed here when the expert and a GAIL or SPaCIL seed have results),
    :func:`smoothpolicy.evaluation.imitation_comparison` of the per-seed final records, and ``zero_action``:
    the zero action's record, its normalized score and each method's gain over it paired by reset (all
    also written to ``imitation.json``)."""
    from smoothpolicy.evaluation import imitation_comparison
    from smoothpolicy.evaluation.gym import RANDOM_POLICY_EPISODES

    split = getattr(ctx.plan, "split", "test")
    out = []
    for env, expert, _demos, gail, spacil in t.envs:
        row0 = _expert_row(ctx, expert)
        recs = {}
        for name, run in (("GAIL", gail), ("SPaCIL", spacil)):
            finals = ((s, ctx.final(d)) for s, d in zip(ctx.plan.seeds_of(run), ctx.dirs(run)))
            recs[name] = {int(s): r for s, r in finals if r}
        expert_return = row0.get("return_mean")
        random = why = zero = zero_why = None
        if expert_return is not None and (recs["GAIL"] or recs["SPaCIL"]):
            ex = ctx.perturb(ctx.dirs(expert)[0]) or {}
            env_id = ex.get("env_id") or getattr(run_by_name(ctx.plan.spec, gail).call, "env", None)
            n = int(row0.get("episodes", RANDOM_POLICY_EPISODES))
            random, why = _reference_return("random", env_id, split, n)
            zero, zero_why = _reference_return("zero", env_id, split, n)
        nums = imitation_comparison(
            recs["GAIL"],
            recs["SPaCIL"],
            expert_return=expert_return,
            random_return=None if random is None else random["return_mean"],
        )
        expert_rec = {
            k: row0[k] for k in ("return_mean", "return_std", "J", "J_raw", "episodes") if k in row0
        }
        out.append(
            {
                "env": env,
                "split": split,
                "expert": expert_rec or None,
                "random": random,
                "random_error": why,
                **nums,
                "zero_action": _zero_block(
                    zero, recs, expert_return, None if random is None else random["return_mean"]
                ),
                "zero_action_error": zero_why,
            }
        )
    return out


def _fmt(v: float | None, spec: str) -> str:
    return MISSING if v is None or not math.isfinite(v) else format(v, spec)


def _seed_cell(stat: dict[str, Any] | None, spec: str, n_plan: int) -> str:
    """``mean [lo, hi]`` over seeds, the number of seeds when some are missing; one seed: no interval."""
    if stat is None:
        return MISSING
    n = len(stat["seeds"])
    if stat["ci95"] is None:
        return f"{_fmt(stat['mean'], spec)} (1 seed, no interval)"
    lo, hi = stat["ci95"]
    cell = f"{_fmt(stat['mean'], spec)} [{_fmt(lo, spec)}, {_fmt(hi, spec)}]"
    return cell + (f" ({n}/{n_plan} seeds)" if n < n_plan else "")


def _paired_cell(q: dict[str, Any] | None, key: str, spec: str) -> str:
    if q is None:
        return MISSING
    lo, hi = q["ci95"]
    return f"{_fmt(q[key], spec)} [{_fmt(lo, spec)}, {_fmt(hi, spec)}]: {q['sentence']}"


def _references(num: dict[str, Any]) -> str:
    """The line stating R_expert and R_random of one environment."""
    env, ex, rnd = num["env"], num["expert"], num["random"]
    if ex is None:
        return f"{env}: no expert return yet (no normalized score)."
    text = (
        f"{env}: R_expert = {ex['return_mean']:.2f} (the expert's `perturb-check` return, noise 0, "
        f"{num['split']} split, {ex.get('episodes', '?')} episodes), "
    )
    if rnd is None:
        why = num["random_error"] or "no GAIL/SPaCIL result yet"
        return text + f"R_random not computed ({why})."
    seeds = rnd["reset_seeds"]
    text += (
        f"R_random = {rnd['return_mean']:.2f} ± {rnd['return_std']:.2f} (uniformly random actions, "
        f"{rnd['episodes']} episodes from resets {seeds[0]}…{seeds[-1]}, action seed {rnd['action_seed']})"
    )
    text += f"; {num['score_error']}" if num["score_error"] else ""
    zero = num.get("zero_action")
    if zero is not None:
        score = "" if zero["score"] is None else f", normalized score {zero['score']:.3f}"
        text += (
            f"; the zero action (the action 0 at every step, the same resets): {zero['return_mean']:.2f} "
            f"± {zero['return_std']:.2f}{score}"
        )
    elif num.get("zero_action_error"):
        text += f"; the zero action's return not computed ({num['zero_action_error']})"
    return text + "."


def _zero_gain_lines(nums: list[dict[str, Any]], n_plan: int) -> list[str]:
    """The table of each method's gain over the zero action (none when no environment has it)."""
    have = [n for n in nums if n.get("zero_action") is not None]
    if not have:
        return []
    out = [
        "Gain over the zero action, paired by reset: each seed's mean over episodes of its return minus the "
        "zero action's return from the same reset, then the mean over seeds [95 % percentile-bootstrap "
        "interval over seeds]. The normalized score's 0 is a random policy; on a task that charges for "
        "control (Reacher) doing nothing scores well above it, and a method whose gain's interval reaches 0 "
        "has not been shown to do better than doing nothing.",
        "",
        "| env | zero action: return (normalized score) | GAIL − zero action | SPaCIL − zero action |",
        "|---|---|---|---|",
    ]
    for n in have:
        z = n["zero_action"]
        score = MISSING if z["score"] is None else f"{z['score']:.3f}"
        cells = [_seed_cell(z["gain"].get(m), ".2f", n_plan) for m in ("GAIL", "SPaCIL")]
        out.append(f"| {n['env']} | {z['return_mean']:.2f} ({score}) | {cells[0]} | {cells[1]} |")
    return [*out, ""]


def _imitation_seeds_table(t: ImitationTable, ctx: _Ctx) -> str:
    """Two seeds or more: each GAIL/SPaCIL cell is the mean over seeds with its 95 % bootstrap interval over
    seeds; a paired SPaCIL-vs-GAIL table and issue 17's target per environment follow."""
    from smoothpolicy.evaluation.stats import BOOTSTRAP_RESAMPLES

    nums = imitation_numbers(t, ctx)
    atomic_write_json(ctx.plan.report_dir / IMITATION_JSON, nums)
    n_plan = len(ctx.plan.seeds)
    ret, jj = dict(t.paper_return), dict(t.paper_j)
    rows = [
        "| env | | return (ours) | return (paper) | normalized score (ours) | J (ours) | J (paper) | J_raw (ours) |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for (env, _expert, demos, _gail, _spacil), num in zip(t.envs, nums, strict=True):
        pr, pj = ret.get(env, ("", "", "")), jj.get(env, ("", "", ""))
        ex = num["expert"]
        if ex:
            rows.append(
                f"| {env} | Expert | {_mean_std([ex['return_mean']], ex.get('return_std'))} | {pr[0] or MISSING} "
                f"| 1 (reference) | {_j([ex['J']]) if 'J' in ex else MISSING} | {pj[0] or MISSING} "
                f"| {_j([ex['J_raw']]) if 'J_raw' in ex else MISSING} |"
            )
        else:
            rows.append(
                f"| {env} | Expert | {MISSING} | {pr[0] or MISSING} | {MISSING} | {MISSING} | {pj[0] or MISSING} | {MISSING} |"
            )
        rows.append(
            f"| {env} | Demonstrations | {_demo_cell(ctx, demos)} | {MISSING} | {MISSING} | {MISSING} | {MISSING} "
            f"| {MISSING} |"
        )
        for k, name in enumerate(("GAIL", "SPaCIL"), 1):
            m = num["methods"][name]
            rows.append(
                f"| {env} | {name} | {_seed_cell(m['return'], '.2f', n_plan)} | {pr[k] or MISSING} "
                f"| {_seed_cell(m['score'], '.3f', n_plan)} | {_seed_cell(m['J'], '.4g', n_plan)} "
                f"| {pj[k] or MISSING} | {_seed_cell(m['J_raw'], '.4g', n_plan)} |"
            )
    head = (
        f"Average return, normalized score and smoothness J (SPaCIL Tables 1 and 2); ours: GAIL and SPaCIL "
        f"as the mean over the {n_plan} seeds [95 % percentile-bootstrap interval over seeds, "
        f"{BOOTSTRAP_RESAMPLES:,} resamples] (the seeds present, when fewer); the expert (one run) as mean ± std "
        "over its episodes; the paper's '±' is over 5 seeds; '–': not given (paper) or not run."
    )
    out = [_imitation_head(head, ctx), "", *rows, ""]
    out += [
        "Normalized score = (R − R_random) / (R_expert − R_random) of each seed's return, on the same split "
        "(0: a uniformly random policy, 1: the expert):",
        "",
        *(f"- {_references(num)}" for num in nums),
        "",
        *_zero_gain_lines(nums, n_plan),
        "SPaCIL vs GAIL, paired over the seeds both have (same seeds, same demonstrations): the return "
        "difference SPaCIL − GAIL and the ratios of the mean J, each with its 95 % percentile-bootstrap "
        'interval over seeds (the two runs of a seed resampled together). "A is better than B" only when the '
        "interval excludes 0 (a ratio: 1); a higher return and a lower J are better. Over few seeds the "
        "percentile bootstrap is narrow (over 2 seeds it spans about the two values): read a verdict on fewer "
        "than 5 seeds as indicative.",
        "",
        "| env | paired seeds | return SPaCIL − GAIL | J SPaCIL / GAIL | J_raw SPaCIL / GAIL |",
        "|---|---|---|---|---|",
    ]
    for num in nums:
        p = num["paired"]
        seeds = ", ".join(map(str, p["seeds"])) or MISSING
        out.append(
            f"| {num['env']} | {seeds} | {_paired_cell(p['return_difference'], 'difference', '.2f')} "
            f"| {_paired_cell(p['J_ratio'], 'ratio', '.3f')} | {_paired_cell(p['J_raw_ratio'], 'ratio', '.3f')} |"
        )
    out.append("")
    out += [f"- {num['env']}, issue 17's target: {num['target']['text']}" for num in nums]
    return "\n".join(out)


def _perturb_table(t: PerturbTable, ctx: _Ctx) -> str:
    if t.j_states == "clean":
        return _perturb_seeds_table(t, ctx)
    if t.noise_scale != "absolute":
        return _relative_perturb_table(t, ctx)
    paper = {env: dict(levels) for env, levels in t.paper}
    out = []
    for env, run in t.envs:
        rows = [
            "| noise std | return (ours) | return (paper) | J (ours) | J (paper) |",
            "|---|---|---|---|---|",
        ]
        levels = _perturb_levels(t, ctx, run)
        for lvl in sorted(set(levels) | set(paper.get(env, {})), key=float):
            ours = levels.get(lvl, [])
            std = ours[0]["return_std"] if len(ours) == 1 else None
            g, j = paper.get(env, {}).get(lvl, (MISSING, MISSING))
            rows.append(
                f"| {lvl} | {_mean_std([r['return_mean'] for r in ours], std)} | {g} | "
                f"{_j([r['J'] for r in ours])} | {j} |"
            )
        out += [f"**{env}** (SPaCIL run; SPaCIL Table 4 beside):", "", *rows, ""]
    return "\n".join(out).rstrip()


def _perturb_levels(t: PerturbTable, ctx: _Ctx, run: str) -> dict[str, list[dict]]:
    """The rows of ``run``'s perturb-check files of the table's scale, by noise level, over its seeds."""
    levels: dict[str, list[dict]] = {}
    for rec in (r for r in (ctx.perturb(d, t.noise_scale) for d in ctx.dirs(run)) if r):
        for row in rec["rows"]:
            levels.setdefault(f"{row['noise_std']:g}", []).append(row)
    return levels


def perturb_seeds_header(noise_scale: str) -> list[str]:
    """The header rows of a Table-4-over-seeds table (``noise_scale`` "absolute" or "relative")."""
    unit = "noise / RMS" if noise_scale == "relative" else "noise std"
    return [
        f"| {unit} | seeds | return | J | J_raw | J / J(noise 0), paired by seed | J rises? |",
        "|---|---|---|---|---|---|---|",
    ]


def _j_ratio_cells(ratio: dict | None) -> tuple[str, str]:
    """A level's J / J(noise 0) paired by seed (``perturbation_over_seeds``' ``J_ratio``) as two table cells:
    the ratio with its interval, and whether J rises (only where the interval lies above 1)."""
    if ratio is None:
        return MISSING, MISSING
    lo, hi = ratio["ci95"]
    verdict = {True: "yes (interval above 1)", False: "no: lower (interval below 1)"}.get(
        ratio["rises"], "no significant change"
    )
    return f"{ratio['ratio']:.3f} [{lo:.3f}, {hi:.3f}]", verdict


def perturb_seeds_row(level: dict, n_plan: int) -> str:
    """One level of ``perturbation_over_seeds``' summary as a table row (``n_plan``: the seeds planned, so
    that a cell over fewer says how many it has)."""
    ratio, verdict = _j_ratio_cells(level["J_ratio"])
    n = len((level["J"] or {}).get("seeds", []))
    ret, j, j_raw = (
        _seed_cell(level[k], f, n_plan) for k, f in (("return", ".1f"), ("J", ".4g"), ("J_raw", ".4g"))
    )
    return f"| {level['noise_std']:g} | {n} | {ret} | {j} | {j_raw} | {ratio} | {verdict} |"


def _perturb_seeds_table(t: PerturbTable, ctx: _Ctx) -> str:
    """Per environment: each level's return and J over training seeds with 95 % intervals, and J at the level
    against J at noise 0 paired by seed (:func:`smoothpolicy.evaluation.perturbation_over_seeds`)."""
    from smoothpolicy.evaluation import perturbation_over_seeds

    out = []
    for env, run in t.envs:
        records, n_plan = {}, len(ctx.plan.seeds_of(run))
        for seed, d in zip(ctx.plan.seeds_of(run), ctx.dirs(run)):
            rec = ctx.perturb(d, t.noise_scale, t.j_states)
            if rec is not None:
                records[seed] = rec
        rows = perturb_seeds_header(t.noise_scale)
        summary = perturbation_over_seeds(records) if records else {"levels": []}
        rows += [perturb_seeds_row(lv, n_plan) for lv in summary["levels"]]
        if not summary["levels"]:
            rows.append("| " + " | ".join([MISSING] * 7) + " |")
        scale = (
            "noise std of each weight/bias tensor = level × its RMS"
            if t.noise_scale == "relative"
            else "N(0, std²) on every parameter (the paper's)"
        )
        out += [
            f"**{env}** (SPaCIL runs, {scale}; every level's J on the unperturbed policy's states, "
            "`--j-states clean`; mean [95 % bootstrap interval over training seeds]):",
            "",
            *rows,
            "",
        ]
    return "\n".join(out).rstrip()


def _relative_perturb_table(t: PerturbTable, ctx: _Ctx) -> str:
    out = []
    for env, run in t.envs:
        rows = ["| noise / RMS | return (ours) | J (ours) | J_raw (ours) |", "|---|---|---|---|"]
        levels = _perturb_levels(t, ctx, run)
        for lvl in sorted(levels, key=float):
            ours = levels[lvl]
            std = ours[0]["return_std"] if len(ours) == 1 else None
            rows.append(
                f"| {lvl} | {_mean_std([r['return_mean'] for r in ours], std)} | {_j([r['J'] for r in ours])} "
                f"| {_j([r['J_raw'] for r in ours if 'J_raw' in r])} |"
            )
        if not levels:
            rows.append(f"| {MISSING} | {MISSING} | {MISSING} | {MISSING} |")
        out += [
            f"**{env}** (SPaCIL run; noise std of each weight/bias tensor = level × its RMS, all-zero tensors "
            "unperturbed; not in the paper):",
            "",
            *rows,
            "",
        ]
    return "\n".join(out).rstrip()


# ------------------------------------------------------------------------------ robustness curves
ROBUSTNESS_JSON = "robustness.json"


def _finite(v: float | None) -> float | None:
    return None if v is None or not math.isfinite(v) else float(v)


def _level_name(kind: str, level: str) -> str:
    if float(level) == 0.0:
        return ("ζ = 0" if kind != "mass" else "Δ = 0") + " (undisturbed)"
    return f"ζ = {level}" if kind != "mass" else f"Δ = {level.replace('-', '−')} kg"


def claim_test(
    claim: dict[str, Any] | None, against: dict[str, dict[str, Any] | None], *, claim_label: str
) -> dict[str, Any]:
    """The claim at one disturbance: the claimed run's mean task error is below each other run's with the
    paired interval below 0, and none of its roll-outs fails.

    Args:
        claim: the claimed run's per-episode lists (``task_error``, ``failed``, ``x0``, ``goal``) pooled over
            seeds in seed order, or ``None`` if not evaluated.
        against: ``{label: the same of another run}``; episode ``i`` must be the same start, goal and noise.
        claim_label: how sentences name the claimed run.

    Returns:
        ``{"below": {"holds", "pairs": [{"b", "difference", "ci95", "verdict", "sentence", "episodes"}]},
        "no_failure": {"holds", "failed", "episodes"}}``; ``holds`` is ``None`` when an evaluation is missing.
    """
    from smoothpolicy.evaluation import check_paired, paired_difference, verdict_sentence

    missing = claim is None or any(v is None for v in against.values())
    pairs, below = [], not missing
    for name, other in against.items():
        if claim is None or other is None:
            pairs.append(
                {"b": name, "difference": None, "ci95": [None, None], "verdict": None, "sentence": None}
            )
            continue
        check_paired({claim_label: {"episodes": claim}, name: {"episodes": other}}, what="pooled evaluations")
        d = paired_difference(claim["task_error"], other["task_error"], "task_error_mean")
        pairs.append(
            {
                "b": name,
                "difference": d["difference"],
                "ci95": d["ci95"],
                "verdict": d["verdict"],
                "sentence": verdict_sentence(claim_label, name, d["verdict"]),
                "episodes": len(claim["task_error"]),
            }
        )
        below = below and d["verdict"] == "A"
    failed = None if claim is None else int(sum(bool(f) for f in claim["failed"]))
    n = None if claim is None else len(claim["failed"])
    return {
        "below": {
            "holds": None if missing else below,
            "pairs": pairs,
        },
        "no_failure": {"holds": None if failed is None else failed == 0, "failed": failed, "episodes": n},
    }


def robustness_numbers(t: RobustnessCurves, ctx: _Ctx) -> dict[str, Any]:
    """The numbers of the robustness section (also written to ``robustness.json``): per panel, run and
    level the task-error mean (finite episodes) with its 95 % bootstrap interval, the failed and diverged
    counts, pooled over episodes × seeds; the claimed run's paired differences at every level; the claim."""
    from smoothpolicy.evaluation import bootstrap_ci
    from smoothpolicy.evaluation.stats import error_summary

    cache: dict[tuple[str, str], dict[str, list] | None] = {}

    def eps(run: str, label: str) -> dict[str, list] | None:
        if (run, label) not in cache:
            cache[(run, label)] = ctx.episodes(run, label)
        return cache[(run, label)]

    cell_cache: dict[tuple[str, str], dict[str, Any]] = {}

    def cell(run: str, label: str) -> dict[str, Any]:
        if (run, label) not in cell_cache:
            ep = eps(run, label)
            if ep is None:
                none = dict.fromkeys(("mean", "failed", "episodes", "diverged"))
                cell_cache[(run, label)] = {**none, "ci95": [None, None]}
            else:
                s = error_summary(ep["task_error"])
                cell_cache[(run, label)] = {
                    "mean": _finite(s["task_error_mean"]),
                    "ci95": bootstrap_ci(ep["task_error"], "task_error_mean"),
                    "failed": int(sum(bool(f) for f in ep["failed"])),
                    "episodes": len(ep["task_error"]),
                    "diverged": int(s["task_error_missing"]),
                }
        return cell_cache[(run, label)]

    panels = []
    for kind, levels in t.panels:
        curves = []
        for run in t.runs:
            cells = [cell(run, level_label(kind, lv)) for lv in levels]
            curves.append(
                {
                    "run": run,
                    "label": ctx.label(run),
                    "levels": [float(lv) for lv in levels],
                    "disturbances": [level_label(kind, lv) for lv in levels],
                    **{
                        key: [c[key] for c in cells]
                        for key in ("mean", "ci95", "failed", "episodes", "diverged")
                    },
                }
            )
        panels.append({"kind": kind, "curves": curves})
    out: dict[str, Any] = {
        "split": ctx.plan.split,
        "seeds": list(ctx.plan.seeds),
        "statistic": "task_error_mean",
        "panels": panels,
    }
    if t.claim_run is not None:
        name = ctx.label(t.claim_run)
        per_level = []
        for label in t.disturbances:
            others = {ctx.label(r): eps(r, label) for r in t.claim_against}
            res = claim_test(eps(t.claim_run, label), others, claim_label=name)
            per_level.append({"disturbance": label, **res})
        out["claim"] = {
            "run": name,
            "against": [ctx.label(r) for r in t.claim_against],
            "disturbance": t.claim_disturbance,
            **next(p for p in per_level if p["disturbance"] == t.claim_disturbance),
        }
        out["paired"] = per_level
    return out


def _holds(v: bool | None) -> str:
    return (
        "**not tested** (evaluations missing)" if v is None else ("**holds**" if v else "**does not hold**")
    )


def _diff_cell(pair: dict[str, Any]) -> str:
    if pair.get("verdict") is None:
        return MISSING
    return f"{_sci(pair['difference'])} {_bracket(pair['ci95'])}: {pair['sentence']}"


def _robustness(t: RobustnessCurves, ctx: _Ctx) -> str:
    from smoothpolicy.reporting import plot_robustness, row_name
    from smoothpolicy.reporting.robustness import TITLES

    nums = robustness_numbers(t, ctx)
    out_dir = ctx.plan.report_dir
    atomic_write_json(out_dir / ROBUSTNESS_JSON, nums)
    labels = [ctx.label(r) for r in t.runs]
    n_seeds = len(ctx.plan.seeds)
    counts = {e for p in nums["panels"] for c in p["curves"] for e in c["episodes"] if e}
    per_seed = {e // n_seeds for e in counts}
    pooled = (
        f"{n_seeds} seeds × {per_seed.pop()} episodes" if len(per_seed) == 1 else f"{n_seeds} seeds' episodes"
    )
    rows = [
        "| Disturbance | level | " + " | ".join(labels) + " |",
        "|---|---|" + "---|" * len(labels),
    ]
    for (kind, levels), panel in zip(t.panels, nums["panels"], strict=True):
        for i, lv in enumerate(levels):
            cells = []
            for c in panel["curves"]:
                if c["episodes"][i] is None:
                    cells.append(MISSING)
                    continue
                div = f" ({c['diverged'][i]} diverged)" if c["diverged"][i] else ""
                cells.append(
                    f"{_sci(c['mean'][i])} {_bracket(c['ci95'][i])} · {c['failed'][i]}/{c['episodes'][i]}{div}"
                )
            rows.append(
                f"| {TITLES.get(kind, (kind,))[0]} | {_level_name(kind, lv)} | " + " | ".join(cells) + " |"
            )
    lines = [
        f"### Task error and failures against the disturbance level ({ctx.plan.split} split)",
        "",
        f"Task error (m): mean over the roll-outs that did not diverge [95 % bootstrap interval], pooled over "
        f"{pooled}; then failed roll-outs / roll-outs by the task's failure rule (docs/EVALUATION.md: diverged, "
        "or the end effector more than 0.10 m from the goal). The undisturbed evaluation is the level 0 of "
        f"every panel. The same numbers are in `{ROBUSTNESS_JSON}`.",
        "",
        *rows,
        "",
    ]
    if any(m is not None for p in nums["panels"] for c in p["curves"] for m in c["mean"]):
        first, second = plot_robustness(nums["panels"], out_dir, pooled=pooled)
        lines += [
            "Task error against the level, one line per regularizer (band: the mean's 95 % bootstrap interval):",
            "",
            f"![Task error against the disturbance level]({first.name})",
            "",
            "Failed roll-outs against the level:",
            "",
            f"![Failed roll-outs against the disturbance level]({second.name})",
            "",
        ]
    else:
        lines += ["(No evaluation yet: figures are drawn once the evaluations exist.)", ""]
    claim = nums.get("claim")
    if claim is None:
        return "\n".join(lines).rstrip()
    name, against, where = claim["run"], claim["against"], claim["disturbance"]
    head = " | ".join(f"{name} − {b}: mean task error (m) [95 % paired interval]" for b in against)
    rows = [f"| Disturbance | {head} | {name} failed |", "|---|" + "---|" * (len(against) + 1)]
    for p in nums["paired"]:
        nf = p["no_failure"]
        fails = MISSING if nf["failed"] is None else f"{nf['failed']}/{nf['episodes']}"
        diffs = " | ".join(_diff_cell(q) for q in p["below"]["pairs"])
        rows.append(f"| {row_name(p['disturbance'])} | {diffs} | {fails} |")
    vs = " and ".join(f"{b}'s" for b in against)
    pair_txt = "; ".join(f"{name} − {q['b']} = {_diff_cell(q)}" for q in claim["below"]["pairs"])
    nf = claim["no_failure"]
    lines += [
        f"### Where smoothness pays: {name} against {', '.join(against)}",
        "",
        "Paired differences A − B of the mean task error over the same starts, goals and noise (each training "
        "seed's runs share the evaluation's episodes; the per-episode pairs of all seeds are pooled), 95 % "
        'paired-bootstrap interval; "A is better than B" only when the interval lies below 0:',
        "",
        *rows,
        "",
        "### Claim test",
        "",
        f"1. “{name}'s mean task error is below {vs} at {row_name(where).lower()} with the paired interval "
        f"excluding 0”: {_holds(claim['below']['holds'])} ({pair_txt}).",
        f"2. “No {name} roll-out fails at {row_name(where).lower()}”: {_holds(nf['holds'])}"
        + ("." if nf["failed"] is None else f" ({nf['failed']} of {nf['episodes']} roll-outs failed)."),
    ]
    return "\n".join(lines)


ZOO_METRICS = (
    ("fft_smoothness", "FFT smoothness"),
    ("action_tv", "action TV"),
    ("J", "J"),
    ("lipschitz_bound", "Lipschitz bound"),
)


def _seed_numbers(t: ZooTable, run_dir: Path) -> dict[str, Any] | None:
    """One seed's task measure per episode and smoothness numbers (``None`` if its evaluation is missing)."""
    if t.source == "gym":
        rec = _read(run_dir / run_files.eval_file_name("final"))
        if rec is None or rec.get("split") != "test":
            return None
        ep = rec.get("episodes", {})
        return {
            "measure": list(ep.get("return", [])),
            "fft_smoothness": float(np.mean(ep["fft_smoothness"])) if ep.get("fft_smoothness") else None,
            "action_tv": float(np.mean(ep["action_tv"])) if ep.get("action_tv") else None,
            "J": rec.get("J"),
            "lipschitz_bound": rec.get("lipschitz_bound"),
        }
    rec = _read(run_dir / run_files.eval_file_name("none"))
    if rec is None or rec.get("split") != "test":
        return None
    summary = rec.get("summary", {})
    bound = None
    if (run_dir / run_files.POLICY).is_file():
        from smoothpolicy.policies import lipschitz_bound, load_policy

        bound = lipschitz_bound(load_policy(run_dir))
    return {
        "measure": list(rec.get("episodes", {}).get("task_error", [])),
        **{k: summary.get(k) for k in ("fft_smoothness", "action_tv", "J")},
        "lipschitz_bound": bound,
    }


def zoo_numbers(t: ZooTable, ctx: _Ctx) -> list[dict[str, Any]]:
    """Per row: ``label``, ``seeds`` (evaluated), ``measure`` (pooled mean), ``measure_ci95``, ``episodes``,
    ``per_seed`` (each seed's mean measure and smoothness numbers), and ``<metric>`` / ``<metric>_ci95`` over
    the seeds for each of :data:`ZOO_METRICS`; a row whose seeds lack evaluations has ``seeds == 0``."""
    from smoothpolicy.evaluation.stats import bootstrap_ci

    rows = []
    for label, run in t.rows:
        numbers = [(s, _seed_numbers(t, d)) for s, d in zip(ctx.plan.seeds_of(run), ctx.dirs(run))]
        per = [(s, n) for s, n in numbers if n is not None]
        row: dict[str, Any] = {"label": label, "run": run, "seeds": len(per), "per_seed": []}
        pooled = [v for _, n in per for v in n["measure"]]
        finite = [v for v in pooled if v is not None and math.isfinite(v)]
        row["episodes"] = len(pooled)
        row["measure"] = float(np.mean(finite)) if finite else None
        row["measure_ci95"] = bootstrap_ci(pooled, "task_error_mean") if finite else None
        for seed, n in per:
            vals = [v for v in n["measure"] if v is not None and math.isfinite(v)]
            row["per_seed"].append({"seed": seed, "measure": float(np.mean(vals)) if vals else None,
                                    **{k: n.get(k) for k, _ in ZOO_METRICS}})  # fmt: skip
        for key, _ in ZOO_METRICS:
            vals = [q[key] for q in row["per_seed"] if q[key] is not None and math.isfinite(q[key])]
            row[key] = float(np.mean(vals)) if vals else None
            row[f"{key}_ci95"] = bootstrap_ci(vals, "task_error_mean") if len(vals) > 1 else None
        rows.append(row)
    return rows


ZOO_PAIRED = ("fft_smoothness", "J")  # smoothness measures compared as a ratio to the first row's


def _pair_values(mine: dict, base: dict, shared: list, key: str) -> tuple[list[float], list[float]] | None:
    a, b = [mine[k][key] for k in shared], [base[k][key] for k in shared]
    ok = len(shared) >= 2 and all(v is not None and math.isfinite(v) for v in a + b)
    return (a, b) if ok else None


def zoo_paired(rows: list[dict[str, Any]]) -> list[dict[str, Any]]:
    """Every row after the first (the baseline, ``none``) against it, paired by training seed (the seeds both
    have): ``measure_diff`` (row − baseline of the per-seed mean task measure, ``paired_difference``) and, for
    each of :data:`ZOO_PAIRED`, ``<metric>_ratio`` (row / baseline of the per-seed values, ``paired_ratio``);
    each ``None`` below 2 shared seeds or where a value is missing."""
    from smoothpolicy.evaluation.stats import paired_difference, paired_ratio

    if not rows:
        return []
    base = {q["seed"]: q for q in rows[0]["per_seed"]}
    out = []
    for r in rows[1:]:
        mine = {q["seed"]: q for q in r["per_seed"]}
        shared = sorted(set(mine) & set(base))
        res: dict[str, Any] = {"label": r["label"], "seeds": shared}
        pair = _pair_values(mine, base, shared, "measure")
        res["measure_diff"] = paired_difference(*pair, "task_error_mean") if pair else None
        for key in ZOO_PAIRED:
            pair = _pair_values(mine, base, shared, key)
            res[f"{key}_ratio"] = paired_ratio(*pair) if pair and min(pair[1]) > 0 else None
        out.append(res)
    return out


def _zoo_paired_lines(rows: list[dict[str, Any]], lower_better: bool) -> list[str]:
    paired = [r for r in zoo_paired(rows) if r["measure_diff"] is not None]
    if not paired:
        return []
    base = rows[0]["label"]
    # verdict "A": the row's value is lower (its interval lies below 0)
    task_word = {"A": "better", "B": "worse"} if lower_better else {"A": "worse", "B": "better"}
    lines = [
        "",
        f"Paired against {base}, by training seed (the seeds both have; 95 % paired bootstrap over the seeds, "
        f"with 3 seeds a rough one): the task measure's difference (method − {base}) and the smoothness "
        f"measures' ratio (method / {base}). 'better' / 'worse' / 'smoother' / 'rougher' only where the "
        "interval excludes 0 (a ratio: 1), else 'n.s.' (no significant difference).",
        "",
        f"| method | seeds | task measure − {base} | | FFT smoothness ratio | | J ratio | |",
        "|---|---|---|---|---|---|---|---|",
    ]
    for r in paired:
        d = r["measure_diff"]
        cells = [_with_ci(d["difference"], d["ci95"]), task_word.get(d["verdict"], "n.s.")]
        for key in ZOO_PAIRED:
            q = r[f"{key}_ratio"]
            if q is None:
                cells += [MISSING, ""]
            else:
                word = {"A": "smoother", "B": "rougher"}.get(q["verdict"], "n.s.")
                cells += [_with_ci(q["ratio"], q["ci95"]), word]
        lines.append(f"| {r['label']} | {len(r['seeds'])} | " + " | ".join(cells) + " |")
    return lines


def zoo_log_axis(values: list[float], spread: float = 20.0) -> bool:
    """Whether the zoo plot's task-measure axis is logarithmic: every value positive and the largest at least
    ``spread`` times the smallest (kuka3's failing methods sit at ~0.5 m beside the others' ~2 cm, which a
    linear axis squeezes into one line; returns, which are negative, stay linear)."""
    return bool(values) and min(values) > 0 and max(values) >= spread * min(values)


def _zoo_plot(t: ZooTable, rows: list[dict[str, Any]], out: Path, measure: str) -> Path | None:
    from smoothpolicy.reporting.report import _plt

    points = [(r["label"], q) for r in rows for q in r["per_seed"]]
    points = [(lab, q) for lab, q in points if q["measure"] is not None and q["fft_smoothness"] is not None]
    if not points:
        return None
    plt = _plt()
    out.mkdir(parents=True, exist_ok=True)
    fig, ax = plt.subplots(figsize=(6.4, 4.4))
    for i, r in enumerate(rows):
        xs = [q["fft_smoothness"] for lab, q in points if lab == r["label"]]
        ys = [q["measure"] for lab, q in points if lab == r["label"]]
        if xs:
            ax.scatter(xs, ys, label=r["label"], marker="osD^v<>ph*"[i % 10], s=36)
    ax.set_xlabel("FFT smoothness (CAPS; lower is smoother)")
    if zoo_log_axis([q["measure"] for _, q in points]):
        ax.set_yscale("log")
        measure += " (log scale)"
    ax.set_ylabel(measure)
    ax.set_title(t.title, fontsize=10)
    ax.legend(fontsize=8, ncol=2)
    fig.tight_layout()
    path = out / t.figure
    fig.savefig(path, dpi=120)
    plt.close(fig)
    return path


def _zoo_table(t: ZooTable, ctx: _Ctx) -> str:
    rows = zoo_numbers(t, ctx)
    measure = "task error (m), lower is better" if t.source == "robustness" else "return, higher is better"
    head = " | ".join(name for _, name in ZOO_METRICS)
    lines = [
        f"### {t.title}",
        "",
        f"Task measure: {measure}, the mean over all seeds' test episodes [95 % bootstrap interval]. "
        f"{head}: mean over the seeds [95 % bootstrap interval over the seeds; with 3 seeds a rough one]. "
        "Smoothness measures, lower is smoother. No method is called better or smoother in this table: "
        "the paired table below does that.",
        "",
        f"| method | seeds | {'task error' if t.source == 'robustness' else 'return'} | {head} |",
        "|---|---|---|" + "---|" * len(ZOO_METRICS),
    ]
    for r in rows:
        if not r["seeds"]:
            lines.append(f"| {r['label']} | 0 | " + " | ".join([MISSING] * (1 + len(ZOO_METRICS))) + " |")
            continue
        cells = [_with_ci(r["measure"], r["measure_ci95"])]
        cells += [_with_ci(r[k], r[f"{k}_ci95"]) for k, _ in ZOO_METRICS]
        lines.append(f"| {r['label']} | {r['seeds']} | " + " | ".join(cells) + " |")
    lines += _zoo_paired_lines(rows, lower_better=t.source == "robustness")
    path = _zoo_plot(t, rows, ctx.plan.report_dir, measure)
    if path is not None:
        lines += ["", f"![{t.title}: smoothness against performance]({path.name})"]
    return "\n".join(lines)


_RENDER = {
    TaskErrorTable: _task_error_table,
    CostTable: _cost_table,
    MedianErrorTable: _median_table,
    ModeTable: _mode_table,
    ImitationTable: _imitation_table,
    PerturbTable: _perturb_table,
    RobustnessCurves: _robustness,
    ZooTable: _zoo_table,
}


def render_table(table: Table, plan) -> str:
    return _RENDER[type(table)](table, _Ctx(plan))


def _figure(source: str, plan, out: Path) -> list[tuple[str, Path]]:
    """Copy a figure into the report folder; ``(seed tag, copied path)`` per seed where it exists."""
    kind, _, rest = source.partition(":")
    name, _, file_pattern = rest.rpartition("/")
    found = []
    for s in plan.seeds:
        file = file_pattern.format(seed=s)
        if kind == "compare":
            src = plan.report_dir / f"seed{s}" / name / file
        else:
            run = run_by_name(plan.spec, name)
            src = plan.run_path(name, s if run.seeded else None) / file
        if not src.is_file():
            continue
        if kind == "compare":  # already inside the report folder
            found.append((f"seed {s}", src))
        else:
            dst = out / f"{Path(file).stem}-seed{s}{Path(file).suffix}"
            shutil.copyfile(src, dst)
            found.append((f"seed {s}", dst))
    return found


def _ran_on(rec: dict[str, Any]) -> str:
    """Where and how a step ran, from its record: host, backend, Ray node, slot of the concurrent jobs, attempts."""
    ran = rec.get("ran")
    if not isinstance(ran, dict):
        return MISSING
    text = f"{ran.get('host', '?')} ({ran.get('backend', 'local')}"
    if ran.get("node"):
        cpus = int(ran.get("cpus", 1))
        text += f" node {str(ran['node'])[:12]}, {cpus} CPU{'s' if cpus != 1 else ''}"
    if int(ran.get("jobs", 1)) > 1:
        text += f", slot {ran.get('slot')} of {ran.get('jobs')}"
    attempts = int(ran.get("attempts", 1))
    return text + (f", {attempts} attempts: the first process died)" if attempts > 1 else ")")


def write_summary(plan, *, command: str, machine: dict[str, Any]) -> Path:
    """Write ``plan.report_dir/report.md`` (tables beside the paper, figures, steps with wall times)."""
    out = plan.report_dir
    out.mkdir(parents=True, exist_ok=True)
    exp, spec = plan.experiment, plan.spec
    lines = [
        f"# {exp.paper}: `{exp.name}`, preset `{plan.preset}`",
        "",
        f"{exp.description[0].upper()}{exp.description[1:]}.",
        "",
        f"Command: `{command}`  ",
        f"Machine: {machine.get('platform')}, {machine.get('cpu') or 'CPU'}, {machine.get('cpu_count')} CPUs "
        f"(load average at start {', '.join(map(str, machine.get('load_average') or [])) or 'n/a'}), "
        f"Python {machine.get('python')}, smoothpolicy {machine.get('smoothpolicy')}.  ",
        f"Seeds: {', '.join(map(str, plan.seeds))}. Runs under `{plan.runs_root}`; "
        "each step's command, log and record are listed at the end.",
        "",
    ]
    for note in spec.notes:
        lines += [note, ""]
    lines += ["## Results", ""]
    for table in spec.tables:
        lines += [render_table(table, plan), ""]
    if spec.figures:
        lines += ["## Figures", ""]
        for fig in spec.figures:
            for tag, path in _figure(fig.source, plan, out):
                rel = path.relative_to(out)
                lines += [f"{fig.caption} ({tag}):", "", f"![{fig.caption}]({rel.as_posix()})", ""]
    if spec.compares:
        links = [
            f"[seed {s}](seed{s}/{c.name + '/' if c.name else ''}report.md)"
            for c in spec.compares
            for s in plan.seeds
        ]
        lines += [f"Full `compare` reports (stability, smoothness, all figures): {', '.join(links)}.", ""]
    lines += ["## Steps", "", "| step | command | wall time | started | ran on |", "|---|---|---|---|---|"]
    total = 0.0
    for step in plan.steps:
        rec = _read(step.record) or {}
        wall = rec.get("wall_s")
        total += wall or 0.0
        note = " (resumed)" if rec.get("resumed") else ""
        when = rec.get("started", MISSING)
        lines.append(
            f"| {step.name} | `{step.command}` | "
            f"{format_seconds(wall) + note if wall is not None else MISSING} | {when} | {_ran_on(rec)} |"
        )
    lines += [
        "",
        f"Sum of the steps' wall times: {format_seconds(total)} (a step shared with another experiment "
        "counts where it ran).",
        "",
    ]
    report = out / "report.md"
    atomic_write_bytes(report, "\n".join(lines).encode())
    return report


__all__ = [
    "IMITATION_JSON",
    "ROBUSTNESS_JSON",
    "ZOO_METRICS",
    "claim_test",
    "imitation_numbers",
    "render_table",
    "robustness_numbers",
    "write_summary",
    "zoo_numbers",
]
