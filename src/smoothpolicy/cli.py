"""The ``smoothpolicy`` command. Thin: parses, validates, calls the layers.

Each sub-command has an ``_add_<name>(subparsers)`` that builds its parser and sets ``func``; the work is
one call into the layer that owns it (``algorithms``, ``reporting.compare``, ``reproduce``, ``export``),
which checks its inputs and outputs before any work. The heavy imports happen inside the handlers so that
``smoothpolicy --help`` is instant. Bad input raises :class:`smoothpolicy.runio.UsageError`, printed as one
sentence with exit code 2. The training sub-commands (``train <algorithm>``, ``expert``, ``demos``) live in
:mod:`smoothpolicy.commands.train`, the bodies of ``evaluate``, ``compare`` and ``perturb-check`` in
:mod:`smoothpolicy.commands.evaluate` (functions of plain values that ``reproduce``'s steps call too), the
parser helpers all sub-commands share and the exit-code rule in :mod:`smoothpolicy.commands`.
"""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from smoothpolicy import __version__
from smoothpolicy.commands import Formatter, add_no_progress, add_parser, answer, call
from smoothpolicy.commands.train import (  # noqa: F401  (re-exported: the config builders of the train commands)
    add_demos,
    add_expert,
    add_train,
    expert_config,
    imitation_config,
    ppo_config,
    sb3_config,
    veronica_config,
)

DESCRIPTION = """\
smoothpolicy learns smooth, robust neural control policies.

  VERONICA   trajectory optimization (Crocoddyl DDP) + behaviour cloning coupled by ADMM,
             with an adversarial (ar) or Stackelberg adversarial (sar) smoothness regularizer.
  SPaCIL     GAIL with a TRPO generator + policy- and cost-smoothness regularizers.

Start with:  smoothpolicy tasks            (what can be controlled)
             smoothpolicy <command> --help (each command explains its options)
"""


def _add_tasks(sub: argparse._SubParsersAction) -> None:
    p = add_parser(sub, "tasks", "list the control tasks",
                "List the registered tasks with their dimensions, horizon and time step.")  # fmt: skip
    p.set_defaults(func=_cmd_tasks)


def _cmd_tasks(args: argparse.Namespace) -> None:
    from smoothpolicy.tasks import describe_tasks

    print(describe_tasks())


# --- trajectory optimization ------------------------------------------------------------------------
def _add_trajopt(sub: argparse._SubParsersAction) -> None:
    p = add_parser(sub, "trajopt", "solve many trajectory-optimization problems of a task (BoxFDDP) into a dataset",
                "Draw --num initial states and goals of --task with --seed, solve each reaching problem with\n"
                "Crocoddyl's BoxFDDP in parallel, and write a trajectory dataset (.npz) to --out.\n\n"
                "example: smoothpolicy trajopt --task kuka3-reach --num 200 --seed 0 --out data/kuka3.npz")  # fmt: skip
    p.add_argument("--task", required=True, help="task name (see `smoothpolicy tasks`)")
    p.add_argument("--num", type=int, required=True, help="number of trajectories (>= 1)")
    p.add_argument("--seed", type=int, default=0, help="seed of the initial-state and goal draws")
    p.add_argument("--out", required=True, help="output .npz file (written atomically)")
    p.add_argument("--workers", type=int, default=None, help="worker processes (default: all CPUs; 0 or 1: in this process)")  # fmt: skip
    p.add_argument("--backend", default="local", help="'local' (worker processes) or 'ray'")
    p.add_argument("--address", default=None, help="Ray cluster address (default: start a local Ray)")
    p.add_argument("--max-iter", type=int, default=None, help="BoxFDDP iteration cap (default: 300)")
    p.add_argument("--mismatch", action="store_true", help="use the model-mismatch variant of the task")
    add_no_progress(p)
    p.set_defaults(func=_cmd_trajopt)


def _cmd_trajopt(args: argparse.Namespace) -> None:
    from smoothpolicy.algorithms.baselines import solve_dataset

    print(call(solve_dataset, args))


def _add_perturb_check(sub: argparse._SubParsersAction) -> None:
    p = add_parser(sub, "perturb-check", "validate J: return and J with noise on the policy's parameters",
                "SPaCIL §6.2 / Table 4: add N(0, std²) noise to the policy's parameters and report the "
                "mean-action return and J (Eq. 17) per noise level; writes RUN/eval-perturb.json (eval-val-perturb.json with --split val). "
                "--noise-scale relative scales each tensor's noise to its RMS instead, the test of J that "
                "large equal-std noise (which saturates the tanh units) cannot be; --j-states clean scores "
                "every level's J on the same states (the unperturbed policy's), so J is comparable across levels.")  # fmt: skip
    p.add_argument("run", help="run folder with policy.pt")
    p.add_argument("--noise", default="0.001,0.01,0.05,0.1",
                   help="comma-separated noise levels: standard deviations (absolute), or ratios to each "
                        "tensor's RMS (--noise-scale relative)")  # fmt: skip
    p.add_argument("--episodes", type=int, default=20, help="episodes per level for the return")
    p.add_argument("--j-trajectories", type=int, default=20, help="trajectories per level for J")
    p.add_argument("--seed", type=int, default=0, help="seed of the parameter noise")
    p.add_argument("--split", default="test",
                   help="episode resets: test (reported numbers, resets 2e6+k) or val (tuning, 3e6+k)")  # fmt: skip
    p.add_argument("--noise-scale", default="absolute",
                   help="absolute: each --noise level is the std of every parameter (the paper's Table 4; "
                        "RUN/eval-perturb.json); relative: the std of each weight/bias tensor W is level x "
                        "RMS(W) = level x ||W||_F / sqrt(numel W), all-zero tensors left unperturbed "
                        "(RUN/eval-perturb-relative.json)")  # fmt: skip
    p.add_argument("--j-states", default="own",
                   help="the states J and J_raw are scored on: own (default): each noisy policy's own J "
                        "trajectories, fewer and easier states where it falls; clean: every level on the "
                        "same states, those of the unperturbed policy's J trajectories from the same resets "
                        "(-clean before .json: RUN/eval-perturb-clean.json); FILE.npz: every level on the "
                        "observations of a demonstrations file of the run's environment "
                        "(RUN/eval-perturb-states-<sha256 of the states, 12 hex>.json). The file records the "
                        "state set, its count and digest")  # fmt: skip
    add_no_progress(p)
    p.set_defaults(func=_cmd_perturb_check)


def _cmd_perturb_check(args: argparse.Namespace) -> int:
    from smoothpolicy.commands.evaluate import run_perturb_check

    return call(run_perturb_check, args)


# --- `smoothpolicy evaluate`, `smoothpolicy compare` (the robustness protocol) ----------------------------
_EVAL_EPILOG = """\
examples:
  smoothpolicy evaluate runs/kuka3-sar --episodes 100 --disturbance none              # test split
  smoothpolicy evaluate runs/kuka3-sar --split val --disturbance sensor:0.01 --seed 0  # for tuning
  smoothpolicy evaluate runs/kuka3-sar --disturbance transition:0.01,mass:-0.25

Splits: choose settings by looking at --split val (eval-val-<disturbance>.json), report --split test
(the default, eval-<disturbance>.json); their initial states, goals and noise are disjoint seed streams
(docs/EVALUATION.md). Disturbances (VERONICA §4): none; sensor:ZETA (uniform noise in an l-inf ball of
radius ZETA on the observed state); transition:ZETA (the same noise added to the state after every step);
mass:DELTA (every link DELTA kg heavier, e.g. mass:-0.25; on the cart-pole 1 + DELTA times heavier).
A roll-out fails by the task's failure rule (e.g. reach: diverged or > 0.10 m from the goal); the paper's
stability (cost <= 2 x the max cost of the TO baseline, its optimal controls replayed undisturbed, cached
in --cache) is kept as a column.
"""


def _add_eval_options(
    p: argparse.ArgumentParser,
) -> None:  # from the EvalSettings dataclass and its docstring
    from smoothpolicy.config import add_options
    from smoothpolicy.reporting.compare import EvalSettings

    add_options(p, EvalSettings, skip=("progress",), title=None, sets=False)
    add_no_progress(p)


def _eval_settings(args: argparse.Namespace):
    from smoothpolicy.commands.evaluate import eval_settings_of
    from smoothpolicy.config import overrides_from_args

    return eval_settings_of(overrides_from_args(args), progress=not args.no_progress)


def _add_evaluate(sub: argparse._SubParsersAction) -> None:
    p = add_parser(sub, "evaluate", "robustness evaluation of a run's policy in MuJoCo (writes RUN/eval-<disturbance>.json)",
                "Roll the run's policy out from --episodes seeded initial states of --split under a disturbance "
                "and write per-episode x0, goal, cost, task error, failed and stable plus a summary (task error "
                "mean ± std and median with 95 % bootstrap intervals, cost percentiles, failed and unstable counts, "
                "smoothness metrics) to RUN/eval-<disturbance>.json (RUN/eval-val-<disturbance>.json on val).",
                _EVAL_EPILOG)  # fmt: skip
    p.add_argument("run", help="run folder (config.json and policy.pt)")
    p.add_argument("--disturbance", default="none",
                   help="none | sensor:ZETA | transition:ZETA | mass:DELTA (comma-separated for several)")  # fmt: skip
    _add_eval_options(p)
    p.set_defaults(func=_cmd_evaluate)


def _cmd_evaluate(args: argparse.Namespace) -> int:
    from smoothpolicy.commands.evaluate import run_evaluate

    return run_evaluate(args.run, args.disturbance.split(","), _eval_settings(args))


def _add_compare(sub: argparse._SubParsersAction) -> None:
    p = add_parser(sub, "compare", "compare runs: evaluate (or reuse) under every disturbance, write a Markdown report with figures",
                "Evaluate every run on --split (reusing eval-*.json files of the same policy, split, seed, episodes "
                "and starts; one of the same policy measured otherwise is kept beside the new one) under none, "
                "sensor:ZETA, transition:ZETA and mass:DELTA, then write OUT/report.md with the task-error table "
                "(VERONICA Table 1 layout) with 95 % intervals, the paired differences between every two methods "
                'with their intervals ("A is better than B" only when the interval excludes 0), failures, '
                "stability, smoothness, and PNG figures (cost percentiles with the TO baseline, torque profiles, "
                "Q_BC per ADMM iteration, PPO learning curve). Evaluations of different splits or starts are never "
                "paired (exit code 2).",
                "example:\n  smoothpolicy compare runs/kuka3-none runs/kuka3-gaussian runs/kuka3-ar runs/kuka3-sar "
                "runs/kuka3-ppo --out reports/kuka3")  # fmt: skip
    p.add_argument("runs", nargs="+", help="run folders of one task")
    p.add_argument("--out", required=True, help="report folder to write")
    p.add_argument(
        "--zeta", type=float, default=0.01, help="noise radius of the sensor and transition disturbances"
    )
    p.add_argument("--mass", type=float, default=-0.25,
                   help="link-mass change of the model mismatch: kg per link (a fraction for the cart-pole; docs/TASKS.md)")  # fmt: skip
    p.add_argument("--title", default=None, help="report title")
    p.add_argument("--also", default="",
                   help="further disturbances for the report, comma-separated (e.g. sensor:0.05 for Fig. 3c)")  # fmt: skip
    p.add_argument("--reuse-only", action="store_true",
                   help="simulate nothing: report from the runs' existing evaluation files of --split and the cached "
                   "TO baseline (refused when a file is missing or the files do not pair)")  # fmt: skip
    _add_eval_options(p)
    p.set_defaults(func=_cmd_compare)


def _cmd_compare(args: argparse.Namespace) -> int:
    from smoothpolicy.commands.evaluate import run_compare

    return call(run_compare, args, settings=_eval_settings(args))


# --- `smoothpolicy reproduce`: the papers' tables and figures, one command each -------------------------
_REPRODUCE_EPILOG = """\
examples:
  smoothpolicy reproduce --list                                    # experiments, quick-preset times
  smoothpolicy reproduce veronica-table1 --preset quick --dry-run  # what it would run, what is done
  smoothpolicy reproduce veronica-table1 --preset quick            # run (again: skips finished steps)
  smoothpolicy reproduce veronica-table1 --preset quick --seeds 0,1,2,3,4 --jobs 2   # 2 steps at a time
  smoothpolicy reproduce veronica-table2 --preset paper --backend ray --address auto

Runs go to RUNS/<experiment>/<preset>/, the report to REPORTS/<experiment>/<preset>/report.md (Markdown
+ PNG, the paper's numbers beside ours). Each step is a smoothpolicy command in its own process; a rerun
skips finished steps and continues an interrupted training with --resume. See docs/REPRODUCE.md.
"""


def _add_reproduce(sub: argparse._SubParsersAction) -> None:
    p = add_parser(sub, "reproduce", "reproduce a paper table or figure: train, evaluate, report (resumable)",
                "Run every step of an experiment of the papers (training, evaluation, comparison) as smoothpolicy "
                "commands and write one report page beside the paper's numbers.", _REPRODUCE_EPILOG)  # fmt: skip
    p.add_argument("experiment", nargs="?", help="experiment name (see --list)")
    p.add_argument("--preset", default="quick", help="quick (a 2-core machine) or paper (the papers' sizes)")
    p.add_argument("--seeds", default=None, help="comma-separated training seeds (default: the preset's)")
    p.add_argument("--backend", default=None, help="trajectory-optimization backend of training: local, ray")
    p.add_argument("--address", default=None, help="Ray cluster address (with --backend ray): the steps run as "
                   "Ray tasks there (one CPU each; shared filesystem), and training's trajectory optimization too")  # fmt: skip
    p.add_argument("--split", default="test",
                   help="evaluation split of the evaluate, perturb-check and compare steps: test (reported numbers) "
                   "or val (tuning; report in REPORTS/<experiment>/<preset>-val/)")  # fmt: skip
    p.add_argument("--jobs", type=int, default=1,
                   help="steps run at once on this machine (independent ones; results equal a sequential run)")  # fmt: skip
    p.add_argument("--dry-run", action="store_true", help="list the steps and which are done; run nothing")
    p.add_argument("--report-only", action="store_true",
                   help="write the report page from the steps that are done (cells of the others read '–'); "
                   "run nothing")  # fmt: skip
    p.add_argument("--retrain-stale", action="store_true",
                   help="a training folder whose config differs from what its command builds now (a preset "
                   "changed) is moved aside to FOLDER.stale-N and trained again (without it: exit 2)")  # fmt: skip
    p.add_argument(
        "--list",
        action="store_true",
        dest="list_only",
        help="list the experiments with the quick preset's time",
    )
    p.add_argument("--runs", default="runs/reproduce", help="root folder of the runs")
    p.add_argument("--reports", default="reports", help="root folder of the reports")
    p.set_defaults(func=_cmd_reproduce)


def _cmd_reproduce(args: argparse.Namespace) -> int:
    from smoothpolicy.reproduce import reproduce_command

    return call(reproduce_command, args)


# --- `smoothpolicy export`: ONNX / TorchScript files with the certified Lipschitz bound -----------------
def _add_export(sub: argparse._SubParsersAction) -> None:
    p = add_parser(sub, "export", "export a run's policy to ONNX or TorchScript with metadata and a certified Lipschitz bound",
                "Write the whole map raw observation -> normalizer -> network -> clamp (float32, dynamic batch) to "
                "--out, check the written file against the torch policy, and store the task, names, bounds, config "
                "hash, the certified Lipschitz upper bound and the local constant measured by PGD in its metadata. "
                "See docs/EXPORT.md.",
                "examples:\n  smoothpolicy export runs/kuka3-sar --format onnx --out kuka3.onnx\n"
                "  smoothpolicy export runs/kuka3-sar --format torchscript --out kuka3.pt")  # fmt: skip
    p.add_argument("run", help="run folder (config.json and policy.pt)")
    p.add_argument("--format", required=True, help="onnx or torchscript")
    p.add_argument("--out", required=True, help="file to write (atomically)")
    p.add_argument("--states", default=None, help=".npz with an obs/observations array: states to measure at "
                   "(default: states visited in held-out episodes of the policy's environment)")  # fmt: skip
    p.add_argument("--eps", type=float, default=0.01, help="PGD radius of the measured constant (obs units)")
    p.add_argument("--steps", type=int, default=20, help="PGD steps of the measured constant")
    p.add_argument("--episodes", type=int, default=5, help="held-out episodes whose states are measured")
    p.add_argument("--seed", type=int, default=12345, help="seed of those episodes and of the PGD starts")
    p.set_defaults(func=_cmd_export)


def _cmd_export(args: argparse.Namespace) -> None:
    from smoothpolicy.export import export_command

    print(call(export_command, args, run_dir=args.run, fmt=args.format))


# Sub-commands are registered here in the order `--help` lists them.
_COMMANDS = [_add_tasks, _add_trajopt, add_expert, add_demos, add_train, _add_perturb_check]
_COMMANDS += [_add_evaluate, _add_compare, _add_reproduce, _add_export]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(prog="smoothpolicy", description=DESCRIPTION, formatter_class=Formatter)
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
    return answer(args.command, lambda: args.func(args))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
