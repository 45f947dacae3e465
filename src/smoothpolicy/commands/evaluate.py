"""``smoothpolicy evaluate``, ``compare`` and ``perturb-check`` as functions of plain values (no ``argparse``).

The CLI's handlers (:mod:`smoothpolicy.cli`) and ``reproduce``'s steps (:mod:`smoothpolicy.reproduce.calls`)
call these, so a step runs what the command line it shows would run. Each returns the exit code.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

from smoothpolicy.commands import log


def eval_settings_of(overrides: Mapping[str, Any] | None = None, *, progress: bool = True):
    """The :class:`~smoothpolicy.reporting.compare.EvalSettings` of ``evaluate``/``compare``: the defaults with
    ``overrides`` (strings parsed by the field's type, other values used as they are)."""
    from smoothpolicy.config import apply_overrides
    from smoothpolicy.reporting.compare import EvalSettings

    return apply_overrides(EvalSettings(progress=progress), overrides or {})


def run_evaluate(run: str, disturbances: Sequence[str], settings) -> int:
    """``smoothpolicy evaluate RUN --disturbance D1,D2,...`` (no disturbance: ``none``)."""
    from smoothpolicy.algorithms.baselines import load_or_compute_baseline
    from smoothpolicy.reporting.compare import evaluate_command

    labels = [d for d in disturbances if d.strip()]
    evaluate_command(run, labels, settings, baseline_provider=load_or_compute_baseline, log=log)
    return 0


def run_compare(runs: Sequence[str], out: str, settings, *, zeta: float = 0.01, mass: float = -0.25,
                also: str = "", title: str | None = None, reuse_only: bool = False) -> int:  # fmt: skip
    """``smoothpolicy compare RUNS --out OUT``: none, sensor:ζ, transition:ζ, mass:Δ and ``also`` (comma-separated)."""
    from smoothpolicy.algorithms.baselines import load_or_compute_baseline
    from smoothpolicy.reporting.compare import compare_command, comparison_labels

    compare_command(list(runs), out, comparison_labels(zeta, mass, also), settings,
                    baseline_provider=load_or_compute_baseline, reuse_only=reuse_only, title=title,
                    log=log)  # fmt: skip
    return 0


def run_perturb_check(run: str, noise: str, *, episodes: int = 20, j_trajectories: int = 20, seed: int = 0,
                      split: str = "test", progress: bool = True, noise_scale: str = "absolute",
                      j_states: str = "own") -> int:  # fmt: skip
    """``smoothpolicy perturb-check RUN --noise S1,S2,... [--noise-scale absolute|relative]
    [--j-states own|clean|FILE.npz]``: prints the table of return and J per level."""
    from smoothpolicy.algorithms.experts import perturb_check_command

    print(perturb_check_command(run, noise, episodes=episodes, j_trajectories=j_trajectories, seed=seed,
                                split=split, progress=progress, noise_scale=noise_scale,
                                j_states=j_states))  # fmt: skip
    return 0


__all__ = ["eval_settings_of", "run_compare", "run_evaluate", "run_perturb_check"]
