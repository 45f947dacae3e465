"""The one home for rolling out and scoring a policy (see DESIGN.md and docs/EVALUATION.md).

* the robustness protocol (:mod:`.protocol`): N seeded initializations × disturbances → per-episode arrays
  and a summary JSON per run folder, on the ``val`` or ``test`` split (:mod:`.splits`), with 95 %
  bootstrap intervals (:mod:`.stats`) and a per-task failure rule (:mod:`.failure`); the TO baseline's
  record and cache rule;
* comparisons (:mod:`.compare`): the mode × run × disturbance loop of ``smoothpolicy compare`` and the
  paired differences between methods;
* Gymnasium returns and J of SPaCIL and its experts, and the parameter-noise check (:mod:`.gym`);
* VERONICA's closed-loop check on the TO model (:mod:`.model_check`).

Imports sim, smoothness, policies and the run-folder I/O only; the trajectory optimizer arrives as a
callable (the TO baseline is solved by ``smoothpolicy.algorithms.baselines``).
"""

from smoothpolicy.evaluation.compare import (
    PAIRED_STATISTICS,
    check_paired,
    comparison_modes,
    describe_evaluation,
    evaluate_runs,
    paired_table,
)
from smoothpolicy.evaluation.failure import FailureRule, failure_rule
from smoothpolicy.evaluation.gym import (
    J_STATE_SETS,
    NOISE_SCALES,
    check_j_states,
    check_noise_scale,
    evaluate_gym_policy,
    gain_over_reference,
    imitation_comparison,
    j_trajectory_states,
    measure_j,
    normalized_score,
    parameter_noise_stds,
    perturb_check,
    perturb_file_name,
    perturb_parameters,
    perturbation_over_seeds,
    random_policy_return,
    states_digest,
    zero_action_return,
)
from smoothpolicy.evaluation.model_check import evaluate_on_model
from smoothpolicy.evaluation.protocol import (
    DEFAULT_DISTURBANCES,
    MODES,
    RunInfo,
    SmoothnessSettings,
    TOBaseline,
    baseline_cache_dir,
    baseline_file_name,
    cached_baseline,
    eval_file_name,
    eval_path,
    evaluate_policy,
    evaluate_run,
    evaluation_is_current,
    load_or_compute_baseline,
    load_run,
    mode_task,
    numpy_controller,
    read_evaluation,
    same_starts,
    smoothness_summary,
)
from smoothpolicy.evaluation.splits import (
    DEFAULT_SPLIT,
    SPLITS,
    check_split,
    evaluation_noise,
    evaluation_problems,
    gym_episode_seed,
)
from smoothpolicy.evaluation.stats import (
    bootstrap_ci,
    ci_summary,
    cost_percentiles,
    cost_summary,
    error_summary,
    paired_difference,
    paired_ratio,
    stability_threshold,
    stable_mask,
    verdict_sentence,
)

__all__ = [
    "DEFAULT_DISTURBANCES",
    "DEFAULT_SPLIT",
    "J_STATE_SETS",
    "MODES",
    "NOISE_SCALES",
    "PAIRED_STATISTICS",
    "SPLITS",
    "FailureRule",
    "RunInfo",
    "SmoothnessSettings",
    "TOBaseline",
    "baseline_cache_dir",
    "baseline_file_name",
    "bootstrap_ci",
    "cached_baseline",
    "check_j_states",
    "check_noise_scale",
    "check_paired",
    "check_split",
    "ci_summary",
    "comparison_modes",
    "cost_percentiles",
    "cost_summary",
    "describe_evaluation",
    "error_summary",
    "eval_file_name",
    "eval_path",
    "evaluate_gym_policy",
    "evaluate_on_model",
    "evaluate_policy",
    "evaluate_run",
    "evaluate_runs",
    "evaluation_is_current",
    "evaluation_noise",
    "evaluation_problems",
    "failure_rule",
    "gain_over_reference",
    "gym_episode_seed",
    "imitation_comparison",
    "j_trajectory_states",
    "load_or_compute_baseline",
    "load_run",
    "measure_j",
    "mode_task",
    "normalized_score",
    "numpy_controller",
    "paired_difference",
    "paired_ratio",
    "paired_table",
    "parameter_noise_stds",
    "perturb_check",
    "perturb_file_name",
    "perturb_parameters",
    "perturbation_over_seeds",
    "random_policy_return",
    "read_evaluation",
    "same_starts",
    "smoothness_summary",
    "stability_threshold",
    "stable_mask",
    "states_digest",
    "verdict_sentence",
    "zero_action_return",
]
