"""The experiments of ``smoothpolicy reproduce``: one :class:`Experiment` per paper table or figure.

Adding an experiment is a builder ``def _name(preset) -> ExperimentSpec`` from the helpers below and one
:func:`_register` line. Runs that two experiments share (the kuka3 runs of Table 1 are also Fig. 5's,
Fig. 13's and Table 2's 3-DOF column) are built by one helper with ``home=`` the experiment that holds
them, so they train once; ``tests/test_reproduce.py`` checks that every shared run has one command.

Paper numbers are copied from the papers' text (``shared/papers/000_…`` VERONICA, ``002_…`` SPaCIL).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable

from smoothpolicy import runs as run_files
from smoothpolicy.reproduce.calls import (
    CompareRuns,
    Demos,
    Evaluate,
    Expert,
    Fields,
    PerturbCheck,
    TrainImitation,
    TrainPPO,
    TrainSB3,
    TrainVeronica,
)
from smoothpolicy.reproduce.spec import (
    Compare,
    CostTable,
    Evaluation,
    Experiment,
    ExperimentSpec,
    Figure,
    ImitationTable,
    MedianErrorTable,
    ModeTable,
    PerturbTable,
    RobustnessCurves,
    Run,
    TaskErrorTable,
    ZooTable,
)
from smoothpolicy.smoothness.regularizers import PAPER_KINDS

PRESETS = ("quick", "paper")  # what --preset accepts (``tiny`` is a test-only preset of veronica-cartpole)
TABLE1_ROWS = ("none", "sensor:0.01", "transition:0.01", "mass:-0.25")  # VERONICA Table 1, ζ = 0.01
DISTURBANCES = (*TABLE1_ROWS, "sensor:0.05")  # + Fig. 3c (ζ = 0.05)
EPISODES = 100  # the papers' 100 test initializations / episodes (evaluation is fast)
CACHE = "@cache"  # stands for the shared TO-baseline cache folder (runs/reproduce/.to-baseline)
# issue 13 item 4 (veronica-robustness): task error against the level of each disturbance; a level of 0 is
# the undisturbed `none` evaluation (spec.level_label)
ROBUSTNESS_PANELS = (
    ("sensor", ("0", "0.01", "0.02", "0.05", "0.1")),
    ("transition", ("0", "0.01", "0.02", "0.05", "0.1")),
    ("mass", ("0", "-0.1", "-0.25", "-0.5")),
)


# ---------------------------------------------------------------------------------------- helpers
def veronica_run(
    task: str,
    reg: str,
    preset: str,
    *,
    name: str | None = None,
    label: str | None = None,
    home: str | None = None,
    fields: Fields = (),
    quick_s: float = 360.0,
) -> Run:
    """``smoothpolicy train veronica --task TASK --reg REG --preset PRESET [fields]``."""
    short = task.replace("-reach", "").replace("-swingup", "")
    return Run(
        name=name or f"{short}-{reg}",
        call=TrainVeronica(task=task, reg=reg, preset=preset, fields=fields),
        label=label or {"none": "none", "gaussian": "Gaussian", "ar": "AR", "sar": "SAR"}[reg],
        done_file=run_files.eval_file_name(
            "model"
        ),  # written after the last ADMM iteration (policy.pt is saved every one)
        backend=True,
        home=home,
        quick_s=quick_s,
    )


def _kuka3(reg: str, preset: str) -> Run:
    """A kuka3-reach run of Table 1 (held in veronica-table1's folder, shared with the other experiments)."""
    quick = {"none": 270, "gaussian": 270, "ar": 640, "sar": 300}[reg]  # docs/BENCHMARKS.md
    return veronica_run("kuka3-reach", reg, preset, home="veronica-table1", quick_s=quick)


def robustness_eval(run: str, *, episodes: int = EPISODES, modes: tuple[str, ...] = ("free",)) -> Evaluation:
    """``smoothpolicy evaluate RUN`` under every disturbance of Table 1 and Fig. 3 (paired seed 0)."""
    return disturbance_eval(run, DISTURBANCES, episodes=episodes, modes=modes, quick_s=40.0 * len(modes))


def disturbance_eval(
    run: str,
    disturbances: tuple[str, ...],
    *,
    episodes: int = EPISODES,
    modes: tuple[str, ...] = ("free",),
    quick_s: float | None = None,
) -> Evaluation:
    """``smoothpolicy evaluate RUN --disturbance D1,D2,...`` (paired seed 0, the shared TO-baseline cache).

    The same ``disturbances`` give the same command, so the step is shared by every experiment that names
    it (its record lives beside the run). ``quick_s`` defaults to 8 s per disturbance and mode.
    """
    from smoothpolicy.reporting import eval_file_name

    outputs = tuple(eval_file_name(d, mode) for mode in modes for d in disturbances)
    return Evaluation(
        run=run,
        call=Evaluate(episodes=episodes, disturbances=disturbances, seed=0, cache=CACHE),
        outputs=outputs,
        quick_s=8.0 * len(disturbances) * len(modes) if quick_s is None else quick_s,
    )


def robustness_compare(
    runs: tuple[str, ...], title: str, *, episodes: int = EPISODES, name: str = ""
) -> Compare:
    """``smoothpolicy compare RUNS --also sensor:0.05`` (evaluations are reused; Table 1 + Fig. 3 layout)."""
    return Compare(
        name=name,
        runs=runs,
        call=CompareRuns(episodes=episodes, seed=0, cache=CACHE, also=("sensor:0.05",), title=title),
    )


def pickplace_modes() -> tuple[str, ...]:
    """HOOK (pick-and-place per-mode evaluation): the grasp modes ``smoothpolicy evaluate`` writes files for.

    With ``smoothpolicy.evaluation.MODES`` (``evaluate`` evaluates both modes of a task with an object and
    writes ``eval-holding-<slug>.json`` beside ``eval-<slug>.json``) both modes are expected; without it
    only the free mode is (the holding mode is then reported from ``eval-model.json`` alone).
    """
    try:
        from smoothpolicy.evaluation import MODES
    except ImportError:  # pragma: no cover - depends on the evaluation layer's version
        return ("free",)
    return tuple(MODES)


def _figs(*pairs: tuple[str, str]) -> tuple[Figure, ...]:
    return tuple(Figure(caption, source) for caption, source in pairs)


_COST_FIGS = (
    ("Cost percentiles, uncapped, log axis (our reading of Fig. 3)", "compare:/cost_percentiles_log.png"),
    (
        "Cost percentiles capped at 2 × max TO-baseline cost, as the paper draws them",
        "compare:/cost_percentiles.png",
    ),
)


# ------------------------------------------------------------------------------------ paper numbers
_V_TABLE1 = {  # VERONICA Table 1 (kuka3-reach, ζ = 0.01, m): mean ± std over 100 initializations
    "Gaussian": ("1.62e-1 ± 5.05e-2", "1.75e-1 ± 7.85e-2", "1.73e-1 ± 7.59e-2", "2.14e-1 ± 8.26e-2"),
    "VERONICA-AR": ("6.26e-2 ± 3.96e-2", "7.11e-2 ± 7.57e-2", "8.66e-2 ± 1.03e-1", "5.24e-2 ± 3.27e-2"),
    "VERONICA-SAR": ("6.39e-2 ± 2.70e-2", "6.61e-2 ± 2.42e-2", "7.75e-2 ± 3.99e-2", "1.23e-1 ± 2.16e-2"),
}
V_TABLE1_PAPER = tuple(
    (f"paper {col}", tuple(zip(TABLE1_ROWS, vals, strict=True))) for col, vals in _V_TABLE1.items()
)
V_TABLE2_PAPER = ("6.39e-2", "1.23e-1", "1.32e-1")  # VERONICA Table 2: SAR median task error, M = 3, 5, 7

# SPaCIL Tables 1 and 2 (Gym v2, 5 seeds). The text of the paper we have lost most GAIL/SPaCIL cells of
# Tables 1/2; where Table 4's noise-0 column gives SPaCIL's model we use it and say so.
SPACIL_RETURN = {  # env: (expert, GAIL, SPaCIL)
    "Reacher": ("-4.18 ± 1.79", "", "-4.18 ± 1.79 (Table 4)"),
    "Hopper": ("3562.04 ± 26.61", "", "3662.71 ± 39.27 (Table 4)"),
    "Walker2d": ("4224.34 ± 18.79", "", "4397.58 ± 6.92 (Table 4)"),
    "HalfCheetah": ("4022.09 ± 79.72", "4064.12 ± 120.30", "4141.10 ± 93.84"),
    "Ant": ("4872.84 ± 568.69", "4587.81 ± 117.84", "4788.73 ± 75.18"),
}
SPACIL_J = {
    "Reacher": ("1.77e-05 ± 3.34e-06", "5.86e-5 ± 9.79e-5", "2.69e-5 ± 2.02e-5"),
    "Hopper": ("12.34 ± 0.089", "", "7.77 ± 0.067 (Table 4)"),
    "Walker2d": ("56.61 ± 0.031", "117.31 ± 6.65", "35.61 ± 0.47"),
    "HalfCheetah": ("23.88 ± 11.70", "", "17.73 ± 0.11 (Table 4)"),
    "Ant": ("6.4 ± 3.81e-3", "1.543 ± 0.62", "0.93 ± 0.09"),
}
# SPaCIL Table 4 (return G, J) per parameter-noise std. The text's header reads "0 0.1 0.09 0.05 0.01 0.001"
# (a second copy reads "0.00" for the third column); we use 0.09 and run that level too.
PERTURB_LEVELS = ("0.001", "0.01", "0.05", "0.09", "0.1")
# issue 17 item 6: the same check with each tensor's noise std = level × its RMS (`--noise-scale relative`),
# up to noise as large as the weights themselves; fixed before any result was looked at.
RELATIVE_PERTURB_LEVELS = ("0.01", "0.05", "0.1", "0.3", "1")
_T4_LEVELS = ("0", "0.1", "0.09", "0.05", "0.01", "0.001")
_T4 = {
    "Reacher": (
        ("-4.18±1.79", "-163.44±43.95", "-47.07±11.08", "-30.12±10.25", "-11.67±2.18", "-12.35±2.14"),
        ("2.69e-5±2.02e-5", "14.42±2.06", "1.02±0.12", "0.29±0.05", "8.67e-4±1.79e-4", "3.72e-4±7.85e-5"),
    ),
    "Hopper": (
        ("3662.71±39.27", "79.73±73.48", "4.69±0.033", "383.59±313.75", "2644.44±1207.97", "3667.35±9.72"),
        ("7.77±0.067", "18.24±3.01", "18.34±0.0162", "5.43±0.13", "6.732±0.27", "7.86±0.19"),
    ),
    "Walker2d": (
        ("4397.58±6.92", "3.21±2.81", "61.92±53.04", "245.21±119.8", "4199.56±17.19", "4329.44±10.69"),
        ("35.61±0.067", "85.91±1.06", "125.97±6.06", "37.56±1.60", "39.37±1.1", "38.53±0.12"),
    ),
    "HalfCheetah": (
        (
            "4141.10±93.84",
            "-743.56±60.59",
            "-729.94±242.07",
            "128.97±141.52",
            "3642.23±75.71",
            "4061.67±75.59",
        ),
        ("17.73±0.11", "61.63±6.72", "88.67±33.76", "4.47±2.03", "17.72±0.19", "18.51±0.21"),
    ),
    "Ant": (
        (
            "4788.73±75.18",
            "-4880.08±1719.81",
            "-1454.50±961.96",
            "1685.58±482.09",
            "4561.18±617.04",
            "4628.54±893.13",
        ),
        ("0.93±0.09", "186.91±74.77", "43.58±27.72", "1.64±2.27", "0.91±0.07", "0.97±0.04"),
    ),
}
SPACIL_TABLE4 = tuple(
    (env, tuple((lvl, (g, j)) for lvl, g, j in zip(_T4_LEVELS, gs, js, strict=True)))
    for env, (gs, js) in _T4.items()
)
SPACIL_ENVS = ("Reacher", "Hopper", "Walker2d", "HalfCheetah", "Ant")
SPACIL_QUICK_ENVS = ("Reacher", "Hopper")  # the quick preset covers these two (minutes each on 2 cores)


# --------------------------------------------------------------------------------------- experiments
def _veronica_table1(preset: str) -> ExperimentSpec:
    regs = PAPER_KINDS
    runs = tuple(_kuka3(r, preset) for r in regs)
    names = tuple(r.name for r in runs)
    return ExperimentSpec(
        runs=runs,
        evaluations=tuple(robustness_eval(n) for n in names),
        compares=(robustness_compare(names, "VERONICA Table 1 / Fig. 3: kuka3-reach, four regularizers"),),
        tables=(TaskErrorTable(names, DISTURBANCES, paper=V_TABLE1_PAPER), CostTable(names)),
        figures=_figs(
            *_COST_FIGS,
            (
                "Torques of episode 0 against time and joint angle, TO dashed (Fig. 2b-c)",
                "compare:/torque_profiles.png",
            ),
            ("Q_BC against ADMM iteration (Fig. 12b)", "compare:/q_bc.png"),
        ),
        notes=(
            "The paper trains N = 5000 trajectories, 300 epochs, up to 15 ADMM iterations (Appendix D) and "
            "evaluates in PyBullet; we simulate in MuJoCo from the same URDF." + _quick_note(preset),
        ),
    )


def _quick_note(preset: str) -> str:
    return (
        " This is the `quick` preset (kuka3: N = 500, 8 epochs × 4 ADMM iterations with on-policy "
        "relabelling; docs/VERONICA.md, Presets): far below the paper's budget (N = 5000, 300 epochs × 15), so "
        "the paper's numbers are a target, not a like-for-like comparison."
        if preset == "quick"
        else ""
    )


def _veronica_table2(preset: str) -> ExperimentSpec:
    k3 = _kuka3("sar", preset)
    k5 = veronica_run("kuka5-reach", "sar", preset, quick_s=480)
    k7 = veronica_run("kuka7-reach", "sar", preset, quick_s=600)
    k7g = veronica_run("kuka7-reach", "gaussian", preset, quick_s=560)
    return ExperimentSpec(
        runs=(k3, k5, k7, k7g),
        evaluations=tuple(robustness_eval(r.name) for r in (k3, k5, k7, k7g)),
        compares=(robustness_compare((k7g.name, k7.name), "VERONICA Fig. 6: kuka7-reach, Gaussian vs SAR"),),
        tables=(
            MedianErrorTable((k3.name, k5.name, k7.name), ("M = 3", "M = 5", "M = 7"), paper=V_TABLE2_PAPER),
            TaskErrorTable((k7g.name, k7.name), DISTURBANCES),
        ),
        figures=_figs(
            ("7-DOF cost percentiles, uncapped, log axis (Fig. 6)", "compare:/cost_percentiles_log.png"),
            (
                "7-DOF cost percentiles, capped (Fig. 6 caps at 3 × max baseline cost; ours at 2 ×)",
                "compare:/cost_percentiles.png",
            ),
        ),
        notes=(
            "The 3-DOF column is veronica-table1's SAR run (trained once, shared). Fig. 6 compares Gaussian "
            "and SAR on 7 DOF, so a 7-DOF Gaussian run is included." + _quick_note(preset),
        ),
    )


def _veronica_eps(preset: str) -> ExperimentSpec:
    none, sar = _kuka3("none", preset), _kuka3("sar", preset)
    none = dataclasses.replace(none, label="ε = 0 (reg none)")
    sar = dataclasses.replace(sar, label="ε = 0.005 (SAR)")
    more = tuple(
        veronica_run(
            "kuka3-reach",
            "sar",
            preset,
            name=f"kuka3-sar-eps{e}",
            label=f"ε = {e}",
            fields=(("eps", float(e)),),
            quick_s=300,
        )
        for e in ("0.01", "0.025", "0.05")
    )
    runs = (none, sar, *more)
    names = tuple(r.name for r in runs)
    return ExperimentSpec(
        runs=runs,
        evaluations=tuple(robustness_eval(n) for n in names),
        compares=(robustness_compare(names, "VERONICA Fig. 13: kuka3-reach SAR, perturbation bound ε"),),
        tables=(TaskErrorTable(names, DISTURBANCES), CostTable(names)),
        figures=_figs(*_COST_FIGS),
        notes=(
            "ε = 0 is the unregularized run (a zero-radius ball makes SAR's term vanish; the configuration "
            "refuses eps = 0), and ε = 0.005 is the preset's SAR run; both are veronica-table1's. The paper "
            "shows Fig. 13 only (no table): ε ∈ {0.005, 0.01} track the TO baseline best."
            + _quick_note(preset),
        ),
    )


def _veronica_ppo(preset: str) -> ExperimentSpec:
    ar, sar = _kuka3("ar", preset), _kuka3("sar", preset)
    # resumable: checkpoint.pt at every rollout boundary. A Ctrl-C also writes policy.pt, so what makes the step
    # done is its record (written only after the command exits 0), with policy.pt checked beside it.
    ppo = Run(name="kuka3-ppo", call=TrainPPO(match_samples="@kuka3-sar"), label="PPO", quick_s=180)
    names = (ar.name, sar.name, ppo.name)
    return ExperimentSpec(
        runs=(ar, sar, ppo),
        evaluations=(robustness_eval(ppo.name), robustness_eval(ar.name), robustness_eval(sar.name)),
        compares=(robustness_compare(names, "VERONICA Fig. 5: PPO at VERONICA-SAR's sample count"),),
        tables=(TaskErrorTable(names, DISTURBANCES), CostTable(names)),
        figures=_figs(
            (
                "PPO learning curve with each VERONICA run's 95th-percentile cost (Fig. 5)",
                "compare:/ppo_learning_curve.png",
            ),
            *_COST_FIGS,
        ),
        notes=(
            "PPO gets `num_trajectories × T × ADMM iterations run` of the SAR run in environment steps "
            "(docs/EVALUATION.md). The paper's Fig. 5 baseline is VERONICA-AR's 95th-percentile cost; both AR "
            "and SAR are drawn. An interrupted PPO step continues from its last rollout boundary (--resume).",
        ),
    )


def _veronica_cartpole(preset: str) -> ExperimentSpec:
    fields: Fields = ()
    episodes = EPISODES
    if preset == "tiny":  # test-only: seconds, not a result
        fields = (
            ("num_trajectories", 4),
            ("epochs", 2),
            ("admm_iterations", 1),
            ("eval_episodes", 2),
            ("workers", 0),
        )
        episodes = 3
    train_preset = "quick" if preset == "tiny" else preset
    regs = ("sar",) if preset == "tiny" else ("gaussian", "sar")  # tiny: one run, for the test's speed
    runs = tuple(
        veronica_run("cartpole-swingup", reg, train_preset, fields=fields, quick_s=70) for reg in regs
    )
    names = tuple(r.name for r in runs)
    return ExperimentSpec(
        runs=runs,
        evaluations=tuple(robustness_eval(n, episodes=episodes) for n in names),
        compares=(
            robustness_compare(
                names, "VERONICA Fig. 2a: cart-pole swing-up, Gaussian vs SAR", episodes=episodes
            ),
        ),
        tables=(TaskErrorTable(names, DISTURBANCES), CostTable(names)),
        figures=_figs(
            (
                "Force on the cart of episode 0 against time and cart position, TO dashed (Fig. 2a)",
                "compare:/torque_profiles.png",
            ),
            ("Q_BC against ADMM iteration (Fig. 12a)", "compare:/q_bc.png"),
            ("Cost percentiles, uncapped, log axis", "compare:/cost_percentiles_log.png"),
        ),
        notes=(
            "The paper shows the cart-pole only as force profiles (Fig. 2a) and Q_BC (Fig. 12a); it gives no "
            "numbers to compare. Task error here is the pole-tip distance to upright (m).",
        ),
    )


def _veronica_pickplace(preset: str) -> ExperimentSpec:
    run = veronica_run("kuka3-pickplace", "sar", preset, quick_s=420)
    modes = pickplace_modes()
    return ExperimentSpec(
        runs=(run,),
        evaluations=(robustness_eval(run.name, modes=modes),),
        # compare writes report.md (task error per mode) plus free/ and holding/ reports and the torques
        compares=(robustness_compare((run.name,), "VERONICA Fig. 7: kuka3 pick-and-place, one SAR policy"),),
        tables=(ModeTable(run.name, DISTURBANCES),),
        figures=_figs(
            (
                "Torques of one policy from the same start in MuJoCo, free and holding the 5 kg object (Fig. 7)",
                f"compare:/grasp_torques_{run.name}-seed{{seed}}.png",
            ),
            (
                "The same on the TO model (from training's eval-model.json)",
                f"run:{run.name}/fig-grasp-torques.png",
            ),
        ),
        notes=(
            "The paper gives no pick-and-place numbers, only Fig. 7. `smoothpolicy evaluate` evaluates both grasp "
            "modes of the task from the same initial states and goals (registry.pickplace_modes is the hook); "
            "the TO-model check of training (eval-model.json) has both too." + _quick_note(preset),
        ),
    )


def _veronica_hopper(preset: str) -> ExperimentSpec:
    sar = veronica_run("hopper-hop", "sar", preset, name="hopper-sar", quick_s=300)
    none = veronica_run("hopper-hop", "none", preset, name="hopper-none", quick_s=300)
    names = (none.name, sar.name)
    return ExperimentSpec(
        runs=(none, sar),
        evaluations=tuple(robustness_eval(n) for n in names),
        compares=(
            robustness_compare(names, "VERONICA Fig. 8: hopper-hop, open-loop TO baseline vs VERONICA-SAR"),
        ),
        tables=(
            CostTable(names, baseline_task="hopper-hop", percentiles=(5, 25, 50, 75, 95)),
            TaskErrorTable(names, DISTURBANCES),
        ),
        figures=_figs(*_COST_FIGS),
        notes=(
            "Fig. 8 compares the cost percentiles of the TO baseline's open-loop replay in the simulator with "
            "VERONICA-SAR's over 100 initializations; the paper gives no numbers. Our TO (Crocoddyl contact "
            "dynamics over a fixed stance-flight-stance schedule) and MuJoCo's soft contacts differ, which is "
            "the mismatch the paper describes (docs/TRAJOPT.md). The unregularized run is ours, for reference."
            + _quick_note(preset),
        ),
    )


def _veronica_robustness(preset: str) -> ExperimentSpec:
    runs = tuple(_kuka3(r, preset) for r in PAPER_KINDS)  # veronica-table1's runs: trained once, shared
    names = tuple(r.name for r in runs)
    curves = RobustnessCurves(
        names,
        ROBUSTNESS_PANELS,
        claim_run="kuka3-sar",
        claim_against=("kuka3-none", "kuka3-gaussian"),
        claim_disturbance="sensor:0.05",
    )
    extra = tuple(d for d in curves.disturbances if d not in DISTURBANCES)
    return ExperimentSpec(
        runs=runs,
        # Table 1's evaluation (the same command, so the same step: done once for both experiments), then
        # the levels Table 1 does not have
        evaluations=tuple(robustness_eval(n) for n in names)
        + tuple(disturbance_eval(n, extra) for n in names),
        tables=(curves,),
        default_seeds=(0, 1, 2, 3, 4),
        notes=(
            "The four runs are veronica-table1's (`train veronica --task kuka3-reach --reg KIND --preset "
            f"{preset}`, held in its folder and trained once for both experiments), and so is their evaluation "
            "under Table 1's disturbances; this experiment adds the other levels. Every run is evaluated on the "
            "same 100 starts and noise (evaluation seed 0), so runs of one training seed pair episode by "
            "episode; intervals and paired differences pool the episodes of all training seeds."
            + _quick_note(preset),
        ),
    )


def _imitation_runs(
    env: str, preset: str, home: str, expert_preset: str | None = None, iterations: int | None = None
) -> tuple[Run, Run, Run, Run]:
    """expert → demos → GAIL and SPaCIL for one Gymnasium environment (held in ``home``'s folder); the expert
    at ``expert_preset`` (default: ``preset``), GAIL and SPaCIL at ``iterations`` (default: the preset's)."""
    low = env.lower()
    gym_id = f"{env}-v5"
    q = {
        "Reacher": (300, 900, 960),
        "Hopper": (660, 840, 840),
        "HalfCheetah": (870, 1150, 1150),
        "Walker2d": (1260, 600, 660),
    }.get(env, (1800, 900, 900))
    # HalfCheetah: its expert and spacil-halfcheetah's 200 iterations, two runs at a time (session 14); Walker2d:
    # spacil-walker2d's quick row, two at a time (session 22)
    expert = Run(
        name=f"{low}-expert",
        call=Expert(env=gym_id, preset=expert_preset or preset),
        label="Expert",
        seeded=False,
        home=home,
        quick_s=q[0],
    )
    demos = Run(
        name=f"{low}-demos.npz",
        call=Demos(expert=f"@{low}-expert"),
        label="Demonstrations",
        seeded=False,
        output="file",
        resumable=False,
        home=home,
        quick_s=15,
    )
    il = tuple(
        Run(
            name=f"{low}-{algo}",
            label=algo.upper() if algo == "gail" else "SPaCIL",
            home=home,
            quick_s=q[i],
            call=TrainImitation(
                algorithm=algo, env=gym_id, demos=f"@{low}-demos.npz", preset=preset, iterations=iterations
            ),
            done_file=run_files.eval_file_name("final"),
        )
        for i, algo in ((1, "gail"), (2, "spacil"))
    )
    return expert, demos, il[0], il[1]


def _spacil_table1(preset: str) -> ExperimentSpec:
    return _imitation_table(
        preset,
        SPACIL_QUICK_ENVS if preset == "quick" else SPACIL_ENVS,
        (
            "The quick preset covers Reacher and Hopper only (Walker2d, HalfCheetah, Ant need far more "
            "samples than a 2-core machine gives in an hour); TRPO quick settings: batch 5000, experts 200 "
            "iterations (Reacher 100), GAIL/SPaCIL 200 iterations (Reacher's is the paper's; Hopper's was chosen on "
            "val, docs/TUNING.md); Reacher's generator starts from a behaviour-cloning warm start with σ = 0.135 "
            "(chosen on val, docs/TUNING.md)."
            if preset == "quick"
            else "The paper preset: batch 50000 (Reacher 5000), 500 iterations (Reacher 200), 5 seeds."
        ),
    )


def _spacil_ant(preset: str) -> ExperimentSpec:
    return _imitation_table(
        preset,
        ("Ant",),
        "Ant-v5 at the quick budget (issue 17 item 3: one quick run of each): the expert is the `expert` "
        "default, TRPO with rl-baselines3-zoo's row (`--preset zoo`, 489 iterations × 2048 steps; the quick "
        "expert's evaluation return fell from 960 after 5 iterations to 22-80 from iteration 50 on, so its "
        "best policy was the initial one), Table 3's 15 demonstration episodes, GAIL and SPaCIL at the quick "
        "preset (100 iterations × 5000 steps) with Table 3's Ant weights (λ1 = λ2 = 0.001; not tuned). A "
        "budget far below the paper's 25M steps per run. The quick spacil-table1 page leaves Ant out; "
        "`spacil-table1 --preset paper` trains Ant at the paper's budget.",
        home="spacil-ant",
        expert_preset="zoo",
    )


# HalfCheetah's GAIL/SPaCIL iterations in spacil-halfcheetah (1M steps at the quick batch of 5000): the budget
# issue 17 item 3 measured for a normalized score of 0.8 on one seed (docs/RESULTS.md). Since 2026-12-25 it is
# also the quick row's (gail.QUICK_ITERATIONS); the commands keep `--iterations 200` so that the runs made
# before keep their identity.
HALFCHEETAH_ITERATIONS = 200


def _spacil_halfcheetah(preset: str) -> ExperimentSpec:
    return _imitation_table(
        preset,
        ("HalfCheetah",),
        "HalfCheetah-v5 at 1M imitation steps (issue 17 items 3 and 4): the quick expert (200 iterations × 5000 "
        "steps), Table 3's 6 demonstration episodes, GAIL and SPaCIL at the quick preset with "
        f"{HALFCHEETAH_ITERATIONS} iterations × 5000 steps (the budget one seed needed for a normalized score of "
        "0.8, docs/RESULTS.md; the quick row's since 2026-12-25, 100 before) and the quick HalfCheetah weights (λ1 = 500, "
        "λ2 = 1, chosen on the unreported val seeds 10 and 11, docs/TUNING.md; Table 3's 0.01, 0.001 before "
        "2026-12-25, then briefly 300, 1). A budget far below the paper's 25M steps per run; "
        "`spacil-table1 --preset paper` trains HalfCheetah at the paper's budget.",
        home="spacil-halfcheetah",
        iterations=HALFCHEETAH_ITERATIONS,
    )


def _spacil_walker2d(preset: str) -> ExperimentSpec:
    return _imitation_table(
        preset,
        ("Walker2d",),
        "Walker2d-v5 at the quick budget (issue 17 item 4: SPaCIL against GAIL over ≥ 5 seeds on each task): "
        "the quick expert (200 iterations × 5000 steps), Table 3's 10 demonstration episodes, GAIL and SPaCIL "
        "at the quick row (100 iterations × 5000 steps, 500k) with the quick Walker2d weights (λ1 = 3000, "
        "λ2 = 1, chosen on the unreported val seeds 10 and 11, docs/TUNING.md; Table 3's 0.001, 0.001 before "
        "2026-12-25). One seed needed about 2M steps for a normalized score of 0.8 (docs/RESULTS.md), "
        "more than five seeds of both methods fit here, so this budget compares policies that have not "
        "learned to walk; `spacil-table1 --preset paper` trains Walker2d at the paper's budget.",
        home="spacil-walker2d",
    )


def _imitation_table(
    preset: str,
    envs: tuple[str, ...],
    budget_note: str,
    home: str = "spacil-table1",
    expert_preset: str | None = None,
    iterations: int | None = None,
) -> ExperimentSpec:
    """spacil-table1's page for ``envs`` (runs in ``home``'s folder): per env expert (at ``expert_preset``,
    default ``preset``) → demos → GAIL and SPaCIL (at ``iterations``, default the preset's), and the expert's
    return/J check."""
    runs, rows, evals = [], [], []
    for env in envs:
        expert, demos, gail, spacil = _imitation_runs(env, preset, home, expert_preset, iterations)
        runs += [expert, demos, gail, spacil]
        rows.append((env, expert.name, demos.name, gail.name, spacil.name))
        evals.append(
            Evaluation(
                run=expert.name,
                call=PerturbCheck(noise=("0",), episodes=100, j_trajectories=150),
                outputs=(run_files.eval_file_name("perturb"),),
                quick_s=60,
            )
        )
    return ExperimentSpec(
        runs=tuple(runs),
        evaluations=tuple(evals),
        tables=(
            ImitationTable(
                tuple(rows),
                paper_return=tuple((e, SPACIL_RETURN[e]) for e in envs),
                paper_j=tuple((e, SPACIL_J[e]) for e in envs),
            ),
        ),
        default_seeds=(0,) if preset == "quick" else (0, 1, 2, 3, 4),
        notes=(
            budget_note,
            "Return: mean action, 100 episodes of the best model; J (Eq. 17) over 150 stochastic trajectories, "
            "in the policy's normalized input space (docs/SPACIL.md), so not comparable to the paper's scale. "
            "Expert: `perturb-check EXPERT --noise 0` (the same return/J evaluation). Gymnasium v5 tasks; the "
            "paper's are Gym v2. Ours: one seed, ± over episodes; several seeds, mean [95 % bootstrap interval "
            "over seeds] and the paired SPaCIL-vs-GAIL block; the paper's ± is over 5 seeds.",
        ),
    )


def _spacil_perturb(preset: str) -> ExperimentSpec:
    envs = SPACIL_QUICK_ENVS if preset == "quick" else SPACIL_ENVS
    episodes, traj = (20, 20) if preset == "quick" else (100, 150)
    runs, evals, relative, clean, rows = [], [], [], [], []
    for env in envs:
        expert, demos, _, spacil = _imitation_runs(env, preset, "spacil-table1")
        runs += [expert, demos, spacil]
        rows.append((env, spacil.name))
        evals.append(
            Evaluation(
                run=spacil.name,
                call=PerturbCheck(noise=PERTURB_LEVELS, episodes=episodes, j_trajectories=traj),
                outputs=(run_files.eval_file_name("perturb"),),
                quick_s=240,
            )
        )
        relative.append(
            Evaluation(
                run=spacil.name,
                call=PerturbCheck(
                    noise=RELATIVE_PERTURB_LEVELS,
                    episodes=episodes,
                    j_trajectories=traj,
                    noise_scale="relative",
                ),
                outputs=(run_files.eval_file_name("perturb-relative"),),
                quick_s=240,
            )
        )
        for scale, levels in (("absolute", PERTURB_LEVELS), ("relative", RELATIVE_PERTURB_LEVELS)):
            clean.append(
                Evaluation(
                    run=spacil.name,
                    call=PerturbCheck(
                        noise=levels,  # perturb-check always adds noise 0 first
                        episodes=episodes,
                        j_trajectories=traj,
                        noise_scale=None if scale == "absolute" else scale,
                        j_states="clean",
                    ),
                    # evaluation.gym.perturb_file_name(noise_scale=scale, j_states="clean")
                    outputs=(
                        run_files.eval_file_name(
                            "perturb-clean" if scale == "absolute" else "perturb-relative-clean"
                        ),
                    ),
                    quick_s=240,
                )
            )
    return ExperimentSpec(
        runs=tuple(runs),
        # the relative and clean steps after the paper's, which are as before
        evaluations=(*evals, *relative, *clean),
        tables=(
            PerturbTable(tuple(rows), paper=tuple(p for p in SPACIL_TABLE4 if p[0] in envs)),
            PerturbTable(tuple(rows), noise_scale="relative"),
            PerturbTable(tuple(rows), j_states="clean"),
            PerturbTable(tuple(rows), noise_scale="relative", j_states="clean"),
        ),
        default_seeds=(0,),
        notes=(
            "The SPaCIL runs are spacil-table1's (trained once, shared). N(0, std²) noise on every weight of "
            f"the mean network; {episodes} episodes and {traj} J trajectories per level.",
            "Second table (not in the paper): `perturb-check --noise-scale relative`, noise of std level × RMS "
            "on each weight/bias tensor of the mean network (an all-zero tensor unperturbed), so every layer "
            "gets the same noise-to-weight ratio and a wide layer is not driven into tanh saturation by the "
            "std that barely moves a narrow one (docs/RESULTS.md, perturb-check).",
            "Third and fourth tables (issue 17 item 6): both scales again from noise 0, with every level's J "
            "scored on the same states (`--j-states clean`: the unperturbed policy's J trajectories), over the "
            "training seeds with 95 % intervals; 'J rises' only where the paired ratio to noise 0 lies above 1.",
        ),
    )


# issue 16 item 3: the peers' smoothness methods side by side. The coefficients are untuned starting points
# (the preset's α for BC/VERONICA; below for SB3); a tuning pass on the val split comes before any claim.
ZOO_KUKA3: tuple[
    tuple[str, str, Fields], ...
] = (  # (label, reg, further VeronicaConfig fields); none/gaussian/ar/sar
    # are veronica-table1's runs (shared)
    ("none", "none", ()),
    ("Gaussian", "gaussian", ()),
    ("CAPS spatial", "caps-spatial", ()),
    ("CAPS temporal", "caps-temporal", ()),
    ("LCP", "lcp", ()),
    ("spectral norm", "none", (("spectral_norm", True),)),
    ("AR (SR²L)", "ar", ()),
    ("SAR", "sar", ()),
)
ZOO_SB3: tuple[tuple[str, str, Fields], ...] = (  # (label, name, SB3Config fields) of `train sb3-ppo|sb3-sac`
    ("none", "none", ()),
    ("CAPS", "caps", (("reg", "caps-spatial"), ("coef", 0.5), ("temporal_coef", 0.5))),
    ("LCP", "lcp", (("reg", "lcp"), ("coef", 0.1))),
    ("AR (SR²L)", "ar", (("reg", "ar"), ("coef", 1), ("eps", 0.05))),  # coef 1: written `--coef 1`
    ("SAR", "sar", (("reg", "sar"), ("coef", 1), ("eps", 0.05))),
    ("spectral norm", "sn", (("spectral_norm", True),)),
)
ZOO_SB3_STEPS = {"quick": {"ppo": 100_000, "sac": 15_000}, "paper": {"ppo": 500_000, "sac": 50_000}}


def zoo_ppo_fields() -> Fields:
    """The fields in which rl-baselines3-zoo's PPO row for Pendulum-v1 (``sb3.run.SB3_ZOO``) differs from SB3's
    defaults, but for the steps: the zoo's PPO uses them (SB3's defaults do not learn the swing-up in 100k
    steps: docs/ZOO.md), so every PPO run is that row plus its smoothness options."""
    from smoothpolicy.sb3.run import SB3_ZOO, SB3Config

    row, default = SB3_ZOO[("sb3-ppo", "Pendulum-v1")].to_json(), SB3Config().to_json()
    return tuple((k, v) for k, v in row.items() if v != default[k] and k not in ("steps", "algorithm"))


def _smoothness_zoo(preset: str) -> ExperimentSpec:
    kuka = []
    for label, reg, extra in ZOO_KUKA3:
        if not extra and reg in PAPER_KINDS:
            kuka.append(dataclasses.replace(_kuka3(reg, preset), label=label))
        else:
            name = "kuka3-spectral-norm" if extra else None
            kuka.append(
                veronica_run("kuka3-reach", reg, preset, name=name, label=label, fields=extra, quick_s=300)
            )
    sb3 = []
    for algo in ("ppo", "sac"):
        steps = ZOO_SB3_STEPS[preset][algo]
        for label, short, options in ZOO_SB3:
            zoo = zoo_ppo_fields() if algo == "ppo" else ()
            fields = (("env", "Pendulum-v1"), ("steps", steps), *zoo, ("eval_episodes", 20), *options)
            sb3.append(Run(
                name=f"pendulum-{algo}-{short}",
                call=TrainSB3(algorithm=f"sb3-{algo}", fields=fields),
                label=label, done_file=run_files.eval_file_name("final"), resumable=True,
                quick_s=180 if algo == "ppo" else 420,  # measured: 142 s and 286–494 s (2 jobs on 2 cores)
            ))  # fmt: skip
    pairs = lambda runs: tuple((r.label, r.name) for r in runs)  # noqa: E731
    return ExperimentSpec(
        runs=(*kuka, *sb3),
        evaluations=tuple(robustness_eval(r.name) for r in kuka),
        tables=(
            ZooTable(
                "kuka3-reach, VERONICA quick: the smoothness methods",
                pairs(kuka),
                "robustness",
                "zoo_kuka3.png",
            ),
            ZooTable(
                "Pendulum-v1, SB3 PPO + smoothness term",
                pairs(sb3[: len(ZOO_SB3)]),
                "gym",
                "zoo_pendulum_ppo.png",
            ),
            ZooTable(
                "Pendulum-v1, SB3 SAC + smoothness term",
                pairs(sb3[len(ZOO_SB3) :]),
                "gym",
                "zoo_pendulum_sac.png",
            ),
        ),
        default_seeds=(0, 1, 2),
        notes=(
            "Coefficients are untuned starting points (VERONICA's preset α for every regularizer; SB3: CAPS "
            "α = β = 0.5, LCP α = 0.1, AR/SAR α = 1 with ε = 0.05 in raw observation units); the kuka3 none, "
            "Gaussian, AR and SAR runs are veronica-table1's. Spectral norm is the network option with no "
            "penalty. PPO runs use rl-baselines3-zoo's Pendulum-v1 row (4 copies, n_steps 1024, gamma 0.9, "
            "learning rate 1e-3, gSDE every 4 steps; SB3's defaults do not learn the swing-up in 100k steps), "
            "SAC runs SB3's defaults. docs/SMOOTHNESS.md describes each method.",
        ),
    )


# ------------------------------------------------------------------------------------------ registry
EXPERIMENTS: dict[str, Experiment] = {}


def _register(
    name: str,
    paper: str,
    description: str,
    build: Callable[[str], ExperimentSpec],
    presets: tuple[str, ...] = PRESETS,
) -> None:
    EXPERIMENTS[name] = Experiment(name, description, paper, tuple((p, build(p)) for p in presets))


def _build_registry() -> None:
    _register(
        "veronica-table1",
        "VERONICA Table 1, Fig. 3",
        "kuka3-reach, regularizers none/Gaussian/AR/SAR: task error undisturbed, sensor, environment, "
        "mismatch (ζ = 0.01) and cost percentiles",
        _veronica_table1,
    )
    _register(
        "veronica-table2",
        "VERONICA Table 2, Fig. 6",
        "SAR on kuka3/5/7-reach: median task error; 7-DOF cost percentiles (Gaussian vs SAR)",
        _veronica_table2,
    )
    _register(
        "veronica-eps",
        "VERONICA Appendix F, Fig. 13",
        "SAR on kuka3-reach with ε ∈ {0, 0.005, 0.01, 0.025, 0.05}",
        _veronica_eps,
    )
    _register(
        "veronica-ppo",
        "VERONICA Fig. 5",
        "VERONICA (AR, SAR) against PPO at equal sample count on kuka3-reach",
        _veronica_ppo,
    )
    _register(
        "veronica-cartpole",
        "VERONICA Fig. 2a, Fig. 12a",
        "cart-pole swing-up, Gaussian vs SAR: force profiles and robustness",
        _veronica_cartpole,
        presets=(*PRESETS, "tiny"),
    )
    _register(
        "veronica-pickplace",
        "VERONICA Fig. 7",
        "kuka3 pick-and-place, one SAR policy free and holding a 5 kg object",
        _veronica_pickplace,
    )
    _register(
        "spacil-table1",
        "SPaCIL Tables 1 and 2",
        "expert → demos → GAIL and SPaCIL: return and J (quick: Reacher, Hopper; paper: all five)",
        _spacil_table1,
    )
    _register(
        "spacil-ant",
        "issue 17 item 3",
        "Ant-v5 at the quick budget: expert → demos → GAIL and SPaCIL, return, normalized score and J",
        _spacil_ant,
        presets=("quick",),
    )
    _register(
        "spacil-halfcheetah",
        "issue 17 items 3 and 4",
        "HalfCheetah-v5 at 1M imitation steps: expert → demos → GAIL and SPaCIL, return, normalized score and J",
        _spacil_halfcheetah,
        presets=("quick",),
    )
    _register(
        "spacil-walker2d",
        "issue 17 item 4",
        "Walker2d-v5 at the quick budget: expert → demos → GAIL and SPaCIL, return, normalized score and J",
        _spacil_walker2d,
        presets=("quick",),
    )
    _register(
        "spacil-perturb",
        "SPaCIL Table 4",
        "return and J of the SPaCIL policies with Gaussian noise on their parameters",
        _spacil_perturb,
    )
    _register(
        "veronica-robustness",
        "issue 13 item 4",
        "kuka3-reach, none/Gaussian/AR/SAR: task error and failures against sensor and transition noise "
        "ζ ∈ {0, 0.01, 0.02, 0.05, 0.1} and the mass change {0, −0.1, −0.25, −0.5} kg; does SAR's "
        "smoothness pay at ζ = 0.05",
        _veronica_robustness,
    )
    _register(
        "veronica-hopper",
        "VERONICA Fig. 8",
        "hopper-hop through contact: cost percentiles of the open-loop TO baseline vs VERONICA-SAR in MuJoCo",
        _veronica_hopper,
    )
    _register(
        "smoothness-zoo",
        "issue 16 item 3",
        "the smoothness methods side by side (none, Gaussian, CAPS spatial/temporal, LCP, spectral norm, AR, "
        "SAR) on kuka3-reach and in SB3 PPO/SAC on Pendulum-v1: task measure, FFT smoothness, action TV, J, "
        "Lipschitz bound",
        _smoothness_zoo,
    )


_build_registry()
