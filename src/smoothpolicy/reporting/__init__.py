"""reporting layer (see DESIGN.md): reads run folders only and writes Markdown tables and PNG figures."""

from smoothpolicy.reporting.pickplace import plot_grasp_torques, plot_mode_torques
from smoothpolicy.reporting.report import (
    MethodData,
    eval_file_name,
    mean_pm_std,
    mode_table,
    read_baseline,
    read_method,
    row_name,
    sci,
    smoothness_table,
    stability_table,
    task_error_table,
    write_mode_summary,
    write_report,
)

__all__ = [
    "MethodData",
    "eval_file_name",
    "mean_pm_std",
    "mode_table",
    "plot_grasp_torques",
    "plot_mode_torques",
    "read_baseline",
    "read_method",
    "row_name",
    "sci",
    "smoothness_table",
    "stability_table",
    "task_error_table",
    "write_mode_summary",
    "write_report",
]
