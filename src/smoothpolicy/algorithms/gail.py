"""GAIL with a TRPO generator, and SPaCIL = GAIL + policy smoothness + cost smoothness.

One iteration (SPaCIL Algorithm 2):

1. sample ``batch_size`` transitions with the current Gaussian policy; the reward of a transition is
   ``r = −c(s, a) = −log D(s, a)`` where ``D`` is the discriminator's probability that ``(s, a)`` came
   from the agent (Eq. 3); ``r = softplus(−logit) > 0``;
2. policy step: TRPO (Eq. 2) on the GAE advantages of that reward, with ``λ1 · R^π`` subtracted from
   the surrogate (Eq. 13): ``R^π = mean_s D_J(π_θ(·|s), π_θ(·|s̃))``, Jeffrey's divergence between the
   Gaussians at ``s`` and at the worst-case ``s̃ ∈ B(s, ε)`` (found by PGD at ``θ_k``; σ fixed at
   ``policy_sigma`` = 1 for the regularizer, so ``D_J = ||μ(s) − μ(s̃)||² / (2σ²)``);
3. cost step: ``disc_updates`` Adam steps on the logistic loss of Eq. 3 (agent label 1, expert label 0)
   plus ``λ2 · R^c`` (Eq. 15): ``R^c = mean |c(s̃, a) − c(s, a)|`` at the worst-case ``s̃ ∈ B(s, ε)`` over
   mixed pairs ``(s, a) = ζ (s_E, a_E) + (1 − ζ)(s_π, a_π)``, ``ζ ~ U[0, 1)`` per pair.

GAIL is ``λ1 = λ2 = 0`` (the regularizers are then skipped, so no work and no random draws are spent
on them). The ε-balls live in the networks' normalized input spaces: the policy's running normalizer
for R^π and J, the discriminator's fixed (expert-statistics) normalizer for R^c.

Randomness: ``seed`` drives initialization, action noise and minibatch order; a second generator
(``seed + 1``) drives everything the regularizers draw (PGD starts, ζ, subsampling), so switching a
regularizer on changes no other random stream.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal

import numpy as np
import torch
import torch.nn.functional as F
from torch import nn

from smoothpolicy.algorithms.trpo import (
    OTHER_ENVS,
    TRPO_PAPER,
    TRPO_QUICK,
    TRPOConfig,
    TRPOHooks,
    TRPOStepInfo,
    check_selection_resets,
    env_family,
    paper_init_,
    resume_check,
    selection_resets,
    snapshot,
    train_with_hooks,
)
from smoothpolicy.config import check, field_defaults
from smoothpolicy.policies import MLP, ControlPolicy, GaussianMLP, load_policy_file
from smoothpolicy.runio import UsageError
from smoothpolicy.runs import RunFolder, eval_file_name
from smoothpolicy.smoothness.divergences import jeffreys

RewardKind = Literal["positive", "logit"]
EvalSplit = Literal["val", "test"]  # smoothpolicy.evaluation.splits.SPLITS

# SPaCIL Table 3: λ1, λ2 and the number of expert trajectories per environment.
TABLE3 = {
    "Reacher": {"lambda1": 0.01, "lambda2": 0.001, "episodes": 50},
    "Hopper": {"lambda1": 0.001, "lambda2": 0.001, "episodes": 6},
    "Walker2d": {"lambda1": 0.001, "lambda2": 0.001, "episodes": 10},
    "HalfCheetah": {"lambda1": 0.01, "lambda2": 0.001, "episodes": 6},
    "Ant": {"lambda1": 0.001, "lambda2": 0.001, "episodes": 15},
}


def table3(env_id: str) -> dict[str, float]:
    """SPaCIL Table 3 row of ``env_id`` (falls back to Hopper's values for other environments)."""
    return TABLE3.get(env_id.split("-")[0], TABLE3["Hopper"])


@dataclass(frozen=True)
class GAILConfig:
    """GAIL / SPaCIL hyperparameters (SPaCIL Appendix B.1, B.3, Table 3).

    Attributes:
        trpo: the generator's TRPO settings (environment, seed, batch, iterations, networks, ...).
        demos: path of the demonstration file (``smoothpolicy demos``).
        lambda1: policy-smoothness strength λ1 (Eq. 13); 0 for GAIL.
        lambda2: cost-smoothness strength λ2 (Eq. 15); 0 for GAIL.
        eps: radius ε of the perturbation ball (paper: 0.01).
        pgd_step: PGD ascent step ν (paper: 0.02).
        pgd_steps: PGD steps of the regularizers (not given in the paper).
        pgd_init_std: standard deviation of the PGD start δ⁰ (per coordinate).
        policy_sigma: the fixed σ of the Gaussians in the policy regularizer (paper: 1).
        reg_batch: states used by each regularizer per iteration (0: all of the batch; else a random
            subset of this size).
        reward: ``positive``: r = −log D_agent = softplus(−logit) (> 0; used here, see docs/SPACIL.md);
            ``logit``: r = log D_E − log D_agent = −logit.
        disc_hidden: hidden widths of the discriminator (paper: 100, 100).
        disc_lr: Adam learning rate of the discriminator (paper: 0.01).
        disc_updates: full-batch Adam steps of the discriminator per iteration.
        final_eval_episodes: episodes of the final evaluation of the best policy (paper: 100).
        final_eval_split: the evaluation split of ``eval-final.json`` (its resets,
            :func:`smoothpolicy.evaluation.gym_episode_seed`): ``test`` (default; reported numbers) or
            ``val`` (choices, docs/TUNING.md). Evaluation only: a resumed run may change it.
        j_trajectories: trajectories (stochastic actions) over which J is measured (paper: 150).
        j_steps: PGD steps of the J estimate.
        bc_epochs: epochs of behaviour cloning of the generator's mean action on the demonstrations
            before the first iteration (0, the default and the paper's: GAIL starts from the random
            initialization). A warm start in the manner of BC-initialized GAIL: the policy's observation
            normalizer first takes the demonstrations' states, then the mean network is fitted by Adam
            (``bc_lr``, minibatches of ``bc_batch``) on the squared error to the demonstrated actions; the
            standard deviation stays at ``trpo.log_std_init``. Its own random stream (``seed + 2``):
            with 0 nothing is drawn and the run is the one without the option.
        bc_lr: Adam learning rate of the warm start.
        bc_batch: minibatch size of the warm start.
    """

    trpo: TRPOConfig = field(default_factory=TRPOConfig)
    demos: str = ""
    lambda1: float = 0.0
    lambda2: float = 0.0
    eps: float = 0.01
    pgd_step: float = 0.02
    pgd_steps: int = 3
    pgd_init_std: float = 0.003
    policy_sigma: float = 1.0
    reg_batch: int = 0
    reward: RewardKind = "positive"
    disc_hidden: tuple[int, ...] = (100, 100)
    disc_lr: float = 0.01
    disc_updates: int = 1
    final_eval_episodes: int = 100
    final_eval_split: EvalSplit = "test"
    j_trajectories: int = 150
    j_steps: int = 10
    bc_epochs: int = 0
    bc_lr: float = 1e-3
    bc_batch: int = 64

    def __post_init__(self) -> None:
        check(
            self,
            nonneg=("lambda1", "lambda2", "pgd_step", "pgd_init_std"),
            positive=("eps", "policy_sigma", "disc_lr", "bc_lr"),
            positive_int=("bc_batch",),
            nonneg_int=(
                "bc_epochs",
                "reg_batch",
                "pgd_steps",
                "disc_updates",
                "final_eval_episodes",
                "j_trajectories",
                "j_steps",
            ),
            widths=("disc_hidden",),
        )

    @property
    def algorithm(self) -> str:
        return "spacil" if (self.lambda1 > 0 or self.lambda2 > 0) else "gail"


# ----------------------------------------------------------------------------------------- presets
# Presets are named config instances (DESIGN.md conventions, 2): one frozen SPaCIL config per preset and
# environment family (trpo.env_family: the Gymnasium id before its version; a family not listed takes the
# row OTHER_ENVS), its generator the TRPO preset's row (trpo.TRPO_QUICK / TRPO_PAPER). GAIL is the same row
# with λ1 = λ2 = 0. A run's config is its row with the environment, seed, demonstrations and options given
# (``dataclasses.replace``), never a dict merged into another.
PRESETS = ("quick", "paper")

# The quick preset's smoothness weights where they differ from Table 3. With our batch-mean terms Table 3's
# λ make λ1·R^π ≈ 1e-7 against a surrogate gain ≈ 0.02 (docs/SPACIL.md), so SPaCIL = GAIL within noise.
# Hopper's λ1 = 3000, λ2 = 1 is the registered rule's choice on the unreported training seeds 10 and 11, val,
# at the quick row's 200 iterations (docs/TUNING.md, "SPaCIL λ on Hopper at 200 iterations": admissible, J
# below (1000, 1)'s on both seeds; (1000, 1) was the choice on seed 10 alone at the former 100 iterations, the
# preset from 2026-12-22 to 12-25).
# HalfCheetah's λ1 = 500, λ2 = 1 is the same rule's choice on the unreported seeds 10 and 11, val, at 200
# iterations (1M steps, `spacil-halfcheetah`'s budget; docs/TUNING.md, "SPaCIL λ on HalfCheetah at 1M steps",
# three screenings): admissible, J below that of (300, 1) (the preset 2026-12-25, 01:35–03:05 UTC) on both
# seeds; Table 3's (0.01, 0.001), λ1 = 100 and 300 were admissible with higher J, λ1 = 1000 was not
# admissible. The quick HalfCheetah row is 200 iterations (below), the budget the weights were screened at.
# Walker2d's λ1 = 3000, λ2 = 1 (Hopper's) is the same rule's choice on the unreported seeds 10 and 11, val, at the
# quick row's 100 iterations (docs/TUNING.md, "SPaCIL λ on Walker2d at the quick budget", 2026-12-25): admissible,
# J below Table 3's on both seeds; Table 3's (0.001, 0.001) was not admissible (return below GAIL's).
QUICK_LAMBDAS = {
    "Hopper": {"lambda1": 3000.0, "lambda2": 1.0},
    "HalfCheetah": {"lambda1": 500.0, "lambda2": 1.0},
    "Walker2d": {"lambda1": 3000.0, "lambda2": 1.0},
}


def _spacil(trpo: TRPOConfig, lambdas: Mapping[str, float]) -> GAILConfig:
    return GAILConfig(trpo=trpo, lambda1=lambdas["lambda1"], lambda2=lambdas["lambda2"])


# paper: TRPO of Appendix B.2 (batch 50000, 500 iterations; Reacher 5000 and 200), λ of Table 3 (a family not
# in Table 3: Hopper's λ, as table3()).
PAPER: MappingProxyType[str, GAILConfig] = MappingProxyType(
    {family: _spacil(TRPO_PAPER[family], table3(family)) for family in (*TABLE3, OTHER_ENVS)}
)
# quick: TRPO quick (batch 5000, γ 0.99) for 100 iterations with the best of 5 evaluation episodes every 5
# iterations kept, λ of QUICK_LAMBDAS where given (Hopper, HalfCheetah, Walker2d) else Table 3. Reacher, Hopper and
# HalfCheetah: 200 iterations (Reacher's is the paper's; at 60 Reacher was not learned, at 100 GAIL's Hopper
# training reached a good policy and lost it on half the seeds; at 100 no HalfCheetah val run's selection had
# reached 0.8 of the expert (best 0.28-0.69 on seeds 10, 11), at 200 three of four had; docs/TUNING.md,
# "HalfCheetah's quick budget"). Reacher also selects as the paper does, every iteration × 20
# episodes (on Reacher 20 episodes are 1000 steps: quick's saving does not apply), on common resets (every
# iterate scored on the same episodes). Each chosen on the unreported seeds 10–13 by a registered rule
# (docs/TUNING.md: "GAIL's Reacher budget, a choice on four seeds", "GAIL's model selection on Reacher", "… on
# common resets, Reacher", "GAIL's discriminator pace on Hopper"). A Hopper GAIL run (1M environment steps)
# took 14 minutes and a Reacher run (1M steps) 12–21 minutes on a shared 2-core machine with one torch thread,
# two at a time, final evaluation included.
QUICK_ITERATIONS = {"Reacher": 200, "Hopper": 200, "HalfCheetah": 200}
# Reacher's generator starts from a behaviour-cloning warm start of its mean (50 epochs on the demonstrations)
# with σ = exp(−2) ≈ 0.135 instead of the paper's random start with σ = 1: the registered rule's choice on
# the unreported seeds 10–13, val (docs/TUNING.md, "GAIL's warm start on Reacher", 2026-12-25: higher on 4 of
# 4, pooled +1.47 [+1.23, +1.73]); from the random start every seed first drifts to a spinning arm for ~100
# iterations and two of the five reported seeds never recovered.
QUICK_WARM_START = {"Reacher": {"bc_epochs": 50, "log_std_init": -2.0}}
QUICK_SELECTION = {"Reacher": {"eval_every": 1, "eval_episodes": 20, "eval_resets": "common"}}


def _quick(family: str) -> GAILConfig:
    warm = QUICK_WARM_START.get(family, {})
    trpo = replace(
        TRPO_QUICK[family],
        iterations=QUICK_ITERATIONS.get(family, 100),
        **QUICK_SELECTION.get(family, {"eval_episodes": 5}),
        **({"log_std_init": warm["log_std_init"]} if warm else {}),
    )
    row = _spacil(trpo, QUICK_LAMBDAS.get(family, table3(family)))
    return replace(row, bc_epochs=warm["bc_epochs"]) if warm else row


QUICK: MappingProxyType[str, GAILConfig] = MappingProxyType(
    {family: _quick(family) for family in (*TABLE3, OTHER_ENVS)}
)
_BY_NAME = {"quick": QUICK, "paper": PAPER}


def gail_preset(
    name: str, env_id: str, *, smooth: bool, demos: str = "", seed: int = 0, **overrides: Any
) -> GAILConfig:
    """The ``quick`` or ``paper`` SPaCIL config (:data:`QUICK`, :data:`PAPER`; the row of ``env_id``'s family)
    for ``env_id`` with generator seed ``seed``, ``demos`` and ``overrides`` (top-level fields); ``smooth=False``
    gives GAIL (λ1 = λ2 = 0), everything else shared. A new frozen instance, validated."""
    if name not in PRESETS:  # TRPO's zoo preset is the expert's only: GAIL/SPaCIL have quick and paper
        raise UsageError(f"--preset must be one of {', '.join(PRESETS)}, got {name!r}.")
    row = _BY_NAME[name][env_family(env_id)]
    trpo = replace(row.trpo, env_id=env_id, seed=seed)
    lambdas = {} if smooth else {"lambda1": 0.0, "lambda2": 0.0}
    return replace(row, **{"trpo": trpo, "demos": demos, **lambdas, **overrides})


# --------------------------------------------------------------------------------------------------
# Discriminator and the cost
# --------------------------------------------------------------------------------------------------


class Discriminator(nn.Module):
    """``(obs, act) -> logit`` of "this pair came from the agent" (Eq. 3); ``D = sigmoid(logit)``.

    Observations are standardized with fixed statistics (those of the expert demonstrations), held as
    buffers. ``forward(obs: (n, obs_dim), act: (n, act_dim)) -> (n,)``; :meth:`logit_normalized` takes
    the already-standardized observation (the space of the cost-smoothness ε-ball).
    """

    def __init__(self, obs_dim: int, act_dim: int, hidden, activation: str, obs_mean, obs_std):
        super().__init__()
        self.net = MLP(obs_dim + act_dim, 1, hidden, activation)
        self.register_buffer("obs_mean", torch.as_tensor(obs_mean, dtype=torch.float32).clone())
        self.register_buffer("obs_std", torch.as_tensor(obs_std, dtype=torch.float32).clone())

    def normalize(self, obs: torch.Tensor) -> torch.Tensor:
        return (obs - self.obs_mean) / self.obs_std

    def logit_normalized(self, obs_n: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        return self.net(torch.cat([obs_n, act], dim=-1)).squeeze(-1)

    def forward(self, obs: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
        return self.logit_normalized(self.normalize(obs), act)


def cost_from_logit(logit: torch.Tensor) -> torch.Tensor:
    """The cost ``c = log D = log sigmoid(logit)`` (SPaCIL Eq. 3, B.1): ``(n,) -> (n,)``."""
    return F.logsigmoid(logit)


def reward_from_logit(logit: torch.Tensor, kind: RewardKind) -> torch.Tensor:
    """The generator's reward: ``positive`` ``−c = softplus(−logit)``; ``logit`` ``−logit``."""
    return F.softplus(-logit) if kind == "positive" else -logit


def discriminator_loss(disc: Discriminator, agent_obs, agent_act, expert_obs, expert_act) -> torch.Tensor:
    """Negative of Eq. 3's objective: ``BCE(D(agent), 1) + BCE(D(expert), 0)``, each a batch mean."""
    la = disc(agent_obs, agent_act)
    le = disc(expert_obs, expert_act)
    return F.binary_cross_entropy_with_logits(la, torch.ones_like(la)) + F.binary_cross_entropy_with_logits(
        le, torch.zeros_like(le)
    )


def mixed_pairs(
    agent_obs_n: torch.Tensor,
    agent_act: torch.Tensor,
    expert_obs_n: torch.Tensor,
    expert_act: torch.Tensor,
    n: int,
    generator: torch.Generator,
) -> tuple[torch.Tensor, torch.Tensor]:
    """``n`` mixed pairs ``ζ (s_E, a_E) + (1 − ζ)(s_π, a_π)``, ``ζ ~ U[0, 1)`` per pair, from random
    agent and expert rows (SPaCIL §4.2): ``-> (n, obs_dim), (n, act_dim)``."""
    ia = torch.randint(agent_obs_n.shape[0], (n,), generator=generator)
    ie = torch.randint(expert_obs_n.shape[0], (n,), generator=generator)
    zeta = torch.rand((n, 1), generator=generator)
    obs = zeta * expert_obs_n[ie] + (1 - zeta) * agent_obs_n[ia]
    act = zeta * expert_act[ie] + (1 - zeta) * agent_act[ia]
    return obs, act


def cost_smoothness(
    disc: Discriminator, obs_n: torch.Tensor, act: torch.Tensor, cfg: GAILConfig, generator: torch.Generator
) -> torch.Tensor:
    """``R^c`` (Eq. 14): ``mean |c(s̃, a) − c(s, a)|`` at the PGD worst case ``s̃ ∈ B(s, ε)`` (a fixed)."""
    from smoothpolicy.smoothness import SmoothnessRegularizer

    reg = SmoothnessRegularizer(
        "ar",
        eps=cfg.eps,
        steps=cfg.pgd_steps,
        step_size=cfg.pgd_step,
        init_std=cfg.pgd_init_std,
        divergence="abs",
    )
    return reg(lambda s: cost_from_logit(disc.logit_normalized(s, act)), obs_n, generator)


def policy_smoothness_term(
    net: GaussianMLP, feats: torch.Tensor, cfg: GAILConfig, generator: torch.Generator
) -> tuple[torch.Tensor, torch.Tensor]:
    """The worst-case perturbations of ``feats: (m, obs_dim)`` for ``R^π`` (Eq. 12), found at the current
    parameters: ``-> (feats, δ)``; ``R^π(θ) = mean D_J(N(μ_θ(s), σ²), N(μ_θ(s + δ), σ²))``."""
    from smoothpolicy.smoothness import worst_case_perturbation

    sigma = cfg.policy_sigma
    delta = worst_case_perturbation(
        net,
        feats,
        eps=cfg.eps,
        steps=cfg.pgd_steps,
        step_size=cfg.pgd_step,
        init_std=cfg.pgd_init_std,
        divergence=lambda p, q: jeffreys(p, q, sigma),
        generator=generator,
    )
    return feats, delta


def policy_smoothness(
    net: GaussianMLP, feats: torch.Tensor, delta: torch.Tensor, sigma: float
) -> torch.Tensor:
    """``R^π`` at fixed ``δ``: ``mean_s D_J(N(μ(s), σ²) || N(μ(s + δ), σ²))`` (differentiable in θ)."""
    return jeffreys(net(feats), net(feats + delta), sigma).mean()


def _subsample(n: int, m: int, generator: torch.Generator) -> torch.Tensor | None:
    return None if m <= 0 or m >= n else torch.randperm(n, generator=generator)[:m]


# --------------------------------------------------------------------------------------------------
# Evaluation
# --------------------------------------------------------------------------------------------------


def measure_j(
    policy: ControlPolicy, states: np.ndarray, cfg: GAILConfig, generator: torch.Generator
) -> float:
    """J (Eq. 17) of the mean network at ``states`` (:func:`smoothpolicy.evaluation.gym.measure_j`)."""
    from smoothpolicy.evaluation.gym import measure_j as measure

    return measure(
        policy, states, eps=cfg.eps, steps=cfg.j_steps, step_size=cfg.pgd_step, generator=generator
    )


def evaluate_policy(
    policy: ControlPolicy,
    env_id: str,
    *,
    episodes: int,
    j_trajectories: int,
    seed: int,
    cfg: GAILConfig,
    progress: bool = False,
) -> dict[str, Any]:
    """Return and J of ``policy`` with ``cfg``'s J settings (:func:`smoothpolicy.evaluation.gym.evaluate_gym_policy`)."""
    from smoothpolicy.evaluation.gym import evaluate_gym_policy

    return evaluate_gym_policy(policy, env_id, episodes=episodes, j_trajectories=j_trajectories, seed=seed,
                               eps=cfg.eps, j_steps=cfg.j_steps, step_size=cfg.pgd_step, progress=progress)  # fmt: skip


# --------------------------------------------------------------------------------------------------
# Training
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class GAILMetrics:
    """What GAIL/SPaCIL adds to TRPO's record of an iteration (written beside its fields in metrics.jsonl)."""

    gail_reward: float
    disc_loss: float
    disc_acc_agent: float
    disc_acc_expert: float
    policy_reg: float
    cost_reg: float


def load_demonstrations(cfg: GAILConfig):
    """The demonstration file of ``cfg``, checked against the environment (raises :class:`UsageError`)."""
    from smoothpolicy.datasets import DemonstrationDataset

    if not cfg.demos:
        raise UsageError("--demos is required: give a demonstration file written by `smoothpolicy demos`.")
    demos = DemonstrationDataset.load(cfg.demos)
    if demos.env_id != cfg.trpo.env_id:
        raise UsageError(
            f"--demos {cfg.demos!r} holds {demos.env_id!r} demonstrations but --env is {cfg.trpo.env_id!r}."
        )
    return demos


def bc_warm_start(
    policy: ControlPolicy, obs: torch.Tensor, act: torch.Tensor, cfg: GAILConfig
) -> tuple[float, float]:
    """Behaviour cloning of ``policy``'s mean action on the demonstrations ``obs: (m, obs_dim)``, ``act:
    (m, act_dim)`` (:attr:`GAILConfig.bc_epochs`): the normalizer (if any) takes ``obs`` first, then
    ``bc_epochs`` epochs of Adam on the mean squared error in minibatches of ``bc_batch``, drawn from a
    generator seeded ``trpo.seed + 2``. The log standard deviation is not trained. Returns the mean squared
    error before and after (the first iteration's record holds them: ``bc_mse_before``, ``bc_mse_after``).
    Raises ``RuntimeError`` if a minibatch's loss is not finite."""
    if policy.normalizer is not None:
        policy.normalizer.update(obs.double())
    net = policy.net
    params = [p for n, p in net.named_parameters() if n != "log_std"]
    opt = torch.optim.Adam(params, lr=cfg.bc_lr)
    gen = torch.Generator().manual_seed(cfg.trpo.seed + 2)

    def mse() -> float:
        with torch.no_grad():
            return float(((net(policy.features(obs)) - act) ** 2).mean())

    before, m = mse(), obs.shape[0]
    for _ in range(cfg.bc_epochs):
        perm = torch.randperm(m, generator=gen)
        for i in range(0, m, cfg.bc_batch):
            idx = perm[i : i + cfg.bc_batch]
            loss = ((net(policy.features(obs[idx])) - act[idx]) ** 2).mean()
            if not torch.isfinite(loss):
                raise RuntimeError(f"the behaviour-cloning warm start's loss is {float(loss)}.")
            opt.zero_grad()
            loss.backward()
            opt.step()
    return before, mse()


class GAILHooks(TRPOHooks):
    """GAIL/SPaCIL as TRPO hooks: the discriminator's reward (Eq. 3), ``λ1 · R^π`` as the extra policy loss
    (Eq. 13) and the discriminator step with ``λ2 · R^c`` (Eq. 15) after the update.

    Args:
        cfg: the GAIL/SPaCIL settings.
        expert_obs, expert_act: ``(m, obs_dim)``, ``(m, act_dim)`` demonstrations.
    """

    def __init__(self, cfg: GAILConfig, expert_obs: torch.Tensor, expert_act: torch.Tensor):
        self.cfg = cfg
        self.expert_obs, self.expert_act = expert_obs, expert_act
        self.reg_gen = torch.Generator().manual_seed(cfg.trpo.seed + 1)
        self._reward = np.zeros(0)
        self.bc_loss: tuple[float, float] | None = None

    def setup(self, policy: ControlPolicy, value: MLP, generator: torch.Generator) -> None:
        cfg, obs = self.cfg, self.expert_obs
        self.disc = Discriminator(
            obs.shape[1], self.expert_act.shape[1], cfg.disc_hidden, cfg.trpo.activation,
            obs.mean(0), obs.std(0).clamp_min(1e-3),
        )  # fmt: skip
        paper_init_(self.disc.net, generator)
        self.disc_opt = torch.optim.Adam(self.disc.parameters(), lr=cfg.disc_lr)
        self.expert_obs_n = self.disc.normalize(obs)
        if cfg.bc_epochs > 0:  # on resume the checkpoint's policy replaces this one
            self.bc_loss = bc_warm_start(policy, obs, self.expert_act, cfg)

    def reward(self, batch: Any, obs: torch.Tensor) -> np.ndarray:
        """1. the reward of the current cost (discriminator)."""
        act_env = torch.as_tensor(batch.act_env, dtype=torch.float32)
        self._reward = reward_from_logit(self.disc(obs, act_env), self.cfg.reward).double().numpy()
        return self._reward

    def extra_loss(self, net: GaussianMLP, feats: torch.Tensor):
        """2. smooth policy update (Eq. 13): ``λ1 · R^π`` at perturbations found at the current θ."""
        cfg = self.cfg
        if not cfg.lambda1 > 0:
            return None
        idx = _subsample(feats.shape[0], cfg.reg_batch, self.reg_gen)
        x, delta = policy_smoothness_term(net, feats if idx is None else feats[idx], cfg, self.reg_gen)

        def loss(n: GaussianMLP, _f: torch.Tensor) -> torch.Tensor:
            return cfg.lambda1 * policy_smoothness(n, x, delta, cfg.policy_sigma)

        return loss

    def after_update(self, batch: Any, obs: torch.Tensor, step: TRPOStepInfo) -> dict[str, float]:
        """3. smooth cost update (Eq. 15): ``disc_updates`` Adam steps of the discriminator."""
        cfg, disc = self.cfg, self.disc
        act_env = torch.as_tensor(batch.act_env, dtype=torch.float32)
        disc_loss, cost_reg = math.nan, 0.0
        obs_n = disc.normalize(obs)
        for _ in range(cfg.disc_updates):
            loss = discriminator_loss(disc, obs, act_env, self.expert_obs, self.expert_act)
            disc_loss = float(loss.detach())
            if cfg.lambda2 > 0:
                n_mix = cfg.reg_batch if cfg.reg_batch > 0 else max(self.expert_obs.shape[0], obs.shape[0])
                mix_obs, mix_act = mixed_pairs(
                    obs_n, act_env, self.expert_obs_n, self.expert_act, n_mix, self.reg_gen
                )
                r_c = cost_smoothness(disc, mix_obs, mix_act, cfg, self.reg_gen)
                cost_reg = float(r_c.detach())
                loss = loss + cfg.lambda2 * r_c
            self.disc_opt.zero_grad()
            loss.backward()
            self.disc_opt.step()
        with torch.no_grad():
            acc_agent = float((disc(obs, act_env) > 0).float().mean())
            acc_expert = float((disc(self.expert_obs, self.expert_act) < 0).float().mean())
        record = asdict(
            GAILMetrics(
                gail_reward=float(self._reward.mean()),
                disc_loss=disc_loss,
                disc_acc_agent=acc_agent,
                disc_acc_expert=acc_expert,
                policy_reg=step.extra_before / cfg.lambda1 if cfg.lambda1 > 0 else 0.0,
                cost_reg=cost_reg,
            )
        )
        if self.bc_loss is not None:  # the warm start's errors, in the first iteration's record
            record["bc_mse_before"], record["bc_mse_after"] = self.bc_loss
            self.bc_loss = None
        return record

    def state_dict(self) -> dict[str, Any]:
        return {
            "disc": snapshot(self.disc),
            "disc_opt": self.disc_opt.state_dict(),
            "reg_generator": self.reg_gen.get_state(),
        }

    def load_state_dict(self, state) -> None:
        self.bc_loss = None  # a resumed run continues the checkpoint's policy: no warm start to record
        self.disc.load_state_dict(state["disc"])
        self.disc_opt.load_state_dict(state["disc_opt"])
        self.reg_gen.set_state(state["reg_generator"])


# GAIL fields added after runs were made, with the default that keeps those runs' behaviour: a saved config
# without one stands for the default (the warm start: off).
_LATER_FIELDS = ("bc_epochs", "bc_lr", "bc_batch")


def _resume_check(saved: dict[str, Any], now: dict[str, Any]) -> list[str]:
    """TRPO's resume check, also ignoring ``final_eval_split`` (evaluation only; runs from before it existed
    have none); a field of :data:`_LATER_FIELDS` missing from ``saved`` stands for its default."""
    defaults = field_defaults(GAILConfig)
    saved = {**{k: defaults[k] for k in _LATER_FIELDS}, **saved}
    return [k for k in resume_check(saved, now) if k != "final_eval_split"]


def final_evaluation(cfg: GAILConfig, run: RunFolder, *, progress: bool = True) -> Path:
    """The paper's evaluation of ``policy.pt`` (return over ``final_eval_episodes``, J over ``j_trajectories``)
    on the resets of ``cfg.final_eval_split``, written to ``eval-final.json`` (test) or
    ``eval-val-final.json`` (val; :func:`smoothpolicy.runs.eval_file_name`, as every split's file), with its
    ``split`` and the resets the choice of ``policy.pt`` used (:func:`~smoothpolicy.algorithms.trpo.selection_resets`, disjoint from both
    splits: :func:`~smoothpolicy.algorithms.trpo.check_selection_resets`). Nothing is chosen from it. Returns the file."""
    from smoothpolicy.evaluation.splits import check_split, gym_episode_seed

    tc, split = cfg.trpo, check_split(cfg.final_eval_split)
    best = load_policy_file(run.policy_file())
    summary = evaluate_policy(best, tc.env_id, episodes=cfg.final_eval_episodes,
                              j_trajectories=cfg.j_trajectories, seed=gym_episode_seed(split), cfg=cfg,
                              progress=progress)  # fmt: skip
    summary.update(algorithm=cfg.algorithm, env_id=tc.env_id, seed=tc.seed, iterations=tc.iterations,
                   split=split, selection_resets=list(selection_resets(tc)))  # fmt: skip
    name = eval_file_name("final", split=split)
    run.write_json(name, summary)
    return run.path / name


def train(
    cfg: GAILConfig,
    out: str | Path,
    *,
    resume: bool = False,
    progress: bool = True,
    preset: str | None = None,
) -> Path:
    """Train GAIL (λ1 = λ2 = 0) or SPaCIL on the demonstrations ``cfg.demos``; write the run folder ``out``.

    TRPO's loop (:func:`~smoothpolicy.algorithms.trpo.train_with_hooks`) with :class:`GAILHooks`.
    ``policy.pt`` is the policy with the best mean-action return on the separate evaluation environment;
    at the end it is evaluated as in the paper (:func:`final_evaluation`: ``eval-final.json`` on the test split,
    ``eval-val-final.json`` with ``final_eval_split="val"``). The environment's own reward is
    logged but never used for learning. ``preset`` and the device (the CPU) go into ``config.json``.
    """
    from smoothpolicy.sim.gym_utils import env_info

    tc = cfg.trpo
    check_selection_resets(tc)  # before anything is read or written
    demos = load_demonstrations(cfg)
    info = env_info(tc.env_id)
    if (demos.obs_dim, demos.act_dim) != (info.obs_dim, info.act_dim):
        raise UsageError(
            f"--demos {cfg.demos!r} has obs/act sizes {demos.obs_dim}/{demos.act_dim}, but {tc.env_id} has "
            f"{info.obs_dim}/{info.act_dim}."
        )
    meta = {"device": "cpu", **({} if resume else {"preset": preset})}  # a resumed run keeps its preset
    run = RunFolder(out, cfg.algorithm, asdict(cfg), resume=resume, check=_resume_check, meta=meta)
    hooks = GAILHooks(
        cfg,
        torch.as_tensor(demos.observations, dtype=torch.float32),
        torch.as_tensor(demos.actions, dtype=torch.float32),
    )
    train_with_hooks(tc, run, hooks, resume=resume, progress=progress)
    if cfg.final_eval_episodes > 0:
        final_evaluation(cfg, run, progress=progress)
    return run.path
