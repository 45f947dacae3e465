"""The trajectory-optimization baseline of the robustness protocol (VERONICA Fig. 3's dashed curve).

The evaluation problems (:func:`smoothpolicy.evaluation.evaluation_problems`: N seeded initial states
and goals) are solved with :func:`smoothpolicy.trajopt.solve_many`, and the optimal controls are
replayed open-loop in MuJoCo, undisturbed (:func:`smoothpolicy.sim.rollout.replay_controls`). The
result, a :class:`smoothpolicy.evaluation.TOBaseline`, is cached as
``<cache_dir>/to-baseline-<task>-seed<S>-n<N>.npz`` so that every run compared on the same problems
reuses it. This lives in ``algorithms/`` because it needs ``trajopt``, which ``evaluation/`` must not
import (DESIGN.md).
"""

from __future__ import annotations

from pathlib import Path

import numpy as np

from smoothpolicy.evaluation import TOBaseline, baseline_file_name, evaluation_problems
from smoothpolicy.sim.rollout import replay_controls
from smoothpolicy.tasks import Task
from smoothpolicy.trajopt import SolverSettings, solve_many


def compute_to_baseline(
    task: Task,
    episodes: int,
    seed: int,
    *,
    workers: int | None = None,
    settings: SolverSettings | None = None,
    progress: bool = False,
) -> TOBaseline:
    """Solve the N evaluation problems and replay the optimal controls in MuJoCo (undisturbed).

    A diverged solve has NaN controls; its replay uses zero controls instead and counts with its
    (large) cost, so that the stability threshold stays defined.
    """
    x0s, goals = evaluation_problems(task, episodes, seed)
    sol = solve_many(
        task, x0s, goals, workers=workers, settings=settings or SolverSettings(), progress=progress
    )
    U = np.nan_to_num(sol.U, nan=0.0)
    ro = replay_controls(task, x0s, goals, U)
    return TOBaseline(
        task=task.key,
        seed=int(seed),
        x0s=x0s,
        goals=goals,
        X_to=sol.X,
        U_to=sol.U,
        to_cost=sol.costs,
        status=np.asarray(sol.status, dtype="<U13"),
        X_sim=ro.X,
        cost=ro.cost,
        task_error=ro.task_error,
    )


def load_or_compute_baseline(
    task: Task,
    episodes: int,
    seed: int,
    cache_dir: str | Path,
    *,
    workers: int | None = None,
    progress: bool = False,
) -> tuple[TOBaseline, Path, bool]:
    """The cached baseline of ``(task, seed, episodes)`` or a new one (then cached).

    Returns:
        ``(baseline, path, computed)``; ``computed`` is False when the cache was used.
    """
    path = Path(cache_dir) / baseline_file_name(task, episodes, seed)
    if path.is_file():
        base = TOBaseline.load(path)
        if base.task == task.key and base.seed == int(seed) and base.episodes == int(episodes):
            return base, path, False
    base = compute_to_baseline(task, episodes, seed, workers=workers, progress=progress)
    base.save(path)
    return base, path, True


__all__ = ["compute_to_baseline", "load_or_compute_baseline"]
