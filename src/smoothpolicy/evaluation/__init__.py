"""The robustness protocol (see DESIGN.md and docs/EVALUATION.md): N seeded initializations × disturbances
-> per-episode arrays and a summary JSON per run folder. Imports sim, smoothness and policies only; the
trajectory-optimization baseline arrives as a :class:`TOBaseline` (computed by
``smoothpolicy.algorithms.baselines``).
"""

from smoothpolicy.evaluation.protocol import (
    DEFAULT_DISTURBANCES,
    MODES,
    RunInfo,
    SmoothnessSettings,
    TOBaseline,
    baseline_file_name,
    eval_path,
    evaluate_policy,
    evaluate_run,
    evaluation_is_current,
    evaluation_problems,
    load_run,
    mode_task,
    numpy_controller,
    read_evaluation,
    smoothness_summary,
)
from smoothpolicy.evaluation.stats import (
    cost_percentiles,
    cost_summary,
    error_summary,
    stability_threshold,
    stable_mask,
)

__all__ = [
    "DEFAULT_DISTURBANCES",
    "MODES",
    "RunInfo",
    "SmoothnessSettings",
    "TOBaseline",
    "baseline_file_name",
    "cost_percentiles",
    "cost_summary",
    "error_summary",
    "eval_path",
    "evaluate_policy",
    "evaluate_run",
    "evaluation_is_current",
    "evaluation_problems",
    "load_run",
    "mode_task",
    "numpy_controller",
    "read_evaluation",
    "smoothness_summary",
    "stability_threshold",
    "stable_mask",
]
