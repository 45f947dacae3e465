"""reporting layer (see DESIGN.md): reads run folders only and writes Markdown tables and PNG figures."""

from smoothpolicy.reporting.pickplace import plot_grasp_torques
from smoothpolicy.reporting.report import (
    MethodData,
    mean_pm_std,
    read_baseline,
    read_method,
    row_name,
    sci,
    smoothness_table,
    stability_table,
    task_error_table,
    write_report,
)

__all__ = [
    "MethodData",
    "mean_pm_std",
    "plot_grasp_torques",
    "read_baseline",
    "read_method",
    "row_name",
    "sci",
    "smoothness_table",
    "stability_table",
    "task_error_table",
    "write_report",
]
