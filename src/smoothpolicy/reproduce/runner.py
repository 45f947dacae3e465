"""Plan an experiment into calls (sub-commands with typed fields), and run them resumably, one process per step.

A step is a call (:mod:`smoothpolicy.reproduce.calls`); its command line (``Step.argv``: what ``--dry-run``,
the report and the step's record show) is rendered from it. Each step runs in a child process,
``python -m smoothpolicy.reproduce.child STEP.json`` (the call as JSON beside the step's log), which runs the
call through the same functions as the CLI's handler of its sub-command, so the command line shown does
what ran and can be copied; SB3's global seeding, torch's thread count and MuJoCo state never leak from one
step into the next; a crash or an out-of-memory kill of one step leaves the orchestrator alive to say which
step failed; and each step's output goes to its own log file. Ctrl-C reaches the child too (same process
group); the runner waits for it to save and exits with 130. Nothing here parses a command line. Steps run
on this machine (``jobs`` at once, :class:`_LocalSlots`) or, given a cluster's address, as Ray tasks there
(:mod:`smoothpolicy.reproduce.cluster`); both run a step as :mod:`smoothpolicy.reproduce.process` says.

A step is *done* when its record (``<folder>/.steps/<id>.json``, written after the command exits 0) holds
the same command and its output files exist; a rerun skips it. The record is what says finished: a Ctrl-C
may leave the output files (``train ppo`` saves ``policy.pt``) but exits 130, so no record is written. A training step that was interrupted is
continued with ``--resume`` when its folder has ``checkpoint.pt``, else started again from an empty folder.

The same command can mean another configuration once a preset changes (``--preset quick`` is a name, not
the values behind it). So a training folder that holds a run (finished, or a checkpoint to resume) is
also compared with the config its call builds now (:func:`build_configs` builds it), field by field
(:func:`smoothpolicy.runs.config_changes`), leaving out :data:`RESOURCE_FIELDS`; a field its
``config.json`` lacks counts as the field's default. A difference makes the step *stale*: ``--dry-run``
shows it with the changed fields, and a run refuses to start (exit 2, nothing touched) unless
``retrain_stale`` (``--retrain-stale``) moves the folder aside to ``<folder>.stale-<n>`` (its record
to ``<record>.stale-<n>.json``) and trains it again. Records carry no digest of the config: the folder's
``config.json`` is what is compared, so records of every version stay valid.
"""

from __future__ import annotations

import argparse
import datetime as _dt
import hashlib
import json
import platform
import time
from collections.abc import Callable, Iterable, Sequence
from concurrent.futures import Future
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import TYPE_CHECKING, Literal

from smoothpolicy import runs as run_files
from smoothpolicy.reproduce.calls import Call
from smoothpolicy.reproduce.process import Outcome, machine, step_file
from smoothpolicy.reproduce.process import died as _died
from smoothpolicy.reproduce.process import prepare as _prepare
from smoothpolicy.reproduce.process import run_child as _run_child
from smoothpolicy.reproduce.process import tail as _tail
from smoothpolicy.reproduce.registry import CACHE, EXPERIMENTS, PRESETS
from smoothpolicy.reproduce.spec import Experiment, ExperimentSpec, Run, format_seconds, run_by_name
from smoothpolicy.runio import UsageError, atomic_write_json

if TYPE_CHECKING:
    from smoothpolicy.reproduce.cluster import RayExecutor

RECORDS = ".steps"
# Evaluation sub-commands that take --split: on a split other than test they get it and write that split's file.
SPLIT_COMMANDS = ("evaluate", "perturb-check")
# Config fields that say where and how fast a run trains, not what it computes (up to the order of
# floating-point reductions): trajectory-optimization workers and backend, the Ray address, the torch device
# and thread count. A folder trained with other values of these is not stale.
RESOURCE_FIELDS = ("workers", "backend", "address", "device", "torch_threads")


@dataclass(frozen=True)
class BuiltConfig:
    """The config a training step's call builds now (:func:`build_configs`), as JSON.

    Attributes:
        config: the config as its trainer writes it into ``config.json`` (:func:`smoothpolicy.runs.config_dict`).
        defaults: every field's default (:func:`smoothpolicy.config.field_defaults`): what a field that an
            older ``config.json`` lacks stands for.
    """

    config: dict
    defaults: dict


@dataclass(frozen=True)
class Step:
    """One resolved call.

    Attributes:
        kind: ``train`` (a :class:`Run`), ``evaluate`` (an evaluation command) or ``report`` (``compare``).
        name: what the progress line calls it (e.g. ``kuka3-sar-seed0``).
        argv: the ``smoothpolicy`` arguments of its call (``call.argv()``, without ``--resume``).
        identity: the arguments that define its result (``argv`` without ``--backend``/``--address``).
        path: the run folder, output file or report folder.
        done_files: files that exist once it has finished.
        record: its record file; ``log`` its output.
        resumable: a rerun after an interruption passes ``--resume`` (when ``path/checkpoint.pt`` exists).
        estimate_s: estimated wall time of the quick preset on the 2-core VM.
        home: the experiment whose folder holds the output (another one's for a shared run).
        after: records of the steps whose outputs it reads; it is done only if its record is newer
            (a retrained run makes its evaluations and reports run again).
        call: what it runs (:mod:`smoothpolicy.reproduce.calls`), paths filled in.
        cpus: the CPUs it asks for as a Ray task (``--backend ray --address``): 1 unless its spec says more.
    """

    kind: Literal["train", "evaluate", "report"]
    name: str
    argv: tuple[str, ...]
    identity: tuple[str, ...]
    path: Path
    done_files: tuple[Path, ...]
    record: Path
    log: Path
    resumable: bool
    estimate_s: float
    home: str
    after: tuple[Path, ...] = ()
    call: Call | None = None
    cpus: int = 1

    @property
    def command(self) -> str:
        return "smoothpolicy " + " ".join(_quote(a) for a in self.argv)


@dataclass(frozen=True)
class Plan:
    """An experiment at a preset and seeds, resolved to folders and commands."""

    experiment: Experiment
    preset: str
    seeds: tuple[int, ...]
    spec: ExperimentSpec
    steps: tuple[Step, ...]
    runs_root: Path
    report_dir: Path
    run_paths: tuple[tuple[tuple[str, int | None], Path], ...]
    split: str = "test"  # the evaluation split of the evaluate/compare steps and the report
    # record -> the config the training step's call builds now (filled by build_configs)
    configs: dict[Path, BuiltConfig] = field(default_factory=dict, compare=False)

    def run_path(self, name: str, seed: int | None) -> Path:
        paths = dict(self.run_paths)
        return paths.get((name, seed)) or paths[(name, None)]

    def seeds_of(self, name: str) -> tuple[int | None, ...]:
        run = run_by_name(self.spec, name)
        return self.seeds if run.seeded else (None,)


def _quote(arg: str) -> str:
    import shlex

    return shlex.quote(arg)


# ---------------------------------------------------------------------------------------- validation
def get_experiment(name: str) -> Experiment:
    if name not in EXPERIMENTS:
        raise UsageError(
            f"experiment {name!r} is not known; accepted: {', '.join(EXPERIMENTS)} (see --list)."
        )
    return EXPERIMENTS[name]


def check_preset(experiment: Experiment, preset: str) -> str:
    if preset not in experiment.preset_names:
        raise UsageError(
            f"--preset {preset!r} is not a preset of {experiment.name}; accepted: "
            f"{', '.join(p for p in experiment.preset_names if p in PRESETS)}."
        )
    return preset


def parse_seeds(text: str | None) -> tuple[int, ...] | None:
    """``"0,1,2"`` → ``(0, 1, 2)``; ``None`` → ``None`` (the preset's default seeds)."""
    if text is None:
        return None
    parts = [p.strip() for p in text.split(",")]
    if not parts or any(not p.isdigit() for p in parts):
        raise UsageError(f"--seeds {text!r} must be comma-separated integers >= 0, e.g. 0,1,2.")
    seeds = tuple(int(p) for p in parts)
    if len(set(seeds)) != len(seeds):
        raise UsageError(f"--seeds {text!r} lists a seed twice; give each seed once, e.g. 0,1,2.")
    return seeds


# -------------------------------------------------------------------------------------------- plan
def plan(
    name: str,
    preset: str = "quick",
    *,
    seeds: Sequence[int] | None = None,
    runs_root: str | Path = "runs/reproduce",
    reports_root: str | Path = "reports",
    backend: str | None = None,
    address: str | None = None,
    split: str = "test",
) -> Plan:
    """Resolve experiment ``name`` at ``preset`` into its steps (nothing runs).

    Folders: ``<runs_root>/<home>/<preset>/<run>[-seed<S>]`` (``home`` = the experiment holding the run),
    reports ``<reports_root>/<name>/<preset>/`` (``seed<S>/`` per seed for the ``compare`` reports);
    ``split="val"`` evaluates and compares on the val split (``eval-val-*.json``) and reports to
    ``<reports_root>/<name>/<preset>-val/``.
    """
    from smoothpolicy.evaluation import check_split

    exp = get_experiment(name)
    check_preset(exp, preset)
    check_split(split)
    if backend not in (None, "local", "ray"):
        raise UsageError(f"--backend {backend!r} is not known; accepted: local, ray.")
    if address is not None and backend != "ray":
        raise UsageError("--address is the Ray cluster's address; give it with --backend ray.")
    spec = exp.spec(preset)
    seeds = tuple(seeds) if seeds is not None else spec.default_seeds
    root = Path(runs_root)
    report_dir = Path(reports_root) / exp.name / (preset if split == "test" else f"{preset}-{split}")
    cache = root / ".to-baseline"

    def base(run: Run) -> Path:
        return root / (run.home or exp.name) / preset

    paths: dict[tuple[str, int | None], Path] = {}
    for run in spec.runs:
        for s in seeds if run.seeded else (None,):
            paths[(run.name, s)] = base(run) / (run.name if s is None else f"{run.name}-seed{s}")

    def resolver(seed: int | None) -> Callable[[str], str]:
        """``@cache`` -> the cache folder, ``@NAME`` -> the path of run NAME (of ``seed``), else as it is."""

        def resolve(t: str) -> str:
            if t == CACHE:
                return str(cache)
            if t.startswith("@"):
                ref = run_by_name(spec, t[1:])
                return str(paths[(ref.name, seed if ref.seeded else None)])
            return t

        return resolve

    def record_of(name: str, seed: int | None) -> Path:
        run = run_by_name(spec, name)
        path = paths[(run.name, seed if run.seeded else None)]
        return base(run) / RECORDS / f"{path.name}.json"

    resources = {} if backend is None else {"backend": backend, "address": address}
    steps: list[Step] = []
    for run in spec.runs:
        for s in seeds if run.seeded else (None,):
            path = paths[(run.name, s)]
            seed = {} if s is None else {"seed": s}  # an unseeded run keeps its call's own seed
            pure = replace(run.call.with_paths(resolver(s)), out=str(path), progress=False, **seed)
            call = replace(pure, **resources) if run.backend else pure
            done = (path,) if run.output == "file" else (path / run.done_file,)
            after = tuple(record_of(t[1:], s) for t in run.call.references() if t != CACHE)
            steps.append(
                Step(
                    "train",
                    f"{call.name} {path.name}",
                    call.argv(),
                    pure.argv(),
                    path,
                    done,
                    record_of(run.name, s),
                    base(run) / RECORDS / f"{path.name}.log",
                    run.resumable,
                    run.quick_s,
                    run.home or exp.name,
                    after,
                    call,
                    run.cpus,
                )
            )
    for ev in spec.evaluations:
        run = run_by_name(spec, ev.run)
        for s in seeds if run.seeded else (None,):
            path = paths[(run.name, s)]
            split_aware = ev.call.name in SPLIT_COMMANDS
            on_split = {"split": split} if split_aware and split != "test" else {}
            call = replace(ev.call.with_paths(resolver(s)), folder=str(path), progress=False, **on_split)
            argv = call.argv()
            outputs = ev.outputs
            if split_aware and split != "test":
                # the same file of the other split: runs.eval_file_name puts the split first
                outputs = tuple(
                    run_files.eval_file_name(f.removeprefix("eval-").removesuffix(".json"), split=split)
                    for f in outputs
                )
            rid = f"{call.name}-{path.name}-{_digest(argv)}"
            steps.append(
                Step(
                    "evaluate",
                    f"{call.name} {path.name}",
                    argv,
                    argv,
                    path,
                    tuple(path / f for f in outputs),
                    base(run) / RECORDS / f"{rid}.json",
                    base(run) / RECORDS / f"{rid}.log",
                    False,
                    ev.quick_s,
                    exp.name,
                    (record_of(run.name, s),),
                    call,
                    ev.cpus,
                )
            )
    own = root / exp.name / preset / RECORDS
    for cmp in spec.compares:
        for s in seeds:
            out = report_dir / f"seed{s}" / cmp.name if cmp.name else report_dir / f"seed{s}"
            runs = [str(paths[(r, s if run_by_name(spec, r).seeded else None)]) for r in cmp.runs]
            on_split = {} if split == "test" else {"split": split}
            call = replace(cmp.call.with_paths(resolver(s)), runs=tuple(runs), out=str(out), progress=False,
                           **on_split)  # fmt: skip
            argv = call.argv()
            rid = f"compare-{cmp.name or 'report'}-seed{s}-{_digest(argv)}"
            deps = {str(record_of(r, s)) for r in cmp.runs}
            evals = [st.record for st in steps if st.kind == "evaluate" and str(st.path) in runs]
            steps.append(
                Step(
                    "report",
                    f"compare {out.relative_to(report_dir)}",
                    argv,
                    argv,
                    out,
                    (out / cmp.done_file,),
                    own / f"{rid}.json",
                    own / f"{rid}.log",
                    False,
                    cmp.quick_s,
                    exp.name,
                    tuple(sorted(map(Path, deps))) + tuple(evals),
                    call,
                    cmp.cpus,
                )
            )
    return Plan(exp, preset, seeds, spec, tuple(steps), root, report_dir, tuple(paths.items()), split)


def _digest(argv: Sequence[str]) -> str:
    return hashlib.sha256("\0".join(argv).encode()).hexdigest()[:10]


# ------------------------------------------------------------------------------------------ status
def read_record(step: Step) -> dict | None:
    try:
        return json.loads(step.record.read_text())
    except (OSError, ValueError):
        return None


def is_done(step: Step) -> bool:
    """The step finished with this command and its outputs are there.

    Raises:
        UsageError: a training folder holds a finished run of a *different* command.
    """
    rec = read_record(step)
    if rec is None:
        return False
    if list(rec.get("identity", [])) != list(step.identity):
        if step.kind == "train":
            raise UsageError(
                f"run folder {str(step.path)!r} was made by another command ({' '.join(rec.get('identity', []))}); "
                f"remove it and {str(step.record)!r} to train it with this experiment's command."
            )
        return False
    if not all(p.exists() for p in step.done_files):
        return False
    mtime = step.record.stat().st_mtime_ns
    return all(dep.exists() and dep.stat().st_mtime_ns <= mtime for dep in step.after)


def _holds_run(step: Step) -> bool:
    """The training folder holds a run the step would keep: a finished one (done) or one to resume."""
    if step.kind != "train" or not (step.path / run_files.CONFIG).is_file():
        return False
    return is_done(step) or (step.resumable and (step.path / run_files.CHECKPOINT).exists())


def stale_changes(p: Plan, step: Step) -> list[run_files.FieldChange]:
    """The config fields in which the run in a training step's folder differs from what its command builds
    now (none: not stale, not a training step, nothing in its folder to keep, or no config built)."""
    built = p.configs.get(step.record)
    if built is None or not _holds_run(step):
        return []
    saved = run_files.open_run(step.path).config
    return run_files.config_changes(saved, built.config, defaults=built.defaults, ignore=RESOURCE_FIELDS)


def _changes_text(changes: Sequence[run_files.FieldChange]) -> str:
    return ", ".join(map(str, changes))


def stale_folder(path: Path) -> Path:
    """Where ``--retrain-stale`` moves a stale folder: ``<folder>.stale-<n>``, the first ``n >= 1`` free."""
    n = 1
    while path.with_name(f"{path.name}.stale-{n}").exists():
        n += 1
    return path.with_name(f"{path.name}.stale-{n}")


def stale_steps(p: Plan) -> list[tuple[Step, str]]:
    """The stale training steps of ``p``, in plan order, each with why: ``config changed: <fields>`` (its
    folder's config differs from what its command builds now, :func:`stale_changes`), or ``reads stale
    <names>`` (its output exists and was made from a stale step's output, e.g. demonstrations of a stale
    expert, or a GAIL run on them: continuing it with ``--resume`` would keep what the stale input made)."""
    out: list[tuple[Step, str]] = []
    stale: dict[Path, str] = {}  # record -> step name
    for step in p.steps:
        if step.kind != "train":
            continue
        changes = stale_changes(p, step)
        if changes:
            why = f"config changed: {_changes_text(changes)}"
        else:
            inputs = [stale[r] for r in step.after if r in stale]
            if not inputs or not step.path.exists():
                continue
            why = f"reads stale {', '.join(inputs)}"
        stale[step.record] = step.path.name
        out.append((step, why))
    return out


def check_stale(
    p: Plan, *, retrain_stale: bool = False, echo: Callable[[str], None] = lambda s: None
) -> list[Step]:
    """Refuse a plan with stale training steps (:func:`stale_steps`), or (``retrain_stale``) move each one's
    output aside to :func:`stale_folder` (its record beside it in ``.steps/``) so that it trains again.
    Returns the stale steps.

    Raises:
        UsageError: a stale step and not ``retrain_stale`` (one sentence; nothing is touched).
    """
    stale = stale_steps(p)
    if stale and not retrain_stale:
        step, why = stale[0]
        detail = (
            f"was trained with another config than its command builds now ({why.removeprefix('config changed: ')})"
            if why.startswith("config changed")
            else f"was made from {why.removeprefix('reads ')}"
        )
        more = f" (and {len(stale) - 1} more stale outputs: see --dry-run)" if len(stale) > 1 else ""
        raise UsageError(
            f"{'run folder' if step.path.is_dir() else 'file'} {str(step.path)!r} {detail}{more}; remove it and "
            f"its record {str(step.record)!r} to train it again, or pass --retrain-stale to move it aside to "
            f"{str(stale_folder(step.path))!r} and train it again."
        )
    for step, why in stale:
        dest = stale_folder(step.path)
        step.path.rename(dest)
        if step.record.exists():
            step.record.rename(
                step.record.with_name(f"{step.record.stem}.{dest.name.rsplit('.', 1)[1]}.json")
            )
        echo(f"{step.name}: stale ({why}); moved to {dest}, training it again")
    return [s for s, _ in stale]


def build_configs(p: Plan) -> Plan:
    """Build each training step's config from its call (:meth:`smoothpolicy.reproduce.calls.Call.config`: the
    functions the CLI's parser hands its options to; no command line is parsed).

    Returns:
        ``p`` with :attr:`Plan.configs`: the config each training step builds now, as JSON, for the stale
        check (:func:`stale_changes`). A ``match_samples`` step builds its config from the run it matches,
        so only once that run has finished.

    Raises:
        UsageError: a step's configuration is invalid (a registry bug; tests build every one).
    """
    from smoothpolicy.config import field_defaults

    configs: dict[Path, BuiltConfig] = {}
    for step in p.steps:
        if step.kind != "train" or step.call is None:
            continue
        matched = getattr(step.call, "match_samples", None)
        if matched and not (Path(matched) / run_files.METRICS).is_file():
            continue  # built once the matched run has finished
        cfg = step.call.config(log=lambda line: None)
        if cfg is not None:
            configs[step.record] = BuiltConfig(run_files.config_dict(cfg), field_defaults(type(cfg)))
    return replace(p, configs=configs)


def check_commands(p: Plan, parser: argparse.ArgumentParser) -> Plan:
    """The CLI's cross-check of a plan: ``parser`` (``smoothpolicy.cli.build_parser()``, handed in: this
    package never imports the CLI) parses every step's command line, and for each training step the config
    the CLI builds from it equals the one its call builds (:func:`build_configs`), field for field and in
    type. Running a plan needs none of this; tests call it for every experiment.

    Returns:
        :func:`build_configs` of ``p``.

    Raises:
        UsageError: a command line does not parse, or the CLI builds another config from it.
    """
    import contextlib
    import io

    built = build_configs(p)
    for step in p.steps:
        argv = list(step.argv) + (["--resume"] if step.resumable else [])
        try:
            args = parser.parse_args(argv)
        except SystemExit as exc:
            raise UsageError(
                f"step {step.name!r}: `{step.command}` does not parse (exit {exc.code})."
            ) from None
        want = built.configs.get(step.record)
        if want is None or not callable(getattr(args, "config", None)):
            continue
        with contextlib.redirect_stdout(io.StringIO()):
            cfg = args.config(args)
        got = run_files.config_dict(cfg)
        if json.dumps(got, sort_keys=True) != json.dumps(want.config, sort_keys=True):
            diff = sorted(k for k in {*got, *want.config} if got.get(k) != want.config.get(k))
            raise UsageError(
                f"step {step.name!r}: the CLI builds another config from `{step.command}` than its call "
                f"(fields {diff})."
            )
    return built


# ------------------------------------------------------------------------------------------ machine
# ------------------------------------------------------------------------------------------ dry run
def describe(p: Plan) -> str:
    """The dry-run listing: every step, whether it is done, and its command."""
    lines = [
        f"{p.experiment.name} ({p.experiment.paper}), preset {p.preset}, seeds {','.join(map(str, p.seeds))}:"
    ]
    todo = 0.0
    stale = {step.record: why for step, why in stale_steps(p)}
    again: set[Path] = set()  # records of stale trainings and of the steps that read them: all run again
    for i, step in enumerate(p.steps, 1):
        if step.record in stale or again & set(step.after):
            again.add(step.record)
        if step.record in stale:
            todo += step.estimate_s
            state = f"stale ({stale[step.record]})"
        elif step.record in again:
            todo += step.estimate_s
            state = "to run"
        elif is_done(step):
            state = "done"
        else:
            todo += step.estimate_s
            state = "resume" if step.resumable and (step.path / run_files.CHECKPOINT).exists() else "to run"
        lines.append(f"  [{i}/{len(p.steps)}] {step.kind:8s} {state:7s} {step.command}")
    lines.append(f"  report: {p.report_dir / 'report.md'}")
    if p.preset == "quick":
        lines.append(f"  estimated time of the steps to run: {format_seconds(todo)} on a 2-core machine")
    return "\n".join(lines)


def list_experiments() -> str:
    """``--list``: name, paper artefact, description, estimated time of the quick preset (default seeds)."""
    lines = []
    for exp in EXPERIMENTS.values():
        spec = exp.spec("quick")
        p = plan(exp.name, "quick")
        total = sum(s.estimate_s for s in p.steps)
        own = sum(s.estimate_s for s in p.steps if s.home == exp.name)
        shared = f", {format_seconds(total - own)} of it shared with other experiments" if total > own else ""
        seeds = ",".join(map(str, spec.default_seeds))
        lines.append(
            f"{exp.name:20s} {exp.paper}: {exp.description}. "
            f"quick (seeds {seeds}): ~{format_seconds(total)} on 2 cores{shared}."
        )
    return "\n".join(lines)


# -------------------------------------------------------------------------------------------- execute
def _locks(step: Step, train_paths: dict[Path, Path]) -> set[Path]:
    """The folders a step writes: its own output, and for a report the run folders it may evaluate into."""
    out = {step.path}
    if step.kind == "report":
        out |= {train_paths[r] for r in step.after if r in train_paths}
    return out


class _LocalSlots:
    """``--jobs N`` on this machine: N slots, each step a child process in a thread of this one."""

    backend = "local"

    def __init__(self, jobs: int) -> None:
        self.jobs, self.max_at_once = jobs, jobs
        self.host = platform.node()
        self._free = list(range(jobs, 0, -1))
        self._slot: dict[int, int] = {}

    def admits(self, step: Step, running: list[Step]) -> bool:
        return bool(self._free)

    def take(self, i: int, step: Step) -> str:
        self._slot[i] = self._free.pop()
        return f", slot {self._slot[i]} of {self.jobs}" if self.jobs > 1 else ""

    def release(self, i: int) -> None:
        self._free.append(self._slot.pop(i))

    def run(self, i: int, step: Step, say: Callable[[str], None]) -> Outcome:
        attempts, rc = 0, 0
        started = _dt.datetime.now().astimezone().isoformat(timespec="seconds")
        ts = time.perf_counter()
        while attempts < 2:
            attempts += 1
            call = _prepare(step)
            rc = _run_child(call, step.log)
            if not _died(rc) or attempts == 2:
                break
            say(f"its process died (exit {rc}); running it once more")
        ran = {
            "host": self.host,
            "backend": "local",
            "slot": self._slot[i],
            "jobs": self.jobs,
            "attempts": attempts,
        }
        return Outcome(rc, time.perf_counter() - ts, list(call.argv()), attempts, started, ran)

    def cancel(self) -> None:  # the children got the terminal's SIGINT and are saving
        pass

    def close(self) -> None:
        pass


def execute(
    p: Plan,
    *,
    command: str,
    echo: Callable[[str], None] = lambda s: print(s, flush=True),
    jobs: int = 1,
    retrain_stale: bool = False,
    cluster: str | None = None,
) -> int:
    """Run the steps that are not done, up to ``jobs`` at once (or as Ray tasks on ``cluster``), one line per
    step, then write the report page.

    A step starts once every step whose outputs it reads (``Step.after``) has finished, and never beside a
    step that writes the same folder; each step is a seeded child process with one thread, so the results
    are those of the sequential run (``jobs=1``, plan order) whatever the order or the machine. A step whose
    process dies (a signal, e.g. killed for memory; on Ray also its worker or node) is run once more
    (continuing a training from its checkpoint). Each step's record says where and how it ran (``ran``:
    host, backend, slot of ``jobs`` or Ray node, attempts) and on which machine.

    Args:
        command: the ``smoothpolicy reproduce ...`` command line, for the report.
        jobs: how many steps may run at once on this machine (>= 1); with ``cluster``, when > 1, at most
            that many on the cluster (else as many as its CPUs take).
        retrain_stale: move stale training folders aside and train them again (:func:`check_stale`);
            without it a stale folder stops the run before any step.
        cluster: the address of a Ray cluster to run every step on as a task
            (:mod:`smoothpolicy.reproduce.cluster`; the filesystem must be shared); ``None``: this machine.

    Returns:
        0, the failing step's exit code, or 130 after Ctrl-C (finished steps keep their records).

    Raises:
        UsageError: a bad ``jobs``, an invalid step config, a stale folder, or a cluster that cannot run the
            steps (unreachable, too small, not sharing the runs folder) — before any step runs.
    """
    if jobs < 1:
        raise UsageError(f"--jobs {jobs} must be >= 1 (steps run at once on this machine).")
    p = build_configs(p)  # the configs the steps build now (a matched run may have finished since)
    if cluster is None:
        ex: _LocalSlots | RayExecutor = _LocalSlots(jobs)
    else:
        from smoothpolicy.reproduce.cluster import RayExecutor

        ex = RayExecutor.connect(cluster, p.steps, runs_root=p.runs_root, jobs=jobs)
    try:
        check_stale(p, retrain_stale=retrain_stale, echo=echo)
        return _execute(p, ex, command=command, echo=echo)
    finally:
        ex.close()


def _execute(p: Plan, ex: _LocalSlots | RayExecutor, *, command: str, echo: Callable[[str], None]) -> int:
    """The scheduling loop of :func:`execute` over the executor ``ex`` (local slots or Ray)."""
    from concurrent.futures import FIRST_COMPLETED, ThreadPoolExecutor, wait

    from smoothpolicy.reproduce.summary import write_summary

    pool = ThreadPoolExecutor(max_workers=ex.max_at_once)
    info = machine()
    t0 = time.perf_counter()
    n = len(p.steps)
    producer = {step.record: i for i, step in enumerate(p.steps)}
    deps = [{producer[r] for r in step.after if r in producer} for step in p.steps]
    train_paths = {s.record: s.path for s in p.steps if s.kind == "train"}
    locks = [_locks(step, train_paths) for step in p.steps]
    pending, finished, running = list(range(n)), set(), {}
    failed: int | None = None

    def tag(i: int) -> str:
        return f"[{i + 1}/{n}] {p.steps[i].name}"

    def finish(i: int, out: Outcome) -> int | None:
        """Record step ``i`` if it succeeded; else say why and return the exit code the run ends with."""
        step = p.steps[i]
        if out.rc != 0:
            why = f" ({out.error})" if out.error else ""
            echo(f"{tag(i)}: failed with exit code {out.rc}{why} after {format_seconds(out.wall_s)}; last lines "
                 f"of {step.log}:\n{_tail(step.log)}")  # fmt: skip
            return out.rc if out.rc in (2, 130) else 1
        missing = [str(f) for f in step.done_files if not f.exists()]
        if missing:
            echo(f"{tag(i)}: finished but did not write {', '.join(missing)}; see {step.log}.")
            return 1
        atomic_write_json(step.record, {
            "identity": list(step.identity), "argv": out.argv, "command": step.command, "started": out.started,
            "wall_s": out.wall_s, "resumed": out.resumed, "machine": out.machine or info,
            "experiment": p.experiment.name, "ran": out.ran,
        })  # fmt: skip
        finished.add(i)
        again = f", after {out.attempts} attempts" if out.attempts > 1 else ""
        echo(f"{tag(i)}: done in {format_seconds(out.wall_s)}{again} "
             f"(elapsed {format_seconds(time.perf_counter() - t0)})")  # fmt: skip
        return None

    def collect(done: Iterable[Future[Outcome]]) -> None:
        nonlocal failed
        for fut in done:
            i = running.pop(fut)
            ex.release(i)
            code = finish(i, fut.result())
            failed = failed if failed is not None or code is None else code

    try:
        while pending or running:
            for i in list(pending) if failed is None else []:
                if not deps[i] <= finished:
                    continue
                busy = set().union(*(locks[j] for j in running.values())) if running else set()
                if locks[i] & busy:
                    continue
                step = p.steps[i]
                if not is_done(step) and not ex.admits(step, [p.steps[j] for j in running.values()]):
                    continue
                pending.remove(i)
                if is_done(step):
                    echo(f"{tag(i)}: done already, skipped")
                    finished.add(i)
                    continue
                resumed = (
                    " (resuming)" if step.resumable and (step.path / run_files.CHECKPOINT).exists() else ""
                )
                where = ex.take(i, step)
                echo(f"{tag(i)}: running{resumed}{where}, log {step.log}")
                running[pool.submit(ex.run, i, step, lambda s, i=i: echo(f"{tag(i)}: {s}"))] = i
            if not running:
                if failed is None and pending:  # cannot happen with a well-formed plan: dependencies wait
                    raise RuntimeError(
                        f"steps {[p.steps[i].name for i in pending]} wait on steps that never run"
                    )
                break
            done, _ = wait(list(running), return_when=FIRST_COMPLETED)
            collect(done)
    except KeyboardInterrupt:  # local: the children got SIGINT too; Ray: cancel the tasks; wait for them
        echo("interrupted: waiting for the running steps to save; finished steps are kept, rerun the same "
             "command to continue.")  # fmt: skip
        ex.cancel()
        pool.shutdown(wait=True)
        for fut in [f for f in running if f.done() and not f.exception() and f.result().rc == 0]:
            finish(running.pop(fut), fut.result())  # steps that finished meanwhile keep their records
        return 130
    finally:
        pool.shutdown(wait=True)
    if failed is not None:
        return failed
    report = write_summary(p, command=command, machine=info)
    echo(f"report: {report} (elapsed {format_seconds(time.perf_counter() - t0)})")
    return 0


def reproduce_command(
    experiment: str | None,
    *,
    preset: str = "quick",
    seeds: str | None = None,
    backend: str | None = None,
    address: str | None = None,
    split: str = "test",
    runs: str = "runs/reproduce",
    reports: str = "reports",
    dry_run: bool = False,
    list_only: bool = False,
    jobs: int = 1,
    retrain_stale: bool = False,
    report_only: bool = False,
    echo: Callable[[str], None] = lambda s: print(s, flush=True),
) -> int:
    """``smoothpolicy reproduce``: ``--list``, ``--dry-run``, ``--report-only`` or run an experiment (see
    :func:`execute`). Each training step's config is built from its call (:func:`build_configs`) for the
    stale check.

    ``report_only`` writes the report page from the steps whose outputs are there (a table cell of a step
    without them reads ``–``; a step's wall time is known only where ``reproduce`` ran it) and runs nothing: e.g. the part of an experiment that fitted a machine's time. A stale
    folder is refused as for a run (its numbers are not the preset's).

    ``backend="ray"`` sends every training step's trajectory optimization to Ray (``--backend ray
    --address A`` in its command, as before); with an ``address`` the steps themselves run as Ray tasks on
    that cluster too (:mod:`smoothpolicy.reproduce.cluster`: shared filesystem; ``jobs`` > 1 caps the steps
    at once). Without an address the steps run on this machine (``jobs`` at once).

    Raises:
        UsageError: an unknown experiment, preset, seed list, backend, split, a bad ``jobs``, an output
            root that cannot be written, or a stale training folder without ``retrain_stale`` — before any
            step runs.
    """
    import shlex

    from smoothpolicy.runio import ensure_writable_dir

    if list_only:
        echo(list_experiments())
        return 0
    if not experiment:
        raise UsageError(f"name an experiment (accepted: {', '.join(EXPERIMENTS)}) or pass --list.")
    if jobs < 1:
        raise UsageError(f"--jobs {jobs} must be >= 1 (steps run at once on this machine).")
    if report_only and dry_run:
        raise UsageError("--report-only writes the report and --dry-run writes nothing: give one of them.")
    pl = plan(experiment, preset, seeds=parse_seeds(seeds), runs_root=runs, reports_root=reports,
              backend=backend, address=address, split=split)  # fmt: skip
    pl = build_configs(pl)
    if dry_run:
        echo(describe(pl))
        return 0
    cluster = address if backend == "ray" and address is not None else None
    # an address no cluster answers at: say so at once, before any work (Ray itself retries for minutes)
    if cluster is not None:
        from smoothpolicy.reproduce.cluster import check_address

        check_address(cluster)
    if not retrain_stale or report_only:
        check_stale(pl)
    if not report_only:
        ensure_writable_dir(runs, "--runs")
    ensure_writable_dir(reports, "--reports")
    argv = ["smoothpolicy", "reproduce", experiment, "--preset", preset]
    for flag, value in (("seeds", seeds), ("backend", backend), ("address", address)):
        if value is not None:
            argv += [f"--{flag}", value]
    if split != "test":
        argv += ["--split", split]
    if report_only:
        from smoothpolicy.reproduce.summary import write_summary

        have = sum(all(f.exists() for f in step.done_files) for step in pl.steps)
        report = write_summary(pl, command=shlex.join([*argv, "--report-only"]), machine=machine())
        echo(f"report: {report} ({have} of {len(pl.steps)} steps have their outputs; a table cell of a step "
             "without them reads '–')")  # fmt: skip
        return 0
    if jobs > 1:
        argv += ["--jobs", str(jobs)]
    return execute(pl, command=shlex.join(argv), echo=echo, jobs=jobs, retrain_stale=retrain_stale,
                   cluster=cluster)  # fmt: skip


__all__ = [
    "RESOURCE_FIELDS",
    "SPLIT_COMMANDS",
    "BuiltConfig",
    "Plan",
    "Step",
    "build_configs",
    "check_commands",
    "check_preset",
    "check_stale",
    "describe",
    "execute",
    "get_experiment",
    "is_done",
    "list_experiments",
    "machine",
    "parse_seeds",
    "plan",
    "reproduce_command",
    "stale_changes",
    "stale_folder",
    "stale_steps",
    "step_file",
]
