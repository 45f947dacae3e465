"""The ``smoothpolicy`` command. Thin: parses, validates, calls the layers.

Each sub-command has an ``_add_<name>(subparsers)`` that builds its parser and sets ``func``; the work is
one call into the layer that owns it (``algorithms``, ``reporting.compare``, ``reproduce``, ``export``),
which checks its inputs and outputs before any work. The heavy imports happen inside the handlers so that
``smoothpolicy --help`` is instant. Bad input raises :class:`smoothpolicy.runio.UsageError`, printed as one
sentence with exit code 2. A ``train`` sub-command is one block: an ``_add_train_<name>(tsub, name)`` that
calls :func:`_add_run_options` with its config dataclass, a ``<name>_config(args)`` and a handler, appended
to ``_TRAIN_COMMANDS``.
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


class _Formatter(argparse.RawDescriptionHelpFormatter):
    """Descriptions as written; ``(default: X)`` added once, only where the help does not already give the
    default and there is one (not for required options, flags or options whose default is the preset's)."""

    def _get_help_string(self, action: argparse.Action) -> str:
        text, default = action.help or "", action.default
        if ("default" in text.lower() or action.required or not action.option_strings or default is None
                or default is False or default is argparse.SUPPRESS or default == []):  # fmt: skip
            return text
        return f"{text} (default: %(default)s)"


def _parser(
    sub: argparse._SubParsersAction, name: str, help: str, description: str, epilog: str | None = None
):
    return sub.add_parser(name, help=help, description=description, epilog=epilog, formatter_class=_Formatter)


def _no_progress(p: argparse.ArgumentParser) -> None:
    p.add_argument("--no-progress", action="store_true", help="hide progress bars")


def _call(fn, args: argparse.Namespace, **extra):
    """``fn`` with the parsed options its parameters name (``progress`` = not ``--no-progress``), plus ``extra``."""
    import inspect

    names = inspect.signature(fn).parameters
    kw = {k: v for k, v in vars(args).items() if k in names}
    if "progress" in names:
        kw["progress"] = not args.no_progress
    return fn(**{**kw, **extra})


def _add_tasks(sub: argparse._SubParsersAction) -> None:
    p = _parser(sub, "tasks", "list the control tasks",
                "List the registered tasks with their dimensions, horizon and time step.")  # fmt: skip
    p.set_defaults(func=_cmd_tasks)


def _cmd_tasks(args: argparse.Namespace) -> None:
    from smoothpolicy.tasks import describe_tasks

    print(describe_tasks())


# --- trajectory optimization ------------------------------------------------------------------------
def _add_trajopt(sub: argparse._SubParsersAction) -> None:
    p = _parser(sub, "trajopt", "solve many trajectory-optimization problems of a task (BoxFDDP) into a dataset",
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
    _no_progress(p)
    p.set_defaults(func=_cmd_trajopt)


def _cmd_trajopt(args: argparse.Namespace) -> None:
    from smoothpolicy.algorithms.baselines import solve_dataset

    print(_call(solve_dataset, args))


# --- training: every `train <algorithm>` and `expert` take the options of their config ------------------
# Options come from the config dataclass (smoothpolicy.config): --field-name VALUE for each field, --set a.b=VALUE
# for any (nested) field; a *_config(args) function turns the parsed arguments into the config (tests use it).
def _add_run_options(
    p: argparse.ArgumentParser, cls: type, skip: Sequence[str], presets: Sequence[str]
) -> None:
    from smoothpolicy.config import add_options

    p.add_argument("--out", required=True, help="run folder to write (or to continue with --resume)")
    if presets:
        p.add_argument(
            "--preset", default="quick", choices=list(presets), help="quick (a 2-core laptop) or paper"
        )
        p.add_argument("--resume", action="store_true", help="continue the run in --out from its checkpoint")
    _no_progress(p)
    add_options(p, cls, skip=skip)


def _overrides(args: argparse.Namespace, **aliases: str) -> dict[str, str]:
    """The config fields given on the command line; ``aliases`` maps an option's dest to its (nested) field."""
    from smoothpolicy.config import overrides_from_args

    sets = {
        field: str(getattr(args, dest))
        for dest, field in aliases.items()
        if getattr(args, dest, None) is not None
    }
    return {**sets, **overrides_from_args(args)}


def _add_expert(sub: argparse._SubParsersAction) -> None:
    from smoothpolicy.algorithms.trpo import TRPO_PRESETS, TRPOConfig

    p = _parser(sub, "expert", "train a TRPO expert on a Gymnasium MuJoCo task",
                "Train an expert with TRPO (as SPaCIL did) and save it as a run folder (config.json, "
                "metrics.jsonl, tb/, checkpoint.pt, policy.pt = best evaluated policy).")  # fmt: skip
    p.add_argument("--env", required=True, help="Gymnasium id, e.g. Hopper-v5")
    p.add_argument("--steps", type=int, default=None, help="environment steps (default: the preset's)")
    _add_run_options(p, TRPOConfig, ("env_id",), TRPO_PRESETS.names)
    p.set_defaults(func=_cmd_expert, config=expert_config)


def expert_config(args: argparse.Namespace):
    from smoothpolicy.algorithms.experts import expert_config

    return expert_config(args.env, preset=args.preset, steps=args.steps, overrides=_overrides(args))


def _cmd_expert(args: argparse.Namespace) -> int:
    from smoothpolicy.algorithms.trpo import train

    cfg = expert_config(args)
    print(f"expert written to {train(cfg, args.out, resume=args.resume, progress=not args.no_progress, preset=args.preset)}")  # fmt: skip
    return 0


def _add_demos(sub: argparse._SubParsersAction) -> None:
    p = _parser(sub, "demos", "record demonstrations of an expert run",
                "Record episodes of an expert's mean action into a demonstration file (.npz with observations, "
                "actions, returns, lengths, env id and versions, seed). Default episode counts follow SPaCIL "
                "Table 3: Reacher 50, Hopper 6, Walker2d 10, HalfCheetah 6, Ant 15.")  # fmt: skip
    p.add_argument("expert", help="expert run folder (from `smoothpolicy expert`)")
    p.add_argument("--episodes", type=int, default=None, help="episodes (default: Table 3's count)")
    p.add_argument("--out", required=True, help="demonstration file to write (.npz)")
    p.add_argument("--seed", type=int, default=0, help="episode k starts from reset(seed + k)")
    p.add_argument(
        "--minari-id", default=None, help="also write a Minari dataset with this id (needs minari)"
    )
    _no_progress(p)
    p.set_defaults(func=_cmd_demos)


def _cmd_demos(args: argparse.Namespace) -> None:
    from smoothpolicy.algorithms.experts import demos_command

    print("\n".join(_call(demos_command, args)))


def _add_train_imitation(tsub: argparse._SubParsersAction, name: str) -> None:
    from smoothpolicy.algorithms.gail import PRESETS, GAILConfig

    smooth = name == "spacil"
    what = "SPaCIL (GAIL + λ1 policy smoothness + λ2 cost smoothness, λ per Table 3)" if smooth else "GAIL"
    p = _parser(tsub, name, "SPaCIL: GAIL + policy and cost smoothness" if smooth else "GAIL with a TRPO generator",
                f"Imitate demonstrations with {what}. Writes a run folder; policy.pt is the best policy on a "
                "separate evaluation environment and eval-final.json its return over 100 episodes and J over "
                "150 trajectories. TRPO fields: --set trpo.FIELD=VALUE.")  # fmt: skip
    p.add_argument("--env", required=True, help="Gymnasium id, e.g. Hopper-v5")
    p.add_argument("--seed", type=int, default=0, help="seed (trpo.seed)")
    p.add_argument("--iterations", type=int, default=None, help="trpo.iterations (default: the preset's)")
    p.add_argument("--batch-size", type=int, default=None, help="trpo.batch_size (default: the preset's)")
    _add_run_options(p, GAILConfig, () if smooth else ("lambda1", "lambda2"), PRESETS)
    p.set_defaults(func=_cmd_train_imitation, config=imitation_config, smooth=smooth)


def imitation_config(args: argparse.Namespace):
    from smoothpolicy.algorithms.gail import gail_preset
    from smoothpolicy.config import apply_overrides
    from smoothpolicy.sim.gym_utils import check_env_id

    check_env_id(args.env)
    cfg = gail_preset(args.preset, args.env, smooth=args.smooth, seed=args.seed)
    return apply_overrides(cfg, _overrides(args, iterations="trpo.iterations", batch_size="trpo.batch_size"))


def _cmd_train_imitation(args: argparse.Namespace) -> int:
    from smoothpolicy.algorithms.gail import train
    from smoothpolicy.runs import eval_file_name

    cfg = imitation_config(args)
    path = train(cfg, args.out, resume=args.resume, progress=not args.no_progress, preset=args.preset)
    if (path / eval_file_name("final")).is_file():
        print((path / eval_file_name("final")).read_text().strip())
    print(f"{cfg.algorithm} run written to {path}")
    return 0


_VERONICA_EPILOG = """\
examples:
  smoothpolicy train veronica --task cartpole-swingup --preset quick --out runs/cartpole-sar
  smoothpolicy train veronica --task kuka3-reach --reg sar --norm linf --seed 0 --out runs/kuka3-sar
  smoothpolicy train bc --task kuka3-reach --reg none --out runs/kuka3-bc
  smoothpolicy train veronica --task kuka7-reach --preset paper --backend ray --address auto --out runs/k7
  smoothpolicy train veronica --resume --task kuka3-reach --out runs/kuka3-sar     # continue a killed run

Every field of the preset can be overridden (the options above, with their meanings); unset options keep
the preset's value. The run folder gets config.json, metrics.jsonl, tb/ (TensorBoard), checkpoint.pt after
every ADMM iteration, policy.pt and eval-model.json (task error on the TO model).
"""


def _add_train_veronica(tsub: argparse._SubParsersAction, name: str) -> None:
    from smoothpolicy.algorithms.veronica import PRESETS, VeronicaConfig
    from smoothpolicy.smoothness import KINDS

    what = (f"VERONICA: trajectory optimization and behaviour cloning coupled by ADMM, with a smoothness "
            f"regularizer ({', '.join(KINDS)})") if name == "veronica" else (
            "Behaviour cloning: one trajectory-optimization pass, then the same admm_iterations regularized "
            "policy updates on its data (VERONICA with the coupling off)")  # fmt: skip
    p = _parser(tsub, name, what.split(":")[0] if name == "veronica" else "behaviour cloning from TO", what + ".",
                _VERONICA_EPILOG)  # fmt: skip
    _add_run_options(p, VeronicaConfig, ("algorithm",), PRESETS)
    p.set_defaults(func=_cmd_train_veronica, config=veronica_config, algorithm_name=name)


def veronica_config(args: argparse.Namespace):
    from smoothpolicy.algorithms.veronica import config_from

    return config_from(_overrides(args), args.preset, args.algorithm_name)


def _cmd_train_veronica(args: argparse.Namespace) -> int:
    from smoothpolicy.algorithms import veronica

    cfg = veronica_config(args)
    try:
        result = veronica.train(
            cfg, args.out, resume=args.resume, progress=not args.no_progress, preset=args.preset
        )
    except veronica.NonFiniteLossError as exc:
        raise UsageError(f"{exc} The last good checkpoint is kept in {args.out}.") from exc
    except KeyboardInterrupt:
        print(f"interrupted: the last finished iteration is saved in {args.out}; continue with --resume.",
              file=sys.stderr)  # fmt: skip
        return 130
    print("\n".join(result.summary(args.algorithm_name)))
    if result.evaluation.get("modes"):
        from smoothpolicy.reporting import plot_grasp_torques

        fig = plot_grasp_torques(result.out_dir, result.out_dir / "fig-grasp-torques.png")
        print(f"torques with and without the object: {fig}")
    return 0


# `smoothpolicy train <algorithm>`: each algorithm appends (name, add_fn); add_fn(train_subparsers, name)
# builds `train <name>` and sets func.
_TRAIN_COMMANDS: list[tuple[str, object]] = [
    ("veronica", _add_train_veronica),
    ("bc", _add_train_veronica),
    ("gail", _add_train_imitation),
    ("spacil", _add_train_imitation),
]


def _add_train(sub: argparse._SubParsersAction) -> None:
    p = _parser(sub, "train", "train a policy (one sub-command per algorithm)",
                "Train a policy; `smoothpolicy train <algorithm> --help` lists each one's options.")  # fmt: skip
    tsub = p.add_subparsers(dest="algorithm", metavar="ALGORITHM")
    for name, add in _TRAIN_COMMANDS:
        add(tsub, name)  # type: ignore[operator]
    p.set_defaults(func=lambda a: (p.print_help(), 2)[1])


def _add_perturb_check(sub: argparse._SubParsersAction) -> None:
    p = _parser(sub, "perturb-check", "validate J: return and J with noise on the policy's parameters",
                "SPaCIL §6.2 / Table 4: add N(0, std²) noise to the policy's parameters and report the "
                "mean-action return and J (Eq. 17) per noise level; writes RUN/eval-perturb.json.")  # fmt: skip
    p.add_argument("run", help="run folder with policy.pt")
    p.add_argument("--noise", default="0.001,0.01,0.05,0.1", help="comma-separated noise standard deviations")
    p.add_argument("--episodes", type=int, default=20, help="episodes per level for the return")
    p.add_argument("--j-trajectories", type=int, default=20, help="trajectories per level for J")
    p.add_argument("--seed", type=int, default=0, help="seed of the parameter noise")
    p.add_argument("--split", default="test",
                   help="episode resets: test (reported numbers, resets 2e6+k) or val (tuning, 3e6+k)")  # fmt: skip
    _no_progress(p)
    p.set_defaults(func=_cmd_perturb_check)


def _cmd_perturb_check(args: argparse.Namespace) -> None:
    from smoothpolicy.algorithms.experts import perturb_check_command

    print(_call(perturb_check_command, args))


# --- `smoothpolicy evaluate`, `smoothpolicy compare`, `smoothpolicy train ppo` (robustness protocol) ---------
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
    _no_progress(p)


def _eval_settings(args: argparse.Namespace):
    from smoothpolicy.config import apply_overrides, overrides_from_args
    from smoothpolicy.reporting.compare import EvalSettings

    return apply_overrides(EvalSettings(progress=not args.no_progress), overrides_from_args(args))


def _log(line: str) -> None:
    print(line, flush=True)


def _add_evaluate(sub: argparse._SubParsersAction) -> None:
    p = _parser(sub, "evaluate", "robustness evaluation of a run's policy in MuJoCo (writes RUN/eval-<disturbance>.json)",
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
    from smoothpolicy.algorithms.baselines import load_or_compute_baseline
    from smoothpolicy.reporting.compare import evaluate_command

    labels = [s for s in args.disturbance.split(",") if s.strip()]
    evaluate_command(
        args.run, labels, _eval_settings(args), baseline_provider=load_or_compute_baseline, log=_log
    )
    return 0


def _add_compare(sub: argparse._SubParsersAction) -> None:
    p = _parser(sub, "compare", "compare runs: evaluate (or reuse) under every disturbance, write a Markdown report with figures",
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
    from smoothpolicy.algorithms.baselines import load_or_compute_baseline
    from smoothpolicy.reporting.compare import compare_command, comparison_labels

    compare_command(args.runs, args.out, comparison_labels(args.zeta, args.mass, args.also), _eval_settings(args),
                    baseline_provider=load_or_compute_baseline, reuse_only=args.reuse_only, title=args.title,
                    log=_log)  # fmt: skip
    return 0


def _add_train_ppo(tsub: argparse._SubParsersAction, name: str) -> None:
    from smoothpolicy.algorithms.ppo import PPOConfig

    p = _parser(tsub, name, "PPO baseline (Stable-Baselines3) on the task's Gymnasium environment",
                "Train Stable-Baselines3 PPO on smoothpolicy/<Task>-v0 (reward = -step cost, horizon T) and write a "
                "run folder (config.json, metrics.jsonl, policy.pt as a smoothpolicy policy, sb3_model.zip) that "
                "evaluate and compare accept. --match-samples RUN sets --steps to that run's num_trajectories x T x "
                "ADMM iterations run (VERONICA Fig. 5 at equal sample count).",
                "examples:\n  smoothpolicy train ppo --task kuka3-reach --steps 200000 --out runs/kuka3-ppo\n"
                "  smoothpolicy train ppo --match-samples runs/kuka3-sar --out runs/kuka3-ppo")  # fmt: skip
    p.add_argument(
        "--match-samples", default=None, metavar="RUN", help="set --steps from a VERONICA/BC run folder"
    )
    _add_run_options(p, PPOConfig, ("algorithm", "matched_run"), ())
    p.set_defaults(func=_cmd_train_ppo, config=ppo_config)


def ppo_config(args: argparse.Namespace):
    from smoothpolicy.algorithms.ppo import config_from

    return config_from(_overrides(args), args.match_samples, log=_log)


def _cmd_train_ppo(args: argparse.Namespace) -> int:
    from smoothpolicy.algorithms import ppo

    result = ppo.train(ppo_config(args), args.out, progress=not args.no_progress)
    print(f"policy:  {result.out_dir / 'policy.pt'}  (SB3 model: {result.out_dir / 'sb3_model.zip'})")
    if result.interrupted:
        print(
            f"interrupted after {result.timesteps} steps; the policy of the last update is saved.",
            file=sys.stderr,
        )
        return 130
    return 0


_TRAIN_COMMANDS.append(("ppo", _add_train_ppo))


# `smoothpolicy train sb3-ppo|sb3-sac`: SB3 with a smoothness term on the actor (smoothpolicy.sb3, docs/SB3.md)
def _add_train_sb3(tsub: argparse._SubParsersAction, name: str) -> None:
    from smoothpolicy.sb3.run import SB3Config

    algo = "PPO" if name == "sb3-ppo" else "SAC"
    p = tsub.add_parser(
        name, help=f"Stable-Baselines3 {algo} with a smoothness term on the actor (any Gymnasium env)",
        formatter_class=_Formatter,
        description=f"Train Smooth{algo} (SB3 {algo} + coef x the --reg regularizer + temporal-coef x CAPS' "
        "temporal term on the actor's deterministic action) and write a run folder (config.json, metrics.jsonl, "
        "policy.pt, sb3_model.zip) that load_policy and export accept, and evaluate for a smoothpolicy task env.",
        epilog=f"example:\n  smoothpolicy train {name} --env Pendulum-v1 --reg lcp --coef 0.1 --steps 20000 "
        f"--out runs/pendulum-{name}-lcp",
    )  # fmt: skip
    _add_run_options(p, SB3Config, ("algorithm",), ())
    p.set_defaults(func=_cmd_train_sb3, config=sb3_config, algorithm_name=name)


def sb3_config(args: argparse.Namespace):
    from smoothpolicy.config import apply_overrides
    from smoothpolicy.sb3.run import SB3Config

    return apply_overrides(SB3Config(algorithm=args.algorithm_name), _overrides(args))


def _cmd_train_sb3(args: argparse.Namespace) -> int:
    from smoothpolicy.sb3.run import train

    result = train(sb3_config(args), args.out, progress=not args.no_progress)
    print(f"policy:  {result.out_dir / 'policy.pt'}  (SB3 model: {result.out_dir / 'sb3_model.zip'})")
    return 130 if result.interrupted else 0


_TRAIN_COMMANDS += [("sb3-ppo", _add_train_sb3), ("sb3-sac", _add_train_sb3)]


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
    p = _parser(sub, "reproduce", "reproduce a paper table or figure: train, evaluate, report (resumable)",
                "Run every step of an experiment of the papers (training, evaluation, comparison) as smoothpolicy "
                "commands and write one report page beside the paper's numbers.", _REPRODUCE_EPILOG)  # fmt: skip
    p.add_argument("experiment", nargs="?", help="experiment name (see --list)")
    p.add_argument("--preset", default="quick", help="quick (a 2-core machine) or paper (the papers' sizes)")
    p.add_argument("--seeds", default=None, help="comma-separated training seeds (default: the preset's)")
    p.add_argument("--backend", default=None, help="trajectory-optimization backend of training: local, ray")
    p.add_argument("--address", default=None, help="Ray cluster address (with --backend ray)")
    p.add_argument("--split", default="test",
                   help="evaluation split of the evaluate/compare steps: test (reported numbers) or val (tuning; "
                   "report in REPORTS/<experiment>/<preset>-val/)")  # fmt: skip
    p.add_argument("--jobs", type=int, default=1,
                   help="steps run at once on this machine (independent ones; results equal a sequential run)")  # fmt: skip
    p.add_argument("--dry-run", action="store_true", help="list the steps and which are done; run nothing")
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

    return _call(reproduce_command, args, parser=build_parser())


# --- `smoothpolicy export`: ONNX / TorchScript files with the certified Lipschitz bound -----------------
def _add_export(sub: argparse._SubParsersAction) -> None:
    p = _parser(sub, "export", "export a run's policy to ONNX or TorchScript with metadata and a certified Lipschitz bound",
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

    print(_call(export_command, args, run_dir=args.run, fmt=args.format))


# Sub-commands are registered here in the order `--help` lists them.
_COMMANDS = [_add_tasks, _add_trajopt, _add_expert, _add_demos, _add_train, _add_perturb_check]
_COMMANDS += [_add_evaluate, _add_compare, _add_reproduce, _add_export]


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
