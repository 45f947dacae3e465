"""Gymnasium evaluations of SPaCIL, GAIL and their experts: mean-action return, J (SPaCIL Eq. 17), and
the parameter-noise check (SPaCIL §6.2 / Table 4).

Episodes are seeded: episode ``k`` starts from ``reset(seed=seed + k)``; the J trajectories from
``seed + 500_000 + k``. :func:`smoothpolicy.evaluation.gym_episode_seed` gives the ``seed`` of the ``val``
and ``test`` splits (3·10⁶ and 2·10⁶; a training run's ``eval-final.json`` uses the test one unless
``final_eval_split`` says ``val``); every summary lists the reset seeds it used.

J is reported in two spaces of the ε-ball (docs/SMOOTHNESS.md, "The space of J"): ``J`` in
``normalized`` units (the ball scaled per dimension by the observation normalizer's standard deviation,
i.e. the network's input space; the only J before the option existed) and ``J_raw`` in raw observation
units. ``states=`` scores both on a common state set (e.g. the expert's), so a policy that falls early is
not scored on easier states.
"""

from __future__ import annotations

import copy
from pathlib import Path
from typing import Any

import numpy as np
import torch

from smoothpolicy.evaluation.splits import DEFAULT_SPLIT, GYM_J_OFFSET, check_split, gym_episode_seed
from smoothpolicy.policies import ControlPolicy, GaussianMLP
from smoothpolicy.runio import atomic_write_json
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
        ``return_mean``, ``return_std``, ``length_mean``, ``episodes``, ``reset_seeds`` (of the episodes)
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
    )
    if j_trajectories > 0 or states is not None:
        gen = torch.Generator().manual_seed(seed + 1)
        if states is None:
            traj = run_episodes(
                lambda o: policy.unclamped(o),
                env_id,
                j_trajectories,
                seed + GYM_J_OFFSET,
                noise_std=net.std().detach(),
                generator=gen,
                progress=progress,
            )
            states = np.concatenate(traj.obs)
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


def perturb_parameters(policy: ControlPolicy, std: float, generator: torch.Generator) -> ControlPolicy:
    """A copy of ``policy`` with ``N(0, std²)`` noise added to every parameter of its mean network
    (SPaCIL §6.2); the log-std and the normalizer are unchanged."""
    noisy = copy.deepcopy(policy)
    with torch.no_grad():
        for p in noisy.net.mean_net.parameters():
            p.add_(torch.randn(p.shape, generator=generator) * float(std))
    return noisy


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
) -> list[dict[str, Any]]:
    """Return and J of ``policy`` with Gaussian noise of each standard deviation in ``noise_levels`` added
    to its parameters (0 is always included first); writes ``RUN/eval-perturb.json`` (``RUN/eval-<split>-perturb.json`` for a split other than test).

    ``seed`` seeds the parameter noise; the episodes and J trajectories are those of ``split``
    (:func:`~smoothpolicy.evaluation.gym_episode_seed`), the same for every level. ``states``: score J on
    this common state set instead (see :func:`evaluate_gym_policy`).
    """
    base = gym_episode_seed(check_split(split))
    levels = [0.0] + [float(v) for v in noise_levels if float(v) != 0.0]
    rows = []
    for level in levels:
        gen = torch.Generator().manual_seed(seed)
        noisy = perturb_parameters(policy, level, gen) if level > 0 else policy
        res = evaluate_gym_policy(
            noisy, env_id, episodes=episodes, j_trajectories=j_trajectories, seed=base, eps=eps,
            j_steps=j_steps, step_size=step_size, progress=progress, states=states,
        )  # fmt: skip
        rows.append({"noise_std": level, **res})
    record = {"env_id": env_id, "seed": seed, "split": split, "episode_seed": base, "rows": rows}
    atomic_write_json(Path(run_dir) / eval_file_name("perturb", split=split), record)
    return rows


__all__ = ["DEFAULT_J_SPACE", "evaluate_gym_policy", "measure_j", "perturb_check", "perturb_parameters"]
