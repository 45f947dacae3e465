"""``smoothpolicy reproduce``: the papers' tables and figures, one command each (orchestration layer).

Sits under ``cli.py`` above every other layer and never imports the CLI or parses its command lines: its
steps are calls, ``smoothpolicy`` sub-commands (``train``, ``expert``, ``demos``, ``evaluate``,
``perturb-check``, ``compare``) with typed fields, each run in a child process through the same functions
as the CLI's handlers (:mod:`smoothpolicy.commands`); then it writes a report page from their files (names
from :mod:`smoothpolicy.runs`). The command line of each step is rendered from its call.

- :mod:`~smoothpolicy.reproduce.calls`: a sub-command call as a frozen dataclass: its command line, its
  config (training), running it, JSON for the child;
- :mod:`~smoothpolicy.reproduce.spec`: what an experiment is (frozen dataclasses: runs, evaluations,
  ``compare`` calls, tables, figures);
- :mod:`~smoothpolicy.reproduce.registry`: the experiments, with the papers' numbers;
- :mod:`~smoothpolicy.reproduce.runner`: folders, steps, done records, the stale check (a training
  folder whose ``config.json`` differs from the config its call builds now), resumable execution (the
  scheduling rule, ``--jobs`` slots on this machine), dry run;
- :mod:`~smoothpolicy.reproduce.process`: one step's process for both executors (resume or start again, the
  child, a death told from a failure);
- :mod:`~smoothpolicy.reproduce.cluster`: ``--backend ray --address``: every step a Ray task on the cluster
  (checks before any step: reachable, shared filesystem, big enough; retry on a worker's death; cancel);
- :mod:`~smoothpolicy.reproduce.child`: ``python -m smoothpolicy.reproduce.child STEP.json``, one step's process;
- :mod:`~smoothpolicy.reproduce.summary`: the report page.
"""

from smoothpolicy.reproduce.registry import EXPERIMENTS, PRESETS
from smoothpolicy.reproduce.runner import (
    Plan,
    Step,
    build_configs,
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
    "build_configs",
    "check_commands",
    "describe",
    "execute",
    "is_done",
    "list_experiments",
    "parse_seeds",
    "plan",
    "reproduce_command",
]
