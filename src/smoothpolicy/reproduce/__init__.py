"""``smoothpolicy reproduce``: the papers' tables and figures, one command each (orchestration layer).

Sits under ``cli.py`` above every other layer and never imports the CLI (the CLI hands in its parser to
check the steps' commands): it never trains or evaluates itself but runs the ``smoothpolicy``
sub-commands (``train``, ``expert``, ``demos``, ``evaluate``, ``perturb-check``, ``compare``) as child
processes, then writes a report page from their files (names from :mod:`smoothpolicy.runs`).

- :mod:`~smoothpolicy.reproduce.spec`: what an experiment is (frozen dataclasses: runs, evaluations,
  ``compare`` calls, tables, figures);
- :mod:`~smoothpolicy.reproduce.registry`: the experiments, with the papers' numbers;
- :mod:`~smoothpolicy.reproduce.runner`: folders, commands, done records, the stale check (a training
  folder whose ``config.json`` differs from the config its command builds now), resumable execution, dry run;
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
    reproduce_command,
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
    "reproduce_command",
]
