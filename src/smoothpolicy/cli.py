"""The ``smoothpolicy`` command. Thin: parses, validates, calls the layers.

Each sub-command has an ``_add_<name>(subparsers)`` that builds its parser and sets ``func``; the
heavy imports happen inside the handlers so that ``smoothpolicy --help`` is instant.
Bad input raises :class:`smoothpolicy.runio.UsageError`, printed as one sentence with exit code 2.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from smoothpolicy import __version__
from smoothpolicy.runio import UsageError

DESCRIPTION = """\
smoothpolicy learns smooth, robust neural control policies.

  VERONICA   trajectory optimization (Crocoddyl DDP) + behaviour cloning coupled by ADMM,
             with an adversarial (ar) or Stackelberg adversarial (sar) smoothness regularizer.
  SPaCIL     GAIL with a TRPO generator + policy- and cost-smoothness regularizers.

Start with:  smoothpolicy tasks            (what can be controlled)
             smoothpolicy <command> --help (each command explains its options)
"""


class _Formatter(argparse.ArgumentDefaultsHelpFormatter, argparse.RawDescriptionHelpFormatter):
    pass


def _add_tasks(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "tasks",
        help="list the control tasks",
        formatter_class=_Formatter,
        description="List the registered tasks with their dimensions, horizon and time step.",
    )
    p.set_defaults(func=_cmd_tasks)


def _cmd_tasks(args: argparse.Namespace) -> int:
    from smoothpolicy.tasks import describe_tasks

    print(describe_tasks())
    return 0


# Sub-commands are registered here in the order `--help` lists them.
_COMMANDS = [_add_tasks]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="smoothpolicy", description=DESCRIPTION, formatter_class=_Formatter)
    parser.add_argument("--version", action="version", version=f"smoothpolicy {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for add in _COMMANDS:
        add(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except UsageError as exc:
        print(f"smoothpolicy {args.command}: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"smoothpolicy {args.command}: interrupted.", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
