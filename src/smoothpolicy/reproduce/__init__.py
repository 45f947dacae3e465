"""``smoothpolicy reproduce``: the papers' tables and figures, one command each (orchestration layer).

Sits beside ``cli.py`` above every other layer: it never trains or evaluates itself but runs the
``smoothpolicy`` sub-commands (``train``, ``expert``, ``demos``, ``evaluate``, ``perturb-check``,
``compare``) as child processes, then writes a report page from their files.

- :mod:`~smoothpolicy.reproduce.spec`: what an experiment is (frozen dataclasses: runs, evaluations,
  ``compare`` calls, tables, figures);
- :mod:`~smoothpolicy.reproduce.registry`: the experiments, with the papers' numbers;
- :mod:`~smoothpolicy.reproduce.runner`: folders, commands, done records, resumable execution, dry run;
- :mod:`~smoothpolicy.reproduce.summary`: the report page.
"""

from smoothpolicy.reproduce.registry import EXPERIMENTS, PRESETS
from smoothpolicy.reproduce.runner import (
    Plan,
    Step,
    check_commands,
    describe,
    execute,
    is_done,
    list_experiments,
    parse_seeds,
    plan,
)

__all__ = [
    "EXPERIMENTS",
    "PRESETS",
    "Plan",
    "Step",
    "check_commands",
    "describe",
    "execute",
    "is_done",
    "list_experiments",
    "parse_seeds",
    "plan",
]
