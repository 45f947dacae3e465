"""``python -m smoothpolicy.reproduce.child STEP.json``: run one ``reproduce`` step in this process.

``STEP.json`` holds ``{"call": {...}}`` (:meth:`smoothpolicy.reproduce.calls.Call.to_json`), written by the
runner beside the step's log. The call runs through the same functions as the CLI's handler of its
sub-command, so the step does what its command line (``"argv"`` in the file, shown in the report) does;
the exit code is the command's: 0, 1 (an error), 2 (bad input, one sentence on stderr), 130 (Ctrl-C,
after the step saved what it had). Started by a Ray task, it dies with the task's worker
(:func:`smoothpolicy.reproduce.process.die_with_parent`).
"""

from __future__ import annotations

import json
import sys
from collections.abc import Sequence
from pathlib import Path

from smoothpolicy.commands import answer
from smoothpolicy.reproduce.calls import call_from_json
from smoothpolicy.reproduce.process import die_with_parent


def main(argv: Sequence[str] | None = None) -> int:
    args = list(sys.argv[1:] if argv is None else argv)
    if len(args) != 1:
        print("usage: python -m smoothpolicy.reproduce.child STEP.json", file=sys.stderr)
        return 2
    die_with_parent()  # a step of a Ray task: never outlive its worker (a retry may start)
    call = call_from_json(json.loads(Path(args[0]).read_text())["call"])
    return answer(call.name, call.run)  # the CLI's exit codes and one-sentence errors


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
