"""Gymnasium evaluations of SPaCIL, GAIL and their experts: mean-action return, J (SPaCIL Eq. 17), and
the parameter-noise check (SPaCIL §6.2 / Table 4).

Episodes are seeded: episode ``k`` starts from ``reset(seed=seed + k)``; the J trajectories from
``seed + 500_000 + k``. :func:`smoothpolicy.evaluation.gym_episode_seed` gives the ``seed`` of the ``val``
and ``test`` splits (3·10⁶ and 2·10⁶; a training run's ``eval-final.json`` uses the test one, its
``eval-val-final.json`` the val one when ``final_eval_split`` says ``val``); every summary lists the reset
seeds it used.

J is reported in two spaces of the ε-ball (docs/SMOOTHNESS.md, "The space of J"): ``J`` in
``normalized`` units (the ball scaled per dimension by the observation normalizer's standard deviation,
i.e. the network's input space; the only J before the option existed) and ``J_raw`` in raw observation
units. ``states=`` scores both on a common state set (e.g. the expert's), so a policy that falls early is
not scored on easier states.

The parameter-noise check perturbs the mean network with noise of one std on every parameter (``absolute``,
the paper's) or of ``level × RMS`` per tensor (``relative``: the same noise-to-weight ratio in every layer,
so J is tested without the equal std saturating the tanh units of wide layers; :func:`perturb_parameters`).
"""

from __future__ import annotations

import copy
import math
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import numpy as np
import torch

from smoothpolicy.evaluation.splits import DEFAULT_SPLIT, GYM_J_OFFSET, check_split, gym_episode_seed
from smoothpolicy.policies import ControlPolicy, GaussianMLP
from smoothpolicy.runio import UsageError, atomic_write_json
from smoothpolicy.runs import eval_file_name

DEFAULT_J_SPACE = "normalized"


def measure_j(
    policy: ControlPolicy,
    states: np.ndarray,
    *,
    eps: float,
    steps: int,
    step_size: float,
    generator: torch.Generator,
    space: str = DEFAULT_J_SPACE,
    std: np.ndarray | torch.Tensor | None = None,
) -> float:
    """J (Eq. 17) of the mean action at ``states: (n, obs_dim)`` (raw observations), with the ε-ball in
    ``space``.

    * ``normalized`` (default) without ``std``: the ball in the network's input, the normalized observation
      ``z = clip((s − m) / σ)`` with ``σ = sqrt(var + 1e-8)`` of the policy's normalizer: J of the mean
      network at ``z`` — numerically what this function returned before it had the option. It equals the
      ball ``s + σ ⊙ u``, ``||u|| ≤ ε``, up to float rounding and the normalizer's clip (which is applied to
      ``z`` before the ball, not after). A policy without a normalizer sees raw units (σ = 1).
    * ``normalized`` with ``std``: the ball ``s + std ⊙ u``, ``||u|| ≤ ε``, through the whole policy (normalizer
      and clip included), ratio over ``||u||``; e.g. one std vector for policies with different normalizers.
    * ``raw``: the ball ``s + δ``, ``||δ|| ≤ ε``, in raw observation units, through the whole policy.

    For a policy whose mean action is linear in the raw observation, ``μ(s) = W s + b``, J is ``σ_max(W)``
    in ``raw`` and ``σ_max(W diag(σ))`` in ``normalized`` (``tests/evaluation/test_gym.py``).
    """
    from smoothpolicy.smoothness import smoothness_metric

    kw = {"eps": eps, "steps": steps, "step_size": step_size, "generator": generator}
    if space == "normalized" and std is None:
        with torch.no_grad():
            feats = policy.features(torch.as_tensor(states, dtype=torch.float32))
        return smoothness_metric(policy.net, feats, **kw)
    obs = torch.as_tensor(states, dtype=torch.float32)
    return smoothness_metric(policy.unclamped, obs, space=space, std=std, **kw)  # type: ignore[arg-type]


def j_trajectory_states(
    policy: ControlPolicy,
    env_id: str,
    j_trajectories: int,
    seed: int,
    *,
    generator: torch.Generator | None = None,
    progress: bool = False,
) -> np.ndarray:
    """The raw observations ``(n, obs_dim)`` of ``policy``'s own J trajectories: ``j_trajectories`` roll-outs
    of the stochastic policy (``a ~ π``) from ``reset(seed=seed + GYM_J_OFFSET + k)``, the action noise drawn
    from ``generator`` (default: seeded ``seed + 1``, the generator :func:`evaluate_gym_policy` uses), so
    these are exactly the states :func:`evaluate_gym_policy` scores J on without ``states``."""
    from smoothpolicy.sim.gym_utils import run_episodes

    gen = torch.Generator().manual_seed(seed + 1) if generator is None else generator
    traj = run_episodes(
        lambda o: policy.unclamped(o),
        env_id,
        j_trajectories,
        seed + GYM_J_OFFSET,
        noise_std=policy.net.std().detach(),
        generator=gen,
        progress=progress,
    )
    return np.concatenate(traj.obs)


def states_digest(states: np.ndarray) -> str:
    """SHA-256 (hex) of ``states`` as C-ordered float32 bytes with its shape: the identity of a state set
    in a record (two levels scored on the same states have the same digest)."""
    import hashlib

    arr = np.ascontiguousarray(np.asarray(states, dtype=np.float32))
    h = hashlib.sha256(repr(arr.shape).encode())
    h.update(arr.tobytes())
    return h.hexdigest()


def evaluate_gym_policy(
    policy: ControlPolicy,
    env_id: str,
    *,
    episodes: int,
    j_trajectories: int,
    seed: int,
    eps: float,
    j_steps: int,
    step_size: float,
    progress: bool = False,
    states: np.ndarray | None = None,
) -> dict[str, Any]:
    """The SPaCIL paper's evaluation: return of the mean action over ``episodes`` episodes and J over
    ``j_trajectories`` trajectories of the stochastic policy (``a ~ π``), each seeded from ``seed``.

    Args:
        states: ``(n, obs_dim)`` raw observations to score J on instead of the policy's own J trajectories
            (a common state set for several policies, e.g. the expert's demonstrations); then
            ``j_trajectories`` is not rolled out.

    Returns:
        ``return_mean``, ``return_std``, ``length_mean``, ``episodes``, ``reset_seeds`` (of the episodes),
        ``returns`` (per episode, in the order of ``reset_seeds``: runs evaluated on one split pair episode
        by episode)
        and, with ``j_trajectories > 0`` or ``states``: ``J`` (``normalized`` space, as before the option),
        ``J_raw`` (``raw`` space), ``j_space`` (the space of ``J``), ``j_state_set`` (``own``: the policy's J
        trajectories, whose reset seeds are ``j_reset_seeds``; ``given``: ``states``), ``j_trajectories``,
        ``j_states``.
    """
    from smoothpolicy.sim.gym_utils import run_episodes

    net = policy.net
    if not isinstance(net, GaussianMLP):
        raise TypeError(f"a Gymnasium evaluation needs a Gaussian policy, got {type(net).__name__}.")
    out: dict[str, Any] = {}
    ep = run_episodes(lambda o: policy(o), env_id, episodes, seed, progress=progress)
    out.update(
        return_mean=float(ep.returns.mean()),
        return_std=float(ep.returns.std()),
        length_mean=float(ep.lengths.mean()),
        episodes=int(episodes),
        reset_seeds=[int(seed) + k for k in range(int(episodes))],
        returns=[float(r) for r in ep.returns],
    )
    if j_trajectories > 0 or states is not None:
        gen = torch.Generator().manual_seed(seed + 1)
        if states is None:
            states = j_trajectory_states(
                policy, env_id, j_trajectories, seed, generator=gen, progress=progress
            )
            out.update(
                j_state_set="own",
                j_trajectories=int(j_trajectories),
                j_reset_seeds=[int(seed) + GYM_J_OFFSET + k for k in range(int(j_trajectories))],
            )
        else:
            states = np.asarray(states, dtype=np.float32).reshape(-1, policy.spec.obs_dim)
            out.update(j_state_set="given", j_trajectories=0)
        kw = {"eps": eps, "steps": j_steps, "step_size": step_size}
        j = measure_j(policy, states, generator=gen, **kw)  # the normalized space: the J of before
        j_raw = measure_j(
            policy, states, space="raw", generator=torch.Generator().manual_seed(seed + 2), **kw
        )
        out.update(J=j, J_raw=j_raw, j_space=DEFAULT_J_SPACE, j_states=len(states))
    return out


NOISE_SCALES = ("absolute", "relative")
DEFAULT_NOISE_SCALE = "absolute"
# What ``relative`` does with a tensor whose RMS is 0 (an all-zero bias): its std is noise × 0 = 0, so it is
# left exactly as it is (its normal draws are still taken, so the other tensors' noise does not depend on it).
ZERO_TENSOR_RULE = "unperturbed (relative std = noise × RMS = 0)"


def check_noise_scale(noise_scale: str) -> str:
    """``noise_scale`` itself if it is one of :data:`NOISE_SCALES`.

    Raises:
        UsageError: one sentence naming the value and the accepted ones.
    """
    if noise_scale not in NOISE_SCALES:
        raise UsageError(f"--noise-scale {noise_scale!r} is not a noise scale; accepted: absolute, relative.")
    return noise_scale


def parameter_noise_stds(
    policy: ControlPolicy, noise: float, noise_scale: str = DEFAULT_NOISE_SCALE
) -> dict[str, float]:
    """The standard deviation of the noise :func:`perturb_parameters` adds to each tensor of the mean
    network, by parameter name: ``noise`` for every tensor (``absolute``), or ``noise · RMS(W)`` with
    ``RMS(W) = ||W||_F / sqrt(numel W)`` (``relative``; an all-zero tensor gets 0, :data:`ZERO_TENSOR_RULE`)."""
    check_noise_scale(noise_scale)
    out = {}
    with torch.no_grad():
        for name, p in policy.net.mean_net.named_parameters():
            if noise_scale == "absolute":
                out[name] = float(noise)
            else:
                rms = float(torch.linalg.vector_norm(p.detach().double())) / math.sqrt(p.numel())
                out[name] = float(noise) * rms
    return out


def perturb_parameters(
    policy: ControlPolicy, std: float, generator: torch.Generator, noise_scale: str = DEFAULT_NOISE_SCALE
) -> ControlPolicy:
    """A copy of ``policy`` with Gaussian noise added to every parameter of its mean network (SPaCIL §6.2);
    the log-std and the normalizer are unchanged.

    ``noise_scale``: ``absolute`` (the paper's, the default): ``N(0, std²)`` on every parameter;
    ``relative``: tensor ``W`` gets ``N(0, (std · RMS(W))²)``, ``RMS(W) = ||W||_F / sqrt(numel W)`` of the
    unperturbed tensor, so ``std`` is the noise-to-weight ratio of every layer (an all-zero tensor, e.g. an
    untrained bias, is left unchanged). Both draw the same standard normals from ``generator`` in the same
    order, so at one seed the relative noise of a tensor is its absolute noise (``std`` 1) times ``std · RMS``.
    """
    stds = parameter_noise_stds(policy, std, noise_scale)
    noisy = copy.deepcopy(policy)
    with torch.no_grad():
        for name, p in noisy.net.mean_net.named_parameters():
            if noise_scale == "absolute":  # exactly the computation of before the option (bit for bit)
                p.add_(torch.randn(p.shape, generator=generator) * float(std))
            else:
                p.add_(torch.randn(p.shape, generator=generator) * stds[name])
    return noisy


J_STATE_SETS = ("own", "clean")
DEFAULT_J_STATES = "own"


def check_j_states(j_states: str) -> str:
    """``j_states`` itself if it is one of :data:`J_STATE_SETS`.

    Raises:
        UsageError: one sentence naming the value and the accepted ones.
    """
    if j_states not in J_STATE_SETS:
        raise UsageError(
            f"--j-states {j_states!r} is not a state set; accepted: own, clean, or a demonstrations file "
            "FILE.npz (written by `smoothpolicy demos`)."
        )
    return j_states


def perturb_check(
    run_dir: str | Path,
    noise_levels: list[float],
    *,
    policy: ControlPolicy,
    env_id: str,
    eps: float,
    j_steps: int,
    step_size: float,
    episodes: int = 20,
    j_trajectories: int = 20,
    seed: int = 0,
    split: str = DEFAULT_SPLIT,
    progress: bool = True,
    states: np.ndarray | None = None,
    noise_scale: str = DEFAULT_NOISE_SCALE,
    j_states: str = DEFAULT_J_STATES,
    states_source: str | None = None,
) -> list[dict[str, Any]]:
    """Return and J of ``policy`` with Gaussian noise of each level in ``noise_levels`` added to its
    parameters (0 is always included first); writes ``RUN/eval-perturb.json`` (``absolute``) or
    ``RUN/eval-perturb-relative.json`` (``relative``), ``eval-<split>-…`` for a split other than test, with
    ``-clean`` or ``-states-<digest>`` before ``.json`` for the other state sets (:func:`perturb_file_name`).

    ``noise_scale`` (:func:`perturb_parameters`): ``absolute``, a level is the noise std of every parameter
    (SPaCIL Table 4); ``relative``, a level is the ratio of each tensor's noise std to its RMS, so a wide
    layer is not pushed into tanh saturation by the same std that barely moves a narrow one. The record
    holds ``noise_scale`` and, for ``relative``, each row's per-tensor std (``param_noise_std``) and the
    rule for all-zero tensors (``zero_tensors``).

    ``seed`` seeds the parameter noise; the episodes and J trajectories are those of ``split``
    (:func:`~smoothpolicy.evaluation.gym_episode_seed`), the same for every level.

    The states J is scored on (``J`` in the normalized space and ``J_raw`` in raw units, both on the same
    states):

    * ``j_states="own"`` (default; the record is that of before the option, bit for bit): each noisy policy's
      own stochastic J trajectories, so a policy that falls early is scored on fewer, easier states and J is
      not comparable across levels.
    * ``j_states="clean"``: every level on the common state set of the *unperturbed* policy's J trajectories
      from the same seeded resets (:func:`j_trajectory_states`, the states of the ``own`` noise-0 row), rolled
      out once. The noise-0 row's J differs from the ``own`` one only by the PGD start (a fresh generator).
    * ``states`` (an ``(n, obs_dim)`` array, e.g. an expert's demonstrations; ``j_states`` left at ``own``):
      every level on these; ``states_source`` (e.g. the file) is recorded.

    Off ``own`` the record adds ``j_states`` (``clean`` or ``given``), ``j_state_count``, ``j_states_sha256``
    (:func:`states_digest`) and, for ``clean``, the trajectories' ``j_trajectories`` and ``j_reset_seeds``;
    each row adds ``j_states_sha256`` of the states it was scored on (``j_state_set`` ``clean`` or ``given``).
    """
    check_noise_scale(noise_scale)
    check_j_states(j_states)
    if states is not None and j_states != DEFAULT_J_STATES:
        raise ValueError("give either states or j_states='clean', not both.")
    base = gym_episode_seed(check_split(split))
    levels = [0.0] + [float(v) for v in noise_levels if float(v) != 0.0]
    state_set = "given" if states is not None else j_states
    extra: dict[str, Any] = {}
    if state_set == "clean":
        states = j_trajectory_states(policy, env_id, j_trajectories, base, progress=progress)
        extra.update(
            j_trajectories=int(j_trajectories),
            j_reset_seeds=[base + GYM_J_OFFSET + k for k in range(int(j_trajectories))],
        )
    elif state_set == "given" and states_source is not None:
        extra["j_states_source"] = str(states_source)
    digest = None
    if states is not None:
        states = np.asarray(states, dtype=np.float32).reshape(-1, policy.spec.obs_dim)
        digest = states_digest(states)
    rows = []
    for level in levels:
        gen = torch.Generator().manual_seed(seed)
        noisy = perturb_parameters(policy, level, gen, noise_scale) if level > 0 else policy
        res = evaluate_gym_policy(
            noisy, env_id, episodes=episodes, j_trajectories=j_trajectories, seed=base, eps=eps,
            j_steps=j_steps, step_size=step_size, progress=progress, states=states,
        )  # fmt: skip
        row = {"noise_std": level, **res}
        if digest is not None:
            row.update(j_state_set=state_set, j_states_sha256=digest)
        if noise_scale == "relative":
            row["param_noise_std"] = parameter_noise_stds(policy, level, noise_scale)
        rows.append(row)
    record = {
        "env_id": env_id,
        "seed": seed,
        "split": split,
        "episode_seed": base,
        "noise_scale": noise_scale,
    }
    if noise_scale == "relative":
        record["zero_tensors"] = ZERO_TENSOR_RULE
    if digest is not None:
        record.update(j_states=state_set, j_state_count=len(states), j_states_sha256=digest, **extra)
    record["rows"] = rows
    atomic_write_json(Path(run_dir) / perturb_file_name(split, noise_scale, state_set, digest), record)
    return rows


def perturb_file_name(
    split: str = DEFAULT_SPLIT,
    noise_scale: str = DEFAULT_NOISE_SCALE,
    j_states: str = DEFAULT_J_STATES,
    digest: str | None = None,
) -> str:
    """``eval-perturb.json`` (``absolute``) or ``eval-perturb-relative.json``, with ``<split>-`` after
    ``eval-`` for a split other than test (:func:`smoothpolicy.runs.eval_file_name`), and ``-clean``
    (``j_states="clean"``) or ``-states-<first 12 hex of digest>`` (``j_states="given"``) after the noise
    scale, so no state set overwrites another's file."""
    name = "perturb" if check_noise_scale(noise_scale) == "absolute" else "perturb-relative"
    if j_states == "clean":
        name += "-clean"
    elif j_states == "given":
        if not digest:
            raise ValueError("a given state set's file name needs its digest (states_digest).")
        name += f"-states-{digest[:12]}"
    else:
        check_j_states(j_states)
    return eval_file_name(name, split=split)


# ------------------------------------------------------------------ normalized score and the random policy
RANDOM_POLICY_EPISODES = 100  # the papers' 100 test episodes


def normalized_score(
    returns: float | np.ndarray, expert_return: float, random_return: float
) -> float | np.ndarray:
    """The normalized score ``(R − R_random) / (R_expert − R_random)``: 0 is the uniformly random policy,
    1 the expert (negative below random, above 1 beyond the expert).

    Args:
        returns: a return ``R``, or ``(n,)`` returns (e.g. one per training seed).
        expert_return: ``R_expert`` (the expert's return on the same split).
        random_return: ``R_random`` (:func:`random_policy_return` on the same split).

    Returns:
        A float for a scalar ``returns``, else an ``(n,)`` float64 array.

    Raises:
        ValueError: ``R_expert`` or ``R_random`` is not finite, or ``R_expert == R_random`` (the score is
            undefined: there is no scale between the two references).
    """
    e, r = float(expert_return), float(random_return)
    if not (math.isfinite(e) and math.isfinite(r)):
        raise ValueError(f"the normalized score needs finite references, got R_expert={e}, R_random={r}.")
    if e == r:
        raise ValueError(f"the normalized score is undefined when R_expert == R_random (both {e}).")
    out = (np.asarray(returns, dtype=float) - r) / (e - r)
    return float(out) if out.ndim == 0 else out


def _reference_record(act, env_id: str, episodes: int, split: str, policy: str) -> dict[str, Any]:
    """A reference policy ``act`` run for ``episodes`` episodes of ``split`` one after the other, episode
    ``k`` from ``reset(seed=gym_episode_seed(split) + k)``, as the record of :func:`random_policy_return`."""
    from smoothpolicy.sim.gym_utils import run_episodes

    base = gym_episode_seed(split)
    ep = run_episodes(act, env_id, episodes, base, num_envs=1)
    return {
        "env_id": env_id,
        "split": split,
        "policy": policy,
        "return_mean": float(ep.returns.mean()),
        "return_std": float(ep.returns.std()),
        "length_mean": float(ep.lengths.mean()),
        "returns": [float(r) for r in ep.returns],
        "episodes": int(episodes),
        "reset_seeds": [base + k for k in range(int(episodes))],
    }


def random_policy_return(
    env_id: str,
    *,
    episodes: int = RANDOM_POLICY_EPISODES,
    split: str = DEFAULT_SPLIT,
    action_seed: int | None = None,
) -> dict[str, Any]:
    """``R_random``: the return of a uniformly random policy over ``episodes`` episodes of ``split``.

    Episode ``k`` starts from ``reset(seed=gym_episode_seed(split) + k)``, the resets of
    :func:`evaluate_gym_policy` on that split; the episodes run one after the other (one environment), and
    every action is drawn uniformly from the action box by one ``numpy.random.default_rng(action_seed)``
    (default: the split's base reset seed), one ``uniform(low, high, (act_dim,))`` per step — the draws of
    ``env.action_space.sample()`` after ``env.action_space.seed(action_seed)``.

    Returns:
        ``env_id``, ``split``, ``policy`` (``"uniform"``), ``return_mean``, ``return_std`` (over episodes,
        ddof 0), ``length_mean``, ``returns`` and ``reset_seeds`` (``(episodes,)`` each, episode order),
        ``episodes``, ``action_seed``.

    Raises:
        ValueError: the action space is not bounded on every side.
    """
    from smoothpolicy.sim.gym_utils import env_info

    a_seed = gym_episode_seed(check_split(split)) if action_seed is None else int(action_seed)
    info = env_info(env_id)
    low, high = np.asarray(info.act_low, dtype=np.float64), np.asarray(info.act_high, dtype=np.float64)
    if not (np.all(np.isfinite(low)) and np.all(np.isfinite(high))):
        raise ValueError(f"{env_id} has an unbounded action space; a uniform random policy needs a box.")
    rng = np.random.default_rng(a_seed)

    def act(obs: torch.Tensor) -> torch.Tensor:
        draws = [rng.uniform(low, high, size=low.shape) for _ in range(obs.shape[0])]
        return torch.as_tensor(np.stack(draws), dtype=torch.float64)

    return {**_reference_record(act, env_id, episodes, split, "uniform"), "action_seed": a_seed}


def zero_action_return(
    env_id: str, *, episodes: int = RANDOM_POLICY_EPISODES, split: str = DEFAULT_SPLIT
) -> dict[str, Any]:
    """The return of the do-nothing policy (the action ``0`` at every step) over ``episodes`` episodes of
    ``split``, from the resets of :func:`random_policy_return` (episode ``k``: ``reset(seed=base + k)``).

    A second floor beside ``R_random``: on a task whose reward charges for control (Reacher), a uniformly
    random policy pays the full control cost, so a policy can score well above 0 on the normalized score by
    moving little; scoring above the zero action is the least a policy that learned the task must do.

    Returns:
        the record of :func:`random_policy_return` with ``policy`` ``"zero"`` and no ``action_seed``.

    Raises:
        ValueError: ``0`` lies outside the action box (the do-nothing action is not admissible).
    """
    from smoothpolicy.sim.gym_utils import env_info

    check_split(split)
    info = env_info(env_id)
    low, high = np.asarray(info.act_low, dtype=np.float64), np.asarray(info.act_high, dtype=np.float64)
    if not (np.all(low <= 0.0) and np.all(high >= 0.0)):
        raise ValueError(
            f"{env_id}'s action box [{low.tolist()}, {high.tolist()}] does not contain 0; the zero-action "
            "reference needs the do-nothing action to be admissible."
        )
    act_dim = low.shape[0]

    def zero(obs: torch.Tensor) -> torch.Tensor:
        return torch.zeros(obs.shape[0], act_dim, dtype=torch.float64)

    return _reference_record(zero, env_id, episodes, split, "zero")


def gain_over_reference(
    records: Mapping[int, Mapping[str, Any]],
    reference: Mapping[str, Any],
    *,
    resamples: int | None = None,
    seed: int | None = None,
) -> dict[str, Any] | None:
    """How much each training seed's policy scores above a reference policy, paired episode by episode.

    Args:
        records: ``{training seed: final evaluation}`` with per-episode ``returns`` and their
            ``reset_seeds`` (``eval-final.json``).
        reference: a record with ``returns`` and ``reset_seeds`` (:func:`zero_action_return`,
            :func:`random_policy_return`).

    Per seed: the mean over episodes of ``return − reference return`` of the same reset (the resets both
    have; a seed sharing none is left out). Returns ``None`` when no seed pairs, else ``{"seeds", "values",
    "mean", "std", "ci95", "episodes"}``: the mean over seeds and its 95 % percentile-bootstrap interval over
    seeds (``None`` below 2 seeds), ``episodes`` the paired episodes per seed.
    """
    from smoothpolicy.evaluation.stats import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED

    ref = dict(zip((int(s) for s in reference["reset_seeds"]), (float(r) for r in reference["returns"])))
    per: dict[int, float] = {}
    counts: dict[int, int] = {}
    for s, rec in records.items():
        rets, resets = rec.get("returns"), rec.get("reset_seeds")
        if rets is None or resets is None or len(rets) != len(resets):
            continue
        diffs = [float(r) - ref[int(k)] for r, k in zip(rets, resets) if int(k) in ref]
        if diffs:
            per[int(s)], counts[int(s)] = float(np.mean(diffs)), len(diffs)
    resamples = BOOTSTRAP_RESAMPLES if resamples is None else int(resamples)
    seed = BOOTSTRAP_SEED if seed is None else int(seed)
    out = _over_seeds(per, resamples, seed)
    if out is not None:
        out["episodes"] = [counts[s] for s in out["seeds"]]
    return out


# ------------------------------------------------------------------ GAIL vs SPaCIL over training seeds
IMITATION_J_TARGET = 0.75  # issue 17: SPaCIL's J at most 0.75 × GAIL's, at a return not significantly below
IMITATION_METHODS = ("GAIL", "SPaCIL")


def _over_seeds(values: dict[int, float], resamples: int, seed: int) -> dict[str, Any] | None:
    """Mean, std (ddof 0) and the 95 % bootstrap interval of the mean over seeds (``None``: no value; the
    interval is ``None`` below 2 seeds)."""
    from smoothpolicy.evaluation.stats import bootstrap_ci

    if not values:
        return None
    seeds = sorted(values)
    v = np.asarray([values[s] for s in seeds], dtype=float)
    ci = bootstrap_ci(v, "task_error_mean", resamples=resamples, seed=seed) if v.size >= 2 else None
    return {
        "seeds": seeds,
        "values": v.tolist(),
        "mean": float(v.mean()),
        "std": float(v.std()),
        "ci95": ci,
    }


def _per_seed(records: Mapping[int, Mapping[str, Any]], key: str) -> dict[int, float]:
    out = {}
    for s, rec in records.items():
        v = rec.get(key)
        if v is not None and math.isfinite(float(v)):
            out[int(s)] = float(v)
    return out


def _better(verdict: str, lower_is_better: bool) -> str | None:
    """The method that is better by a paired verdict of SPaCIL (A) against GAIL (B)."""
    if verdict == "none":
        return None
    lower = "SPaCIL" if verdict == "A" else "GAIL"
    return lower if lower_is_better else ("GAIL" if lower == "SPaCIL" else "SPaCIL")


def _sentence(better: str | None) -> str:
    from smoothpolicy.evaluation.stats import verdict_sentence

    if better is None:
        return verdict_sentence("SPaCIL", "GAIL", "none")
    return verdict_sentence(better, "GAIL" if better == "SPaCIL" else "SPaCIL", "A")


def imitation_comparison(
    gail: Mapping[int, Mapping[str, Any]],
    spacil: Mapping[int, Mapping[str, Any]],
    *,
    expert_return: float | None,
    random_return: float | None,
    j_target: float = IMITATION_J_TARGET,
    resamples: int | None = None,
    seed: int | None = None,
) -> dict[str, Any]:
    """GAIL and SPaCIL over training seeds: means with 95 % intervals, and the paired SPaCIL-vs-GAIL block.

    Args:
        gail: ``{training seed: record}``; a record is a final evaluation (``eval-final.json``) with
            ``return_mean`` and ``J`` and, in newer records, ``J_raw``.
        spacil: the same for SPaCIL (trained on the same demonstrations).
        expert_return: ``R_expert`` of the normalized score (``None``: no score).
        random_return: ``R_random`` (:func:`random_policy_return`; ``None``: no score).
        j_target: the J ratio SPaCIL/GAIL the target asks for (at most; issue 17: 0.75).
        resamples, seed: of the bootstrap (default ``BOOTSTRAP_RESAMPLES``, ``BOOTSTRAP_SEED``).

    Per method (``methods[name]``, ``None`` where no seed has the value): ``return``, ``score`` (the
    normalized score of each seed's return), ``J``, ``J_raw``, each ``{"seeds", "values": (n,), "mean",
    "std", "ci95"}`` — the mean over the seeds and its percentile-bootstrap interval over seeds (``None``
    below 2 seeds).

    ``paired``, over the seeds present in both (``seeds``; a quantity needs >= 2 of them with the value in
    both, else it is ``None``), each pair resampled together:

    * ``return_difference``: ``mean(SPaCIL) − mean(GAIL)`` (``difference``, ``ci95``);
    * ``J_ratio`` and ``J_raw_ratio``: ``mean(SPaCIL) / mean(GAIL)`` (``ratio``, ``ci95``);

    each with ``better`` (``"SPaCIL"``, ``"GAIL"`` or ``None``: the interval contains 0, or 1 for a ratio;
    a higher return and a lower J are better) and ``sentence`` (by ``stats.verdict_sentence``: "A is better
    than B" only when the interval excludes 0 (a ratio: 1), else "no significant difference"). A ratio
    also needs GAIL's value > 0 on every shared seed.

    ``target``: "J ≤ j_target × GAIL's at a return not significantly below GAIL's" is ``met`` when the upper
    bound of ``J_ratio``'s interval is ≤ ``j_target`` (the claim holds with 95 % confidence, not only for the
    point estimate) and the return difference's interval does not lie below 0 (GAIL not significantly better);
    ``met`` is ``None`` when either paired quantity is missing. ``j_ok`` and ``return_ok`` are the two parts,
    ``text`` one sentence with the numbers.
    """
    from smoothpolicy.evaluation.stats import (
        BOOTSTRAP_RESAMPLES,
        BOOTSTRAP_SEED,
        CI_LEVEL,
        paired_difference,
        paired_ratio,
    )

    resamples = BOOTSTRAP_RESAMPLES if resamples is None else int(resamples)
    seed = BOOTSTRAP_SEED if seed is None else int(seed)
    scored = expert_return is not None and random_return is not None
    score_error = None
    if scored:
        try:
            normalized_score(0.0, expert_return, random_return)  # type: ignore[arg-type]
        except ValueError as exc:
            scored, score_error = False, str(exc)
    methods: dict[str, Any] = {}
    per: dict[str, dict[str, dict[int, float]]] = {}
    for name, records in zip(IMITATION_METHODS, (gail, spacil)):
        vals = {key: _per_seed(records, key) for key in ("return_mean", "J", "J_raw")}
        per[name] = vals
        ret = vals["return_mean"]
        score = (
            {s: float(normalized_score(r, expert_return, random_return)) for s, r in ret.items()}  # type: ignore[arg-type]
            if scored
            else {}
        )
        methods[name] = {
            "return": _over_seeds(ret, resamples, seed),
            "score": _over_seeds(score, resamples, seed),
            "J": _over_seeds(vals["J"], resamples, seed),
            "J_raw": _over_seeds(vals["J_raw"], resamples, seed),
        }
    shared = sorted({int(k) for k in gail} & {int(k) for k in spacil})  # seeds as ints (JSON keys: str)

    def pair(key: str) -> tuple[list[int], np.ndarray, np.ndarray] | None:
        g, s = per["GAIL"][key], per["SPaCIL"][key]
        seeds = [k for k in shared if k in g and k in s]
        if len(seeds) < 2:
            return None
        return seeds, np.asarray([s[k] for k in seeds]), np.asarray([g[k] for k in seeds])

    kw = {"resamples": resamples, "seed": seed}
    paired: dict[str, Any] = {
        "seeds": shared,
        "return_difference": None,
        "J_ratio": None,
        "J_raw_ratio": None,
    }
    p = pair("return_mean")
    if p is not None:
        d = paired_difference(p[1], p[2], "task_error_mean", **kw)  # SPaCIL − GAIL, pairs resampled together
        better = _better(str(d["verdict"]), lower_is_better=False)
        paired["return_difference"] = {
            "seeds": p[0],
            "difference": d["difference"],
            "ci95": d["ci95"],
            "better": better,
            "sentence": _sentence(better),
        }
    for key, out_key in (("J", "J_ratio"), ("J_raw", "J_raw_ratio")):
        p = pair(key)
        if p is None or np.any(p[2] <= 0):
            continue
        r = paired_ratio(p[1], p[2], **kw)
        better = _better(str(r["verdict"]), lower_is_better=True)
        paired[out_key] = {
            "seeds": p[0],
            "ratio": r["ratio"],
            "ci95": r["ci95"],
            "better": better,
            "sentence": _sentence(better),
        }
    return {
        "expert_return": expert_return,
        "random_return": random_return,
        "score_error": score_error,
        "methods": methods,
        "paired": paired,
        "target": _imitation_target(paired, j_target),
        "ci_resamples": resamples,
        "ci_seed": seed,
        "ci_level": CI_LEVEL,
    }


def _imitation_target(paired: dict[str, Any], j_target: float) -> dict[str, Any]:
    """Issue 17's target from the paired block (see :func:`imitation_comparison`)."""
    jr, rd = paired["J_ratio"], paired["return_difference"]
    claim = f"J ≤ {j_target:g}× GAIL's at a return not significantly below GAIL's"
    if jr is None or rd is None:
        return {
            "j_target": j_target,
            "met": None,
            "j_ok": None,
            "return_ok": None,
            "text": f"{claim}: not decided (fewer than 2 seeds with both methods).",
        }
    j_ok = jr["ci95"][1] <= j_target
    return_ok = rd["better"] != "GAIL"
    met = j_ok and return_ok
    lo, hi = jr["ci95"]
    j_part = (
        f"J ratio {jr['ratio']:.3f} [{lo:.3f}, {hi:.3f}], upper bound {'≤' if j_ok else '>'} {j_target:g}"
    )
    rlo, rhi = rd["ci95"]
    r_part = (
        f"return difference {_num(rd['difference'])} [{_num(rlo)}, {_num(rhi)}]: "
        f"{'not significantly below GAIL' if return_ok else 'significantly below GAIL'}"
    )
    return {
        "j_target": j_target,
        "met": met,
        "j_ok": j_ok,
        "return_ok": return_ok,
        "text": f"{claim}: {'met' if met else 'not met'} ({j_part}; {r_part}).",
    }


# ------------------------------------------------------------- parameter noise over training seeds
def perturbation_over_seeds(
    records: Mapping[int, Mapping[str, Any]],
    *,
    resamples: int | None = None,
    seed: int | None = None,
) -> dict[str, Any]:
    """``perturb-check`` results of several training seeds, level by level, with 95 % intervals over seeds.

    Args:
        records: ``{training seed: perturb-check record}`` (``RUN/eval-perturb*.json``: ``rows`` of
            ``noise_std``, ``return_mean``, ``J`` and, in newer records, ``J_raw``), all of one noise scale.
        resamples, seed: of the bootstrap (default ``BOOTSTRAP_RESAMPLES``, ``BOOTSTRAP_SEED``).

    Returns:
        ``{"noise_scale", "j_state_sets", "seeds", "levels": [...]}``; per level (ascending ``noise_std``):
        ``return``, ``J``, ``J_raw`` over the seeds that have it (``{"seeds", "values", "mean", "std",
        "ci95"}``, interval ``None`` below 2 seeds) and ``J_ratio``: ``mean(J at the level) / mean(J at
        noise 0)`` paired by seed (:func:`~smoothpolicy.evaluation.stats.paired_ratio`; ``None`` without
        a level 0 or below 2 shared seeds) with ``rises`` (``True``: the interval lies above 1, J is higher
        under the noise; ``False``: below 1; ``None``: it contains 1, no significant change) — the test of
        "J rises with the parameter noise" (SPaCIL Table 4). Comparable across levels only when every level
        is scored on the same states (``perturb-check --j-states clean``; ``j_state_sets`` lists them).

    Raises:
        ValueError: records of different noise scales.
    """
    from smoothpolicy.evaluation.stats import BOOTSTRAP_RESAMPLES, BOOTSTRAP_SEED, paired_ratio

    resamples = BOOTSTRAP_RESAMPLES if resamples is None else int(resamples)
    seed = BOOTSTRAP_SEED if seed is None else int(seed)
    scales = {str(r.get("noise_scale", DEFAULT_NOISE_SCALE)) for r in records.values()}
    if len(scales) > 1:
        raise ValueError(f"perturbation records of different noise scales: {sorted(scales)}.")
    per: dict[float, dict[str, dict[int, float]]] = {}
    state_sets: set[str] = set()
    for s, rec in records.items():
        for row in rec.get("rows", []):
            lvl = per.setdefault(float(row["noise_std"]), {"return_mean": {}, "J": {}, "J_raw": {}})
            for key in lvl:
                v = row.get(key)
                if v is not None and math.isfinite(float(v)):
                    lvl[key][int(s)] = float(v)
            state_sets.add(str(row.get("j_state_set", "own")))
    base = per.get(0.0, {}).get("J", {})
    levels = []
    for noise in sorted(per):
        vals = per[noise]
        ratio = None
        shared = sorted(set(base) & set(vals["J"]))
        if noise != 0.0 and len(shared) >= 2 and all(base[k] > 0 for k in shared):
            r = paired_ratio([vals["J"][k] for k in shared], [base[k] for k in shared], resamples=resamples,
                             seed=seed)  # fmt: skip
            rises = {"B": True, "A": False}.get(str(r["verdict"]))
            ratio = {"seeds": shared, "ratio": r["ratio"], "ci95": r["ci95"], "rises": rises}
        levels.append(
            {
                "noise_std": noise,
                "return": _over_seeds(vals["return_mean"], resamples, seed),
                "J": _over_seeds(vals["J"], resamples, seed),
                "J_raw": _over_seeds(vals["J_raw"], resamples, seed),
                "J_ratio": ratio,
            }
        )
    return {
        "noise_scale": scales.pop() if scales else DEFAULT_NOISE_SCALE,
        "j_state_sets": sorted(state_sets),
        "seeds": sorted(int(k) for k in records),
        "levels": levels,
        "ci_resamples": resamples,
        "ci_seed": seed,
    }


def _num(v: float | None) -> str:
    return "–" if v is None else f"{v:.2f}"


__all__ = [
    "DEFAULT_J_SPACE",
    "DEFAULT_J_STATES",
    "DEFAULT_NOISE_SCALE",
    "IMITATION_J_TARGET",
    "IMITATION_METHODS",
    "J_STATE_SETS",
    "NOISE_SCALES",
    "RANDOM_POLICY_EPISODES",
    "ZERO_TENSOR_RULE",
    "check_j_states",
    "check_noise_scale",
    "evaluate_gym_policy",
    "gain_over_reference",
    "imitation_comparison",
    "j_trajectory_states",
    "measure_j",
    "normalized_score",
    "parameter_noise_stds",
    "perturb_check",
    "perturb_file_name",
    "perturb_parameters",
    "perturbation_over_seeds",
    "random_policy_return",
    "states_digest",
    "zero_action_return",
]
