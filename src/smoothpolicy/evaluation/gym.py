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


__all__ = [
    "DEFAULT_J_SPACE",
    "DEFAULT_J_STATES",
    "DEFAULT_NOISE_SCALE",
    "J_STATE_SETS",
    "NOISE_SCALES",
    "ZERO_TENSOR_RULE",
    "check_j_states",
    "check_noise_scale",
    "evaluate_gym_policy",
    "j_trajectory_states",
    "measure_j",
    "parameter_noise_stds",
    "perturb_check",
    "perturb_file_name",
    "perturb_parameters",
    "states_digest",
]
