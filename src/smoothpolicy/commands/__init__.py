"""What every ``smoothpolicy`` sub-command's parser shares: the help formatter, the sub-parser maker, the
``--no-progress`` flag, calling a layer's function with the parsed options, the exit-code rule
(:func:`answer`) and the progress-line printer.

The CLI is :mod:`smoothpolicy.cli` (the top: sub-commands in ``--help`` order, ``main``) plus the modules of
this package, one per family of sub-commands (:mod:`~smoothpolicy.commands.train`: every ``train
<algorithm>``, ``expert``, ``demos``; :mod:`~smoothpolicy.commands.evaluate`: ``evaluate``, ``compare``,
``perturb-check``). Those modules hold each sub-command as functions of plain values (``<name>_config_of``,
``run_<name>``) that the CLI's handlers call and so do ``reproduce``'s steps
(:mod:`smoothpolicy.reproduce.calls`), so this package sits below both: nothing here imports
:mod:`smoothpolicy.cli` or :mod:`smoothpolicy.reproduce`; the heavy imports happen inside the functions so
that ``smoothpolicy --help`` is instant.
"""

from __future__ import annotations

import argparse
from collections.abc import Callable


class Formatter(argparse.RawDescriptionHelpFormatter):
    """Descriptions as written; ``(default: X)`` added once, only where the help does not already give the
    default and there is one (not for required options, flags or options whose default is the preset's)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text, default = action.help or "", action.default
        if ("default" in text.lower() or action.required or not action.option_strings or default is None
                or default is False or default is argparse.SUPPRESS or default == []):  # fmt: skip
            return text
        return f"{text} (default: %(default)s)"


def add_parser(
    sub: argparse._SubParsersAction, name: str, help: str, description: str, epilog: str | None = None
):
    return sub.add_parser(name, help=help, description=description, epilog=epilog, formatter_class=Formatter)


def add_no_progress(p: argparse.ArgumentParser) -> None:
    p.add_argument("--no-progress", action="store_true", help="hide progress bars")


def call(fn, args: argparse.Namespace, **extra):
    """``fn`` with the parsed options its parameters name (``progress`` = not ``--no-progress``), plus ``extra``."""
    import inspect

    names = inspect.signature(fn).parameters
    kw = {k: v for k, v in vars(args).items() if k in names}
    if "progress" in names:
        kw["progress"] = not args.no_progress
    return fn(**{**kw, **extra})


def answer(command: str, work: Callable[[], int | None]) -> int:
    """Run ``work`` as the sub-command ``command`` and return its exit code: its own (``None`` = 0); 2 with
    one sentence ``smoothpolicy COMMAND: error: ...`` on stderr for bad input (:class:`UsageError`); 130 on
    Ctrl-C. The one rule of ``smoothpolicy`` and of a ``reproduce`` step's child process."""
    import sys

    from smoothpolicy.runio import UsageError

    try:
        return int(work() or 0)
    except UsageError as exc:
        print(f"smoothpolicy {command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"smoothpolicy {command}: interrupted.", file=sys.stderr)
        return 130


def log(line: str) -> None:
    """Print a progress line at once (the layers' ``log=`` callback)."""
    print(line, flush=True)


__all__ = ["Formatter", "add_no_progress", "add_parser", "answer", "call", "log"]
