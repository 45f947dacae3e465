"""Experts and demonstrations for imitation: train a TRPO expert, record its demonstrations, and the
policy-parameter perturbation check of SPaCIL §6.2 (Table 4).

Nothing is downloaded: experts are trained here with :func:`smoothpolicy.algorithms.trpo.train`.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import replace
from pathlib import Path
from typing import Any

import numpy as np

from smoothpolicy.evaluation.gym import perturb_parameters  # noqa: F401  (moved; importable from here)
from smoothpolicy.runio import UsageError
from smoothpolicy.runs import CONFIG, open_run


def default_demo_episodes(env_id: str) -> int:
    """Table 3's expert-trajectory count of ``env_id`` (:data:`smoothpolicy.algorithms.gail.TABLE3`; 10 for
    environments the paper did not use)."""
    from smoothpolicy.algorithms.gail import TABLE3

    return int(TABLE3.get(env_id.split("-")[0], {"episodes": 10})["episodes"])


def expert_config(
    env_id: str,
    *,
    preset: str | None = None,
    steps: int | None = None,
    overrides: Mapping[str, Any] | None = None,
):
    """The TRPO config of an expert on ``env_id``: the preset (``None``: :data:`~smoothpolicy.algorithms.trpo.
    EXPERT_PRESET`, ``zoo``), ``overrides`` (field -> value, ``a.b`` nested),
    then ``steps`` environment steps rounded up to whole iterations (default: the preset's iterations).
    Train it with :func:`smoothpolicy.algorithms.trpo.train`.

    ``steps`` (``expert --steps``) stays an option of its own rather than one generated from ``TRPOConfig`` by
    :mod:`smoothpolicy.config`: it is no field but a unit for the one budget field, ``iterations`` (what
    ``config.json`` keeps and ``--resume`` extends), converted with the ``batch_size`` the other options give
    (so ``--batch-size 2000 --steps 1000000`` is 500 iterations). Generating it would take a second budget
    field in ``TRPOConfig`` (then in GAIL's nested ``trpo`` too) or a kind of derived option in ``config.py``
    for this one option. Giving both budgets is refused rather than one silently winning.

    Raises:
        UsageError: ``steps`` < 1, or ``steps`` with an ``iterations`` override (one sentence).
    """
    from smoothpolicy.algorithms.trpo import EXPERT_PRESET, trpo_preset
    from smoothpolicy.config import apply_overrides
    from smoothpolicy.sim.gym_utils import check_env_id

    check_env_id(env_id)
    overrides = dict(overrides or {})
    if steps is not None and "iterations" in overrides:
        raise UsageError(
            f"--steps {steps} and --iterations {overrides['iterations']} both set the expert's budget; give "
            "one (--steps is rounded up to whole iterations of --batch-size steps)."
        )
    cfg = apply_overrides(trpo_preset(EXPERT_PRESET if preset is None else preset, env_id), overrides)
    if steps is not None:
        if int(steps) < 1:
            raise UsageError(f"--steps must be a positive integer, got {steps!r}.")
        cfg = replace(cfg, iterations=max(1, math.ceil(int(steps) / cfg.batch_size)))
    return cfg


def run_env_id(run_dir: str | Path) -> str:
    """The environment id of a run folder (from ``config.json``, else the policy's metadata)."""
    run_dir = Path(run_dir)
    if (run_dir / CONFIG).is_file():
        cfg = open_run(run_dir).config
        env_id = cfg.get("env_id") or (cfg.get("trpo") or {}).get("env_id")
        if env_id:
            return str(env_id)
    from smoothpolicy.policies import load_policy

    env_id = load_policy(run_dir).spec.extra.get("env_id")
    if not env_id:
        raise UsageError(f"run folder {str(run_dir)!r} does not say which environment it was trained on.")
    return str(env_id)


def load_run_policy(run_dir: str | Path):
    """``policy.pt`` of a run folder; a missing folder or file is a :class:`UsageError`."""
    from smoothpolicy.policies import GaussianMLP, load_policy

    run_dir = Path(run_dir)
    if not run_dir.exists():
        raise UsageError(f"run folder {str(run_dir)!r} does not exist.")
    try:
        policy = load_policy(run_dir)
    except (FileNotFoundError, ValueError) as exc:
        raise UsageError(str(exc)) from exc
    if not isinstance(policy.net, GaussianMLP):
        raise UsageError(
            f"run folder {str(run_dir)!r} holds a {policy.spec.kind} policy; expected a Gaussian one."
        )
    return policy


def record_demonstrations(
    expert_dir: str | Path, episodes: int | None = None, *, seed: int = 0, progress: bool = True
):
    """Record ``episodes`` episodes of the expert's mean action (its best policy, ``policy.pt``).

    Returns a :class:`~smoothpolicy.datasets.DemonstrationDataset` (episode ``k`` reset with ``seed + k``).
    """
    import gymnasium
    import mujoco

    from smoothpolicy.datasets import DemonstrationDataset
    from smoothpolicy.sim.gym_utils import check_env_id, run_episodes

    policy = load_run_policy(expert_dir)
    env_id = check_env_id(run_env_id(expert_dir))
    n = default_demo_episodes(env_id) if episodes is None else int(episodes)
    if n < 1:
        raise UsageError(f"--episodes must be a positive integer, got {episodes!r}.")
    ep = run_episodes(lambda o: policy(o), env_id, n, seed, progress=progress)
    return DemonstrationDataset(
        observations=np.concatenate(ep.obs).astype(np.float32),
        actions=np.concatenate(ep.act).astype(np.float32),
        returns=ep.returns,
        lengths=ep.lengths,
        env_id=env_id,
        env_version={"gymnasium": gymnasium.__version__, "mujoco": mujoco.__version__},
        seed=int(seed),
        source=str(Path(expert_dir).resolve()),
    )


def minari_available() -> bool:
    """Whether the optional ``minari`` package is importable."""
    try:
        import minari  # noqa: F401
    except ImportError:
        return False
    return True


def export_minari(demos, dataset_id: str) -> str:
    """Write ``demos`` as a local Minari dataset ``dataset_id`` (needs ``pip install smoothpolicy[minari]``).

    The episodes are replayed from their recorded seeds and actions through ``minari.DataCollector``
    (the environments are deterministic given the reset seed, so the observations are the recorded ones;
    a test checks this). The dataset goes where Minari keeps local datasets (``MINARI_DATASETS_PATH``,
    default ``~/.minari/datasets``).
    """
    import gymnasium as gym
    import minari

    env = minari.DataCollector(gym.make(demos.env_id))
    for k, (_obs, act) in enumerate(demos.episodes()):
        env.reset(seed=int(demos.seed) + k)
        for a in act:
            env.step(a)
    env.create_dataset(
        dataset_id=dataset_id,
        algorithm_name="smoothpolicy-trpo-expert",
        description=f"{demos.num_episodes} episodes of a TRPO expert's mean action on {demos.env_id} "
        f"(smoothpolicy demos, seed {demos.seed}; source {demos.source})",
        eval_env=demos.env_id,
    )
    return dataset_id


def perturb_check(
    run_dir: str | Path,
    noise_levels: list[float],
    *,
    episodes: int = 20,
    j_trajectories: int = 20,
    seed: int = 0,
    split: str = "test",
    progress: bool = True,
    noise_scale: str = "absolute",
    j_states: str = "own",
) -> list[dict[str, Any]]:
    """Return and J of the run's policy under parameter noise (:func:`smoothpolicy.evaluation.gym.perturb_check`,
    with GAIL's J settings) on ``split``'s episodes; ``noise_scale`` ``absolute`` (the paper's std) or
    ``relative`` (std per tensor = level × the tensor's RMS). ``j_states``: ``own`` (each noisy policy's own J
    trajectories, the default), ``clean`` (every level on the unperturbed policy's J-trajectory states) or
    the path of a demonstrations ``.npz`` (every level on its observations). Writes ``eval-perturb.json``
    (``absolute``) or ``eval-perturb-relative.json`` (``eval-<split>-…`` off the test split; ``-clean`` or
    ``-states-<digest>`` before ``.json`` off ``own``) in the run folder."""
    from smoothpolicy.algorithms.gail import GAILConfig
    from smoothpolicy.evaluation.gym import perturb_check as check

    cfg = GAILConfig()
    sets: dict[str, Any] = {"j_states": j_states}
    if j_states not in ("own", "clean"):
        sets = {"states": load_j_states(j_states, run_env_id(run_dir)), "states_source": str(j_states)}
    return check(run_dir, noise_levels, policy=load_run_policy(run_dir), env_id=run_env_id(run_dir), eps=cfg.eps,
                 j_steps=cfg.j_steps, step_size=cfg.pgd_step, episodes=episodes, j_trajectories=j_trajectories,
                 seed=seed, split=split, progress=progress, noise_scale=noise_scale, **sets)  # fmt: skip


def load_j_states(path: str | Path, env_id: str) -> np.ndarray:
    """The observations of the demonstrations file ``path`` (written by ``smoothpolicy demos``) as the
    common state set of ``perturb-check --j-states FILE.npz``.

    Raises:
        UsageError: the file is missing or not a demonstrations file, or was recorded on another environment
            than ``env_id``.
    """
    from smoothpolicy.datasets import DemonstrationDataset

    demos = DemonstrationDataset.load(path)
    if demos.env_id != env_id:
        raise UsageError(
            f"--j-states {str(path)!r} holds states of {demos.env_id}, but the run's environment is {env_id}."
        )
    return np.asarray(demos.observations, dtype=np.float32)


def demos_command(expert: str | Path, out: str | Path, *, episodes: int | None = None, seed: int = 0,
                  minari_id: str | None = None, progress: bool = True) -> list[str]:  # fmt: skip
    """``smoothpolicy demos``: check ``out`` (and Minari when ``minari_id`` is given) before any episode,
    record the expert's demonstrations into ``out`` (and a Minari dataset); returns the console lines."""
    from smoothpolicy.runio import ensure_writable_file

    ensure_writable_file(out, suffix=".npz")
    if minari_id and not minari_available():
        raise UsageError("--minari-id needs the minari package, which is not installed.")
    demos = record_demonstrations(expert, episodes, seed=seed, progress=progress)
    demos.save(out)
    lines = [
        f"{demos.num_episodes} episodes ({len(demos.observations)} steps) of {demos.env_id} written to "
        f"{out}; return {demos.returns.mean():.2f} ± {demos.returns.std():.2f}"
    ]
    if minari_id:
        lines.append(f"Minari dataset {export_minari(demos, minari_id)} written")
    return lines


def perturb_check_command(run: str | Path, noise: str, *, episodes: int = 20, j_trajectories: int = 20,
                          seed: int = 0, split: str = "test", progress: bool = True,
                          noise_scale: str = "absolute", j_states: str = "own") -> str:  # fmt: skip
    """``smoothpolicy perturb-check``: ``noise`` is comma-separated noise levels (standard deviations, or with
    ``noise_scale="relative"`` ratios to each tensor's RMS); ``j_states`` ``own``, ``clean`` or a
    demonstrations ``FILE.npz`` (:func:`perturb_check`); every argument (the states file read and its
    environment checked) and the run folder's writability are checked first. Returns the table of return
    and J per level."""
    from smoothpolicy.evaluation.gym import J_STATE_SETS, check_j_states, check_noise_scale
    from smoothpolicy.evaluation.splits import check_split
    from smoothpolicy.runio import ensure_writable_dir

    try:
        levels = [float(v) for v in noise.split(",") if v.strip()]
    except ValueError as exc:
        raise UsageError(f"--noise {noise!r} must be comma-separated numbers, e.g. 0.001,0.01.") from exc
    if not levels or any(not (v >= 0 and math.isfinite(v)) for v in levels):
        raise UsageError(f"--noise {noise!r} must list non-negative finite noise levels.")
    if episodes < 1 or j_trajectories < 1:
        raise UsageError("--episodes and --j-trajectories must be positive integers.")
    check_split(split)
    check_noise_scale(noise_scale)
    if not str(j_states).endswith(".npz"):
        check_j_states(j_states)
    if seed < 0:
        raise UsageError(f"--seed {seed} must be an integer >= 0.")
    if not Path(run).is_dir():  # checked before anything is written: a typo must not leave an empty folder
        raise UsageError(f"run folder {str(run)!r} does not exist; give the folder of an `expert` or "
                         "`train gail|spacil` run.")  # fmt: skip
    if j_states not in J_STATE_SETS:  # a file: read (and its environment checked) before any roll-out
        load_j_states(j_states, run_env_id(run))
    ensure_writable_dir(run, "run folder")
    rows = perturb_check(run, levels, episodes=episodes, j_trajectories=j_trajectories, seed=seed,
                         split=split, progress=progress, noise_scale=noise_scale, j_states=j_states)  # fmt: skip
    lines = [f"{split} split; J in normalized (per-dimension-std) units, J_raw in raw observation units"]
    head = "noise std"
    if noise_scale == "relative":
        lines[0] += "; relative noise: std of each tensor = level × its RMS (all-zero tensors unperturbed)"
        head = "noise/RMS"
    if j_states != "own":
        where = "the unperturbed policy's J trajectories" if j_states == "clean" else str(j_states)
        lines[0] += (f"; every level's J on the same {rows[0]['j_states']} states ({where}, sha256 "
                     f"{rows[0]['j_states_sha256'][:12]})")  # fmt: skip
    lines += [f"{head:>10} {'return':>18} {'J':>12} {'J_raw':>12}"]
    lines += [
        f"{r['noise_std']:>10g} {r['return_mean']:>10.2f} ± {r['return_std']:<7.2f} {r['J']:>12.4g}"
        f" {r['J_raw']:>12.4g}"
        for r in rows
    ]
    return "\n".join(lines)
