"""What an experiment is, as data: runs, their evaluations, the report (frozen dataclasses).

An experiment's preset (``quick``, ``paper``) is an :class:`ExperimentSpec`; the registry
(:mod:`smoothpolicy.reproduce.registry`) builds one per preset. What a step runs is a call
(:mod:`smoothpolicy.reproduce.calls`): a sub-command with typed fields, without ``--out``, ``--seed``, the
evaluated folder and ``--no-progress``, which the planner fills in. A string ``@NAME`` in a call stands for
the path of the run ``NAME`` (of the same seed when both are seeded), so a step can read another run's
output (``demos="@hopper-demos.npz"``, ``match_samples="@kuka3-sar"``).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Literal

from smoothpolicy import runs as run_files
from smoothpolicy.reproduce.calls import CompareRuns, Evaluate, PerturbCheck, Training


@dataclass(frozen=True)
class Run:
    """One training (or data-producing) command.

    Attributes:
        name: folder name (``<name>-seed<S>`` per seed when ``seeded``; a file name such as
            ``hopper-demos.npz`` when ``output == "file"``).
        call: what it runs, e.g. ``TrainVeronica(task="kuka3-reach", reg="sar", preset="quick")``.
        label: how tables and captions name it (e.g. ``SAR``).
        seeded: one run per ``--seeds`` entry (``--seed S`` added); else one run with the command's own seed.
        output: ``folder`` (a run folder, ``--out``) or ``file`` (``--out`` is a file).
        done_file: a file inside the folder that a finished run has (checked with the step's record).
        resumable: the command takes ``--resume`` and continues from ``checkpoint.pt``.
        backend: the command takes ``--backend``/``--address`` (trajectory optimization on Ray).
        home: the experiment whose folder holds the run; ``None`` = this experiment. A run shared by
            several experiments is trained once (the same command, checked by a test).
        quick_s: estimated wall time of the ``quick`` preset on the 2-core VM (seconds; for ``--list``).
        cpus: CPUs its step asks for as a Ray task (``reproduce --backend ray --address``).
    """

    name: str
    call: Training
    label: str
    seeded: bool = True
    output: Literal["folder", "file"] = "folder"
    done_file: str = run_files.POLICY
    resumable: bool = True
    backend: bool = False
    home: str | None = None
    quick_s: float = 0.0
    cpus: int = 1


@dataclass(frozen=True)
class Evaluation:
    """A command run on a finished run folder (the call's ``folder``, filled in by the planner).

    Attributes:
        run: the :class:`Run` name it evaluates (each seed of a seeded run).
        call: what it runs, e.g. ``Evaluate(episodes=100, disturbances=("none",), ...)``.
        outputs: files it writes into the run folder (all present = done, with the step's record).
        quick_s: estimated wall time of the ``quick`` preset (seconds).
        cpus: CPUs its step asks for as a Ray task.
    """

    run: str
    call: Evaluate | PerturbCheck
    outputs: tuple[str, ...]
    quick_s: float = 0.0
    cpus: int = 1


@dataclass(frozen=True)
class Compare:
    """One ``smoothpolicy compare`` call per seed, writing ``reports/<experiment>/<preset>/seed<S>/<name>``.

    Attributes:
        name: sub-folder of the seed's report folder (``""``: the seed folder itself).
        runs: run names, in column order (all of one task).
        call: the ``compare`` options (``episodes``, ``also``, ``title``, ...); runs and ``out`` are filled in.
        done_file: the file a finished call has written, relative to its folder (``free/report.md`` where
            ``compare`` writes one report per grasp mode).
        quick_s: estimated wall time (seconds; evaluations are reused, so mostly figures).
        cpus: CPUs its step asks for as a Ray task.
    """

    name: str
    runs: tuple[str, ...]
    call: CompareRuns = field(default_factory=CompareRuns)
    done_file: str = "report.md"
    quick_s: float = 10.0
    cpus: int = 1


# ----------------------------------------------------------------------------------- report tables
@dataclass(frozen=True)
class TaskErrorTable:
    """Task error (m), mean ± std per disturbance (rows) and run (columns), VERONICA Table 1 layout.

    Attributes:
        runs: run names (columns).
        disturbances: row labels (``none``, ``sensor:0.01``, ...).
        paper: ``(column title, {disturbance: "mean ± std"})`` columns of the paper beside ours.
        mode: grasp mode of the evaluation files (``free`` or ``holding``).
    """

    runs: tuple[str, ...]
    disturbances: tuple[str, ...]
    paper: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = ()
    mode: str = "free"


@dataclass(frozen=True)
class MedianErrorTable:
    """Median task error (m) of one disturbance for each run, with the paper's row beside.

    Attributes:
        runs: run names (columns).
        columns: column titles (e.g. ``M = 3``), one per run.
        disturbance: the evaluation used.
        paper: the paper's values, one per column (``""`` where it has none).
    """

    runs: tuple[str, ...]
    columns: tuple[str, ...]
    disturbance: str = "none"
    paper: tuple[str, ...] = ()


@dataclass(frozen=True)
class CostTable:
    """Median and 95th-percentile episode cost and unstable roll-outs per run (undisturbed by default)."""

    runs: tuple[str, ...]
    disturbance: str = "none"
    baseline_task: str | None = None  # also a row of the cached TO baseline of this task (open-loop replay)
    percentiles: tuple[int, ...] = (50, 95)


@dataclass(frozen=True)
class ModeTable:
    """Pick-and-place: task error per grasp mode, from the TO-model check (``eval-model.json``) and from
    the MuJoCo evaluations of each mode (``eval-<slug>.json``, ``eval-holding-<slug>.json``) where present."""

    run: str
    disturbances: tuple[str, ...]


@dataclass(frozen=True)
class ImitationTable:
    """SPaCIL Tables 1 and 2: return and J of expert, demonstrations, GAIL and SPaCIL per environment.

    Attributes:
        envs: ``(env label, expert run, demos run, gail run, spacil run)`` per environment.
        paper_return: ``{env label: (expert, gail, spacil)}`` strings from the paper (``""`` = not given).
        paper_j: the same for J.
    """

    envs: tuple[tuple[str, str, str, str, str], ...]
    paper_return: tuple[tuple[str, tuple[str, str, str]], ...] = ()
    paper_j: tuple[tuple[str, tuple[str, str, str]], ...] = ()


@dataclass(frozen=True)
class PerturbTable:
    """SPaCIL Table 4: return and J per parameter-noise level of each environment's SPaCIL run.

    Attributes:
        envs: ``(env label, run name)``.
        paper: ``{env label: {noise level: (return, J)}}`` strings from the paper.
        noise_scale: the ``perturb-check --noise-scale`` whose files the table reads: ``absolute`` (the
            paper's, ``eval-perturb.json``) or ``relative`` (``eval-perturb-relative.json``; no paper column).
        j_states: ``own`` (each level's J on its own trajectories, the paper's) or ``clean`` (the files of
            ``--j-states clean``: every level on the unperturbed policy's states). A ``clean`` table is over
            training seeds: per level the mean [95 % interval over seeds] of return and J, and J against J at
            noise 0 paired by seed (``evaluation.perturbation_over_seeds``), the test of "J rises".
    """

    envs: tuple[tuple[str, str], ...]
    paper: tuple[tuple[str, tuple[tuple[str, tuple[str, str]], ...]], ...] = ()
    noise_scale: str = "absolute"
    j_states: str = "own"


def level_label(kind: str, level: str) -> str:
    """The disturbance label of a curve's level, as ``evaluate --disturbance`` takes it: ``none`` at a level
    of 0 (ζ = 0 / Δ = 0 is the undisturbed evaluation), else ``<kind>:<level>`` (``sensor:0.05``)."""
    return "none" if float(level) == 0.0 else f"{kind}:{level}"


@dataclass(frozen=True)
class RobustnessCurves:
    """Task error against the disturbance level per run, with failures and a claim test (issue 13 item 4).

    Rendered as a table (per panel and level: the task-error mean with its 95 % bootstrap interval pooled
    over episodes × seeds, and the failed count), two PNGs (``robustness_task_error.png``,
    ``robustness_failures.png``: one panel per disturbance kind, one line per run), ``robustness.json``
    (the same numbers), the paired differences of ``claim_run`` against each of ``claim_against`` at every
    level, and the claim at ``claim_disturbance`` stated as holds / does not hold.

    Attributes:
        runs: run names (one line each, in legend order).
        panels: ``(kind, levels)`` per panel: ``kind`` is ``sensor``, ``transition`` or ``mass``; the levels are
            strings as the disturbance takes them (``"0"`` = undisturbed, ``"0.05"``, ``"-0.25"``).
        claim_run: the run the claim is about (``None``: no claim).
        claim_against: the runs whose mean task error it must be below (paired interval excluding 0).
        claim_disturbance: where the headline claim is tested (and where none of its roll-outs may fail).
    """

    runs: tuple[str, ...]
    panels: tuple[tuple[str, tuple[str, ...]], ...]
    claim_run: str | None = None
    claim_against: tuple[str, ...] = ()
    claim_disturbance: str = "sensor:0.05"

    @property
    def disturbances(self) -> tuple[str, ...]:
        """Every disturbance label of the panels, each once, in panel order."""
        seen: dict[str, None] = {}
        for kind, levels in self.panels:
            for level in levels:
                seen.setdefault(level_label(kind, level), None)
        return tuple(seen)


@dataclass(frozen=True)
class ZooTable:
    """Smoothness against performance, one row per method (issue 16 item 3, ``smoothness-zoo``).

    Per method: the task measure pooled over the seeds' episodes (mean with its 95 % bootstrap interval),
    and per seed the FFT smoothness (CAPS), the action total variation, J (SPaCIL Eq. 17) and the certified
    Lipschitz bound of ``policy.pt``, reported as their mean over seeds with a 95 % bootstrap interval over
    the seeds; plus a PNG ``figure`` of FFT smoothness against the task measure, one point per seed and method.

    Attributes:
        title: the table's heading.
        rows: ``(method label, run name)`` per row.
        source: ``robustness`` (the undisturbed ``eval-none.json`` of ``smoothpolicy evaluate``: task error in
            m, lower is better) or ``gym`` (``eval-final.json`` of ``train sb3-*``: return, higher is better).
        figure: file name of the plot in the report folder.
    """

    title: str
    rows: tuple[tuple[str, str], ...]
    source: Literal["robustness", "gym"]
    figure: str


Table = (
    TaskErrorTable
    | MedianErrorTable
    | CostTable
    | ModeTable
    | ImitationTable
    | PerturbTable
    | RobustnessCurves
    | ZooTable
)


@dataclass(frozen=True)
class Figure:
    """A PNG copied into the report folder and shown on its page.

    Attributes:
        caption: caption on the page.
        source: ``compare:<compare name>/<file>`` (from the seed's compare folder) or ``run:<run name>/<file>``;
            ``{seed}`` in the file name is the seed.
    """

    caption: str
    source: str


@dataclass(frozen=True)
class ExperimentSpec:
    """One experiment at one preset: everything it runs and what its report shows.

    Attributes:
        runs: training commands, in the order they run (a run's inputs come before it).
        evaluations: commands on finished runs.
        compares: ``smoothpolicy compare`` calls (one per seed each).
        tables: the report page's tables (ours beside the paper's numbers).
        figures: the report page's figures.
        default_seeds: seeds when ``--seeds`` is not given.
        notes: sentences for the report page (budget, what the paper gives, deviations).
    """

    runs: tuple[Run, ...]
    evaluations: tuple[Evaluation, ...] = ()
    compares: tuple[Compare, ...] = ()
    tables: tuple[Table, ...] = ()
    figures: tuple[Figure, ...] = ()
    default_seeds: tuple[int, ...] = (0,)
    notes: tuple[str, ...] = ()


@dataclass(frozen=True)
class Experiment:
    """A registry entry: a name, a one-line description, the paper artefact, and one spec per preset."""

    name: str
    description: str
    paper: str
    presets: tuple[tuple[str, ExperimentSpec], ...] = field(default=())

    def spec(self, preset: str) -> ExperimentSpec:
        return dict(self.presets)[preset]

    @property
    def preset_names(self) -> tuple[str, ...]:
        return tuple(name for name, _ in self.presets)


def run_by_name(spec: ExperimentSpec, name: str) -> Run:
    """The run of ``spec`` called ``name`` (a ``KeyError`` is a registry bug; tests catch it)."""
    for run in spec.runs:
        if run.name == name:
            return run
    raise KeyError(f"no run named {name!r} in the experiment")


def format_seconds(seconds: float) -> str:
    """``42 s``, ``3 min 07 s``, ``2 h 05 min``."""
    seconds = round(seconds)
    if seconds < 60:
        return f"{seconds} s"
    if seconds < 3600:
        return f"{seconds // 60} min {seconds % 60:02d} s"
    return f"{seconds // 3600} h {(seconds % 3600) // 60:02d} min"
