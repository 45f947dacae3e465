"""A ``smoothpolicy`` sub-command with its options as typed fields: what one ``reproduce`` step runs.

One frozen dataclass per sub-command. A call

* renders its command line, :meth:`Call.argv` (what ``--dry-run``, the report and the step records show;
  ``smoothpolicy ARGV`` runs the same thing);
* builds a training step's config object, :meth:`Call.config` (the stale check), with the function the CLI's
  parser hands its options to (``commands.train.<name>_config_of``);
* runs in this process, :meth:`Call.run`, through the function the CLI's handler calls (``commands`` ``run_*``):
  what ``python -m smoothpolicy.reproduce.child STEP.json`` does in the step's own child process;
* travels to that child as JSON (:meth:`Call.to_json`, :func:`call_from_json`).

Config fields a step sets beyond the sub-command's own options are ``fields``: ``(field, value)`` pairs in
command-line order (``--field-name value``; a nested field ``a.b`` as ``--set a.b=value``), each value a
``str``, ``bool``, ``int``, ``float`` or tuple of ints, written as :func:`text` and parsed from that text by
the field's type hint (:func:`smoothpolicy.config.apply_overrides`) exactly as the CLI parses it, so the
call and the CLI build the same config (``1`` for a float field is written ``1`` and read as ``1.0``). A string may be ``@NAME`` (the path of run ``NAME``) or ``@cache`` (the shared TO-baseline
cache), which the planner resolves (:meth:`Call.with_paths`). A call checks its fields' types when it is
made (a ``TypeError`` names a registry bug). Nothing here parses a command line or imports the CLI.
"""

from __future__ import annotations

import dataclasses
import functools
import types
import typing
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar, Literal

Value = str | bool | int | float | tuple[int, ...]
Fields = tuple[tuple[str, Value], ...]  # (config field, value) in command-line order


def text(value: Value) -> str:
    """``value`` as the command line writes it: ``true``/``false``, ``64,64`` for a tuple, else ``str``."""
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, tuple):
        return ",".join(map(str, value))
    return str(value)


def _opt(name: str, value: Any) -> list[str]:
    """``["--name", "value"]``; nothing for ``None``."""
    return [] if value is None else ["--" + name.replace("_", "-"), str(value)]


def _flag(name: str, on: bool) -> list[str]:
    return ["--" + name.replace("_", "-")] if on else []


def _fields(fields: Fields) -> list[str]:
    """``--name value`` per field; a nested one (``trpo.batch_size``) as ``--set trpo.batch_size=value``."""
    return [
        a
        for name, value in fields
        for a in (["--set", f"{name}={text(value)}"] if "." in name else _opt(name, text(value)))
    ]


def _is(value: Any, hint: Any) -> bool:
    """``value`` is of type ``hint`` (``str``, ``int``, ``float``, ``bool``, ``Literal``, ``X | None``,
    ``tuple[X, ...]``, ``tuple[X, Y]``); an ``int`` field takes no ``bool``, a ``float`` field takes an ``int``."""
    origin, args = typing.get_origin(hint), typing.get_args(hint)
    if origin in (typing.Union, types.UnionType):
        return any(_is(value, a) for a in args)
    if origin is Literal:
        return value in args
    if origin is tuple:
        if not isinstance(value, tuple):
            return False
        if len(args) == 2 and args[1] is Ellipsis:
            return all(_is(v, args[0]) for v in value)
        return len(value) == len(args) and all(_is(v, a) for v, a in zip(value, args, strict=True))
    if hint is type(None):
        return value is None
    if hint is float:
        return isinstance(value, (int, float)) and not isinstance(value, bool)
    if hint is int:
        return isinstance(value, int) and not isinstance(value, bool)
    return isinstance(value, hint)


@functools.cache
def _hints(cls: type) -> dict[str, Any]:
    return {f.name: typing.get_type_hints(cls)[f.name] for f in dataclasses.fields(cls)}


@dataclass(frozen=True, kw_only=True)
class Call:
    """A sub-command call.

    Attributes:
        progress: show progress bars (``False``: ``--no-progress``, as every step runs).
    """

    kind: ClassVar[Literal["train", "evaluate", "report"]]
    progress: bool = True

    def __post_init__(self) -> None:
        for name, hint in _hints(type(self)).items():
            if not _is(getattr(self, name), hint):
                raise TypeError(f"{type(self).__name__}.{name} must be {hint}, got {getattr(self, name)!r}.")

    def argv(self) -> tuple[str, ...]:
        """The ``smoothpolicy`` arguments of this call."""
        raise NotImplementedError

    def run(self) -> int:
        """Do it in this process (the CLI's function of this sub-command); the exit code."""
        raise NotImplementedError

    def config(self, log: Callable[[str], None] = print) -> Any:
        """The config object a training call trains with (``None``: not a training call)."""
        return None

    @property
    def name(self) -> str:
        """The sub-command (``train``, ``expert``, ``evaluate``, ...)."""
        return self.argv()[0]

    def _tail(self) -> list[str]:
        return _flag("no_progress", not self.progress)

    def with_paths(self, resolve: Callable[[str], str]) -> Call:
        """A copy with ``resolve`` applied to every string (in tuples and ``fields`` too)."""

        def fix(value: Any) -> Any:
            if isinstance(value, str):
                return resolve(value)
            if isinstance(value, tuple):
                return tuple(fix(v) for v in value)
            return value

        return dataclasses.replace(
            self, **{f.name: fix(getattr(self, f.name)) for f in dataclasses.fields(self)}
        )

    def references(self) -> tuple[str, ...]:
        """The ``@NAME`` tokens of its strings (``@cache`` included), in field order."""
        seen: list[str] = []

        def walk(value: Any) -> None:
            if isinstance(value, str) and value.startswith("@"):
                seen.append(value)
            elif isinstance(value, tuple):
                for v in value:
                    walk(v)

        for f in dataclasses.fields(self):
            walk(getattr(self, f.name))
        return tuple(seen)

    def to_json(self) -> dict[str, Any]:
        """``{"call": class name, "fields": {...}}``, JSON-ready (tuples as lists)."""
        import json

        return {"call": type(self).__name__, "fields": json.loads(json.dumps(dataclasses.asdict(self)))}


@dataclass(frozen=True, kw_only=True)
class Training(Call):
    """A call that writes a run folder (or a file) at ``out``.

    Attributes:
        out: the run folder (or file) to write.
        seed: the seed (``--seed``; ``None``: the command's default).
    """

    kind: ClassVar[Literal["train"]] = "train"
    out: str = ""
    seed: int | None = None

    def _tail(self) -> list[str]:
        return ["--out", self.out, *_opt("seed", self.seed), *super()._tail()]

    def _fields_and_seed(self, fields: Fields) -> dict[str, str]:
        """``fields`` and the seed as the command line writes them (parsed by type as the CLI parses them)."""
        return {**{k: text(v) for k, v in fields}, **({} if self.seed is None else {"seed": str(self.seed)})}


@dataclass(frozen=True, kw_only=True)
class TrainVeronica(Training):
    """``smoothpolicy train veronica|bc --task T --reg R --preset P [fields]``.

    Attributes:
        algorithm: ``veronica`` or ``bc``.
        task: the task (``VeronicaConfig.task``).
        reg: the regularizer (``VeronicaConfig.reg``).
        preset: ``quick`` or ``paper``.
        fields: further ``VeronicaConfig`` fields.
        backend: trajectory-optimization backend (``local``, ``ray``; ``None``: the preset's).
        address: Ray cluster address.
        resume: continue from the folder's checkpoint.
    """

    algorithm: Literal["veronica", "bc"] = "veronica"
    task: str
    reg: str
    preset: str = "quick"
    fields: Fields = ()
    backend: str | None = None
    address: str | None = None
    resume: bool = False

    def argv(self) -> tuple[str, ...]:
        head = ["train", self.algorithm, "--task", self.task, "--reg", self.reg, "--preset", self.preset]
        resources = [*_opt("backend", self.backend), *_opt("address", self.address)]
        return (*head, *_fields(self.fields), *self._tail(), *resources, *_flag("resume", self.resume))

    def config(self, log: Callable[[str], None] = print) -> Any:
        from smoothpolicy.commands.train import veronica_config_of

        sets = {"task": self.task, "reg": self.reg, **self._fields_and_seed(self.fields)}
        sets |= {k: v for k, v in (("backend", self.backend), ("address", self.address)) if v is not None}
        return veronica_config_of(self.algorithm, self.preset, sets)

    def run(self) -> int:
        from smoothpolicy.commands.train import run_train_veronica

        return run_train_veronica(self.config(), self.out, algorithm=self.algorithm, preset=self.preset,
                                  resume=self.resume, progress=self.progress)  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class Expert(Training):
    """``smoothpolicy expert --env ENV --preset P [--steps N] [fields]``: a TRPO expert.

    Attributes:
        env: Gymnasium id.
        preset: ``zoo`` (the command's default), ``quick`` or ``paper``; the registry names one always.
        steps: environment steps (``None``: the preset's iterations).
        fields: further ``TRPOConfig`` fields.
        resume: continue from the folder's checkpoint.
    """

    env: str
    preset: str = "zoo"  # smoothpolicy.algorithms.trpo.EXPERT_PRESET (not imported: torch)
    steps: int | None = None
    fields: Fields = ()
    resume: bool = False

    def argv(self) -> tuple[str, ...]:
        head = ["expert", "--env", self.env, "--preset", self.preset, *_opt("steps", self.steps)]
        return (*head, *_fields(self.fields), *self._tail(), *_flag("resume", self.resume))

    def config(self, log: Callable[[str], None] = print) -> Any:
        from smoothpolicy.commands.train import expert_config_of

        return expert_config_of(self.env, self.preset, self.steps, self._fields_and_seed(self.fields))

    def run(self) -> int:
        from smoothpolicy.commands.train import run_expert

        return run_expert(
            self.config(), self.out, preset=self.preset, resume=self.resume, progress=self.progress
        )


@dataclass(frozen=True, kw_only=True)
class Demos(Training):
    """``smoothpolicy demos EXPERT``: demonstrations of an expert run into the file ``out``.

    Attributes:
        expert: the expert's run folder.
        episodes: episodes (``None``: SPaCIL Table 3's count).
        minari_id: also write a Minari dataset with this id.
    """

    expert: str
    episodes: int | None = None
    minari_id: str | None = None

    def argv(self) -> tuple[str, ...]:
        head = ["demos", self.expert, *_opt("episodes", self.episodes)]
        return (*head, "--out", self.out, *_opt("seed", self.seed), *_opt("minari_id", self.minari_id),
                *_flag("no_progress", not self.progress))  # fmt: skip

    def run(self) -> int:
        from smoothpolicy.commands.train import run_demos

        return run_demos(self.expert, self.out, episodes=self.episodes, seed=self.seed or 0,
                         minari_id=self.minari_id, progress=self.progress)  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class TrainImitation(Training):
    """``smoothpolicy train gail|spacil --env ENV --demos FILE --preset P [fields]``.

    Attributes:
        algorithm: ``gail`` or ``spacil``.
        env: Gymnasium id.
        demos: the demonstration file.
        preset: ``quick`` or ``paper``.
        iterations: ``trpo.iterations`` (``None``: the preset's).
        batch_size: ``trpo.batch_size`` (``None``: the preset's).
        fields: further ``GAILConfig`` fields (``trpo.x`` for the generator's).
        resume: continue from the folder's checkpoint.
    """

    algorithm: Literal["gail", "spacil"]
    env: str
    demos: str
    preset: str = "quick"
    iterations: int | None = None
    batch_size: int | None = None
    fields: Fields = ()
    resume: bool = False

    def argv(self) -> tuple[str, ...]:
        head = ["train", self.algorithm, "--env", self.env, "--demos", self.demos, "--preset", self.preset]
        head += [*_opt("iterations", self.iterations), *_opt("batch_size", self.batch_size)]
        return (*head, *_fields(self.fields), *self._tail(), *_flag("resume", self.resume))

    def config(self, log: Callable[[str], None] = print) -> Any:
        from smoothpolicy.commands.train import imitation_config_of

        aliases = (("trpo.iterations", self.iterations), ("trpo.batch_size", self.batch_size))
        sets = {k: str(v) for k, v in aliases if v is not None} | {
            "demos": self.demos,
            **{k: text(v) for k, v in self.fields},
        }
        return imitation_config_of(self.algorithm, self.env, self.preset, self.seed or 0, sets)

    def run(self) -> int:
        from smoothpolicy.commands.train import run_train_imitation

        return run_train_imitation(self.config(), self.out, preset=self.preset, resume=self.resume,
                                   progress=self.progress)  # fmt: skip


@dataclass(frozen=True, kw_only=True)
class TrainPPO(Training):
    """``smoothpolicy train ppo [--match-samples RUN] [fields] [--resume]``.

    Attributes:
        match_samples: a VERONICA/BC run folder whose sample count (and task) the run takes.
        fields: further ``PPOConfig`` fields.
        resume: continue from the folder's checkpoint (the last rollout boundary) up to ``steps`` in all.
    """

    match_samples: str | None = None
    fields: Fields = ()
    resume: bool = False

    def argv(self) -> tuple[str, ...]:
        return (
            "train",
            "ppo",
            *_opt("match_samples", self.match_samples),
            *_fields(self.fields),
            *self._tail(),
            *_flag("resume", self.resume),
        )

    def config(self, log: Callable[[str], None] = print) -> Any:
        from smoothpolicy.commands.train import ppo_config_of

        return ppo_config_of(self.match_samples, self._fields_and_seed(self.fields), log=log)

    def run(self) -> int:
        from smoothpolicy.commands import log
        from smoothpolicy.commands.train import run_train_ppo

        return run_train_ppo(self.config(log), self.out, resume=self.resume, progress=self.progress)


@dataclass(frozen=True, kw_only=True)
class TrainSB3(Training):
    """``smoothpolicy train sb3-ppo|sb3-sac [fields]``.

    Attributes:
        algorithm: ``sb3-ppo`` or ``sb3-sac``.
        fields: ``SB3Config`` fields (``env``, ``steps``, ``reg``, ``coef``, ...).
        resume: continue from the folder's checkpoint up to ``steps`` in all.
    """

    algorithm: Literal["sb3-ppo", "sb3-sac"]
    fields: Fields = ()
    resume: bool = False

    def argv(self) -> tuple[str, ...]:
        return ("train", self.algorithm, *_fields(self.fields), *self._tail(), *_flag("resume", self.resume))

    def config(self, log: Callable[[str], None] = print) -> Any:
        from smoothpolicy.commands.train import sb3_config_of

        return sb3_config_of(self.algorithm, self._fields_and_seed(self.fields))

    def run(self) -> int:
        from smoothpolicy.commands.train import run_train_sb3

        return run_train_sb3(self.config(), self.out, resume=self.resume, progress=self.progress)


@dataclass(frozen=True, kw_only=True)
class Evaluate(Call):
    """``smoothpolicy evaluate RUN --disturbance D1,D2,...`` (``None``: the command's default).

    Attributes:
        folder: the run folder.
        disturbances: disturbance labels (``none``, ``sensor:0.01``, ...).
        episodes: initial states per disturbance.
        seed: seed of the starts, goals and noise.
        cache: the TO-baseline cache folder.
        workers: TO worker processes of the baseline.
        mode: grasp mode (``free``, ``holding``, ``both``).
        split: ``val`` or ``test``.
    """

    kind: ClassVar[Literal["evaluate"]] = "evaluate"
    folder: str = ""
    disturbances: tuple[str, ...] = ("none",)
    episodes: int | None = None
    seed: int | None = None
    cache: str | None = None
    workers: int | None = None
    mode: str | None = None
    split: str | None = None

    def argv(self) -> tuple[str, ...]:
        opts = [*_opt("episodes", self.episodes), "--disturbance", ",".join(self.disturbances)]
        opts += [*_opt("seed", self.seed), *_opt("cache", self.cache), *_opt("workers", self.workers)]
        return (
            "evaluate",
            self.folder,
            *opts,
            *_opt("mode", self.mode),
            *_opt("split", self.split),
            *self._tail(),
        )

    def settings(self) -> Any:
        from smoothpolicy.commands.evaluate import eval_settings_of

        names = ("episodes", "seed", "split", "cache", "workers", "mode")
        given = {n: getattr(self, n) for n in names if getattr(self, n) is not None}
        return eval_settings_of(given, progress=self.progress)

    def run(self) -> int:
        from smoothpolicy.commands.evaluate import run_evaluate

        return run_evaluate(self.folder, self.disturbances, self.settings())


@dataclass(frozen=True, kw_only=True)
class PerturbCheck(Call):
    """``smoothpolicy perturb-check RUN --noise S1,S2,...`` (``None``: the command's default).

    Attributes:
        folder: the run folder.
        noise: parameter-noise standard deviations, as the command line writes them.
        episodes: episodes per level for the return.
        j_trajectories: trajectories per level for J.
        seed: seed of the parameter noise.
        split: ``val`` or ``test``.
        noise_scale: ``absolute`` (the command's default: a level is the std of every parameter) or
            ``relative`` (a level is each tensor's noise std over its RMS).
        j_states: ``own`` (the command's default) or ``clean`` (every level's J on the unperturbed
            policy's states, so J compares across levels).
    """

    kind: ClassVar[Literal["evaluate"]] = "evaluate"
    folder: str = ""
    noise: tuple[str, ...]
    episodes: int | None = None
    j_trajectories: int | None = None
    seed: int | None = None
    split: str | None = None
    noise_scale: str | None = None
    j_states: str | None = None

    def argv(self) -> tuple[str, ...]:
        opts = ["--noise", ",".join(self.noise), *_opt("episodes", self.episodes)]
        opts += [
            *_opt("j_trajectories", self.j_trajectories),
            *_opt("seed", self.seed),
            *_opt("split", self.split),
            *_opt("noise_scale", self.noise_scale),
            *_opt("j_states", self.j_states),
        ]
        return ("perturb-check", self.folder, *opts, *self._tail())

    def run(self) -> int:
        from smoothpolicy.commands.evaluate import run_perturb_check

        names = ("episodes", "j_trajectories", "seed", "split", "noise_scale", "j_states")
        given = {n: getattr(self, n) for n in names if getattr(self, n) is not None}
        return run_perturb_check(self.folder, ",".join(self.noise), progress=self.progress, **given)


@dataclass(frozen=True, kw_only=True)
class CompareRuns(Call):
    """``smoothpolicy compare RUNS --out OUT`` (``None``: the command's default).

    Attributes:
        runs: run folders of one task.
        out: the report folder.
        zeta: noise radius of the sensor and transition disturbances.
        mass: link-mass change of the model mismatch.
        episodes: initial states per disturbance.
        seed: seed of the starts, goals and noise.
        cache: the TO-baseline cache folder.
        also: further disturbances for the report.
        title: the report's title.
        reuse_only: simulate nothing, report from existing evaluation files.
        split: ``val`` or ``test``.
    """

    kind: ClassVar[Literal["report"]] = "report"
    runs: tuple[str, ...] = ()
    out: str = ""
    zeta: float | None = None
    mass: float | None = None
    episodes: int | None = None
    seed: int | None = None
    cache: str | None = None
    also: tuple[str, ...] = ()
    title: str | None = None
    reuse_only: bool = False
    split: str | None = None

    def argv(self) -> tuple[str, ...]:
        opts = ["--out", self.out, *_opt("zeta", self.zeta), *_opt("mass", self.mass)]
        opts += [*_opt("episodes", self.episodes), *_opt("seed", self.seed), *_opt("cache", self.cache)]
        opts += [*_opt("also", ",".join(self.also) if self.also else None), *_opt("title", self.title)]
        opts += [*_flag("reuse_only", self.reuse_only), *_opt("split", self.split)]
        return ("compare", *self.runs, *opts, *self._tail())

    def run(self) -> int:
        from smoothpolicy.commands.evaluate import eval_settings_of, run_compare

        names = ("episodes", "seed", "split", "cache")
        settings = eval_settings_of(
            {n: getattr(self, n) for n in names if getattr(self, n) is not None}, progress=self.progress
        )
        given = {n: getattr(self, n) for n in ("zeta", "mass", "title") if getattr(self, n) is not None}
        return run_compare(self.runs, self.out, settings, also=",".join(self.also), reuse_only=self.reuse_only,
                           **given)  # fmt: skip


CALLS: dict[str, type[Call]] = {
    c.__name__: c
    for c in (
        TrainVeronica,
        Expert,
        Demos,
        TrainImitation,
        TrainPPO,
        TrainSB3,
        Evaluate,
        PerturbCheck,
        CompareRuns,
    )
}


def call_from_json(data: dict[str, Any]) -> Call:
    """The call :meth:`Call.to_json` wrote (lists back to tuples)."""

    def tuples(value: Any) -> Any:
        return tuple(tuples(v) for v in value) if isinstance(value, list) else value

    cls = CALLS[data["call"]]
    return cls(**{k: tuples(v) for k, v in data["fields"].items()})


__all__ = [
    "CALLS",
    "Call",
    "CompareRuns",
    "Demos",
    "Evaluate",
    "Expert",
    "PerturbCheck",
    "TrainImitation",
    "TrainPPO",
    "TrainSB3",
    "TrainVeronica",
    "Training",
    "call_from_json",
    "text",
]
