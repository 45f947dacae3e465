"""Trust region policy optimization (TRPO, SPaCIL Eq. 2 and, with an extra term, Eq. 13).

The policy is a Gaussian MLP (400-300 tanh, state-independent log-std) behind a running observation
normalizer (inside the saved :class:`~smoothpolicy.policies.ControlPolicy`, so ``load_policy`` maps raw
observations to mean actions); the value network is a 100-100 tanh MLP on the same normalized input.
One iteration: sample ``batch_size`` transitions, fold their observations into the normalizer (after the
batch, or step by step while sampling: ``normalizer_update``), GAE, then a natural-gradient step (conjugate gradient on Fisher-vector products with damping) scaled to the
KL bound and a backtracking line search that keeps the KL under ``max_kl`` and improves the objective,
then Adam epochs on the value network.

Our defaults follow the paper (the KL of Eq. 2 is the joint Gaussian's); :data:`SB3_MATCHING` /
:func:`sb3_matching` are the options under which one update equals sb3-contrib's ``TRPO.train()``
(tests/algorithms/test_trpo_parity.py): above all its KL is averaged over the action dimensions, so its
``target_kl`` allows act_dim × as much joint KL (docs/BENCHMARKS.md, "TRPO parity").

``trpo_step`` accepts ``extra_loss(net, feats) -> scalar``, a differentiable term subtracted from the
surrogate (SPaCIL's λ1 · policy smoothness); the line search checks the full objective.

The pure functions (``conjugate_gradient``, ``fisher_vector_product``, ``gae``, ``gaussian_kl``) carry
their shapes in the docstring. :func:`train_with_hooks` is the one loop and reads top to bottom; a
:class:`TRPOHooks` changes it at three seams — the reward the generator learns from, an extra policy
loss, a step after the update (plus its own modules' setup and checkpoint state). Plain TRPO
(:func:`train`, also the expert trainer) is the base hooks; GAIL/SPaCIL (``gail.py``) is another set of
hooks, never a copy of the loop. The run folder is a :class:`smoothpolicy.runs.RunFolder`.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable, Mapping
from dataclasses import asdict, dataclass, field, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal

import numpy as np
import torch
from torch import nn

from smoothpolicy.config import Presets, check, field_defaults
from smoothpolicy.policies import MLP, ControlPolicy, GaussianMLP, make_policy, save_policy
from smoothpolicy.runio import UsageError
from smoothpolicy.runs import RunFolder, same_config_except

# --------------------------------------------------------------------------------------------------
# Configuration
# --------------------------------------------------------------------------------------------------


@dataclass(frozen=True)
class TRPOConfig:
    """TRPO hyperparameters (SPaCIL Appendix B.1–B.2).

    Attributes:
        env_id: Gymnasium environment id.
        seed: seeds the network initialization, the environments and the action noise.
        iterations: number of TRPO iterations.
        batch_size: environment steps sampled per iteration (paper: 50000, Reacher 5000).
        num_envs: environment copies stepped together during sampling (a speed knob only).
        gamma: discount factor γ (paper: 0.995, Reacher 0.99).
        gae_lambda: GAE parameter τ (paper: Reacher 0.95, Hopper/Walker2d 0.99, others 0.97).
        max_kl: the KL bound δ of Eq. 2 (paper: 0.01).
        damping: added to the Fisher matrix in the conjugate gradient (paper: 0.01).
        cg_iters: conjugate-gradient iterations.
        line_search_steps: backtracking steps of the line search.
        line_search_shrink: step shrink factor per backtracking step.
        normalize_advantage: standardize the advantages of a batch.
        policy_hidden: hidden widths of the policy mean network (paper: 400, 300).
        value_hidden: hidden widths of the value network (paper: 100, 100).
        activation: hidden activation of all networks (paper: tanh).
        log_std_init: initial log standard deviation of the Gaussian policy.
        normalize_obs: keep a running observation normalizer in front of policy and value networks.
        normalize_reward: divide the reward the update learns from (the hooks' reward: the environment's
            for plain TRPO, the discriminator's for GAIL/SPaCIL) by the running standard deviation of each
            copy's discounted return, clipped to ±10 (:class:`RewardScaler`, sb3's ``VecNormalize``
            reward rule; rl-baselines3-zoo's ``normalize: true``). Reported returns stay raw.
        normalizer_update: when the normalizer takes in a batch's observations: ``"after_sampling"``
            folds the whole batch in after sampling and updates policy and value on the batch normalized
            with the new statistics (so the policy of the step is not quite the one that sampled);
            ``"while_sampling"`` folds each step's observations in before the policy acts on them and
            updates on the observations normalized as the policy saw them (sb3's ``VecNormalize``),
            bootstrapping with each next observation as the policy sees it one step later
            (:func:`seen_next_features`; before that fix, with the end-of-batch statistics).
        init: network initialization: ``"paper"`` (B.1.1: U(±1/√fan_in), last layer ×0.1 with zero
            bias), ``"uniform"`` (U(±1/√fan_in) everywhere: PyTorch's ``nn.Linear`` initialization, i.e.
            sb3-contrib with ``ortho_init=False``), ``"orthogonal"`` (SB3's ``ortho_init=True``:
            orthogonal weights with gain √2 in hidden layers, 0.01 on the policy output, 1 on the value
            output, zero biases).
        kl_over_actions: how the KL of the bound (and of the Fisher) treats the action dimensions:
            ``"sum"`` the KL of the joint diagonal Gaussian (TRPO's and the paper's), ``"mean"`` averaged
            over the dimensions (sb3-contrib: its ``target_kl`` bounds KL / act_dim, so on Hopper's 3
            actions it allows 3 × ``max_kl`` of joint KL); ``"mean"`` with ``max_kl``, ``damping`` equals
            ``"sum"`` with ``act_dim`` × both.
        line_search_kl: the KL the line search bounds: ``"old_new"`` KL(π_old ‖ π_new), ``"new_old"``
            KL(π_new ‖ π_old) (sb3-contrib); the natural-gradient step is the same (both have the Fisher
            as Hessian).
        value_lr: Adam learning rate of the value network (paper: 1e-3).
        value_epochs: passes over the batch per iteration for the value network.
        value_minibatch: minibatch size of the value network's Adam steps.
        value_adam_eps: Adam's ε of the value network (1e-8 is PyTorch's own; SB3's policies use 1e-5).
        eval_every: evaluate the mean action on a separate environment every this many iterations.
        eval_episodes: episodes per evaluation (the best evaluated policy is kept as ``policy.pt``).
        eval_resets: the resets of those evaluations: ``"per_iteration"`` gives every evaluation its own
            (10⁶ + 1000 · iteration + k; the selection then compares iterates on different episodes),
            ``"common"`` scores every evaluated iterate on the same ones (10⁶ + k: common random numbers, so
            two iterates' scores differ by the policies alone).
    """

    env_id: str = "Hopper-v5"
    seed: int = 0
    iterations: int = 200
    batch_size: int = 5000
    num_envs: int = 8
    gamma: float = 0.99
    gae_lambda: float = 0.97
    max_kl: float = 0.01
    damping: float = 0.01
    cg_iters: int = 10
    line_search_steps: int = 10
    line_search_shrink: float = 0.8
    normalize_advantage: bool = True
    policy_hidden: tuple[int, ...] = (400, 300)
    value_hidden: tuple[int, ...] = (100, 100)
    activation: str = "tanh"
    log_std_init: float = 0.0
    normalize_obs: bool = True
    normalize_reward: bool = False
    normalizer_update: Literal["after_sampling", "while_sampling"] = "after_sampling"
    init: Literal["paper", "uniform", "orthogonal"] = "paper"
    kl_over_actions: Literal["sum", "mean"] = "sum"
    line_search_kl: Literal["old_new", "new_old"] = "old_new"
    value_lr: float = 1e-3
    value_epochs: int = 10
    value_minibatch: int = 256
    value_adam_eps: float = 1e-8
    eval_every: int = 5
    eval_episodes: int = 10
    eval_resets: Literal["per_iteration", "common"] = "per_iteration"

    def __post_init__(self) -> None:
        check(
            self,
            positive_int="iterations batch_size num_envs cg_iters line_search_steps value_epochs "
            "value_minibatch eval_every eval_episodes".split(),
            positive=("max_kl", "value_lr", "value_adam_eps"),
            unit=("gamma", "gae_lambda", "line_search_shrink"),
            nonneg=("damping",),
            widths=("policy_hidden", "value_hidden"),
        )


# ----------------------------------------------------------------------------------------- presets
# Presets are named config instances (DESIGN.md conventions, 2): one frozen TRPOConfig per preset and
# environment family (the Gymnasium id before its version: ``Hopper`` for ``Hopper-v5``), written out where
# it differs from the defaults; a family not listed takes the row :data:`OTHER_ENVS`. A run's config is its
# row with the environment asked for and the options given (``dataclasses.replace``), never a dict merged
# into another. The rows' ``env_id`` is the family's v5 id (the other row's the default's).
OTHER_ENVS = "*"  # the key of the row of every environment family not listed
# SPaCIL Appendix B.2: batch 50000, 500 iterations (Reacher 5000 and 200), γ 0.995 (Reacher 0.99), τ 0.99 for
# Hopper/Walker2d (Reacher 0.95, the others 0.97), evaluation on 20 episodes after every iteration.
TRPO_PAPER: MappingProxyType[str, TRPOConfig] = MappingProxyType({
    "Reacher": TRPOConfig(env_id="Reacher-v5", iterations=200, batch_size=5000, gamma=0.99, gae_lambda=0.95,
                          eval_every=1, eval_episodes=20),
    "Hopper": TRPOConfig(env_id="Hopper-v5", iterations=500, batch_size=50000, gamma=0.995, gae_lambda=0.99,
                         eval_every=1, eval_episodes=20),
    "Walker2d": TRPOConfig(env_id="Walker2d-v5", iterations=500, batch_size=50000, gamma=0.995, gae_lambda=0.99,
                           eval_every=1, eval_episodes=20),
    "HalfCheetah": TRPOConfig(env_id="HalfCheetah-v5", iterations=500, batch_size=50000, gamma=0.995,
                              gae_lambda=0.97, eval_every=1, eval_episodes=20),
    "Ant": TRPOConfig(env_id="Ant-v5", iterations=500, batch_size=50000, gamma=0.995, gae_lambda=0.97,
                      eval_every=1, eval_episodes=20),
    OTHER_ENVS: TRPOConfig(iterations=500, batch_size=50000, gamma=0.995, gae_lambda=0.97, eval_every=1,
                           eval_episodes=20),
})  # fmt: skip
# quick: batch 5000, γ = 0.99, the paper's τ capped at 0.97 (so Reacher 0.95, the others 0.97), 200 iterations
# (Reacher 100): minutes on 2 cores. Only Reacher differs from the defaults.
TRPO_QUICK: MappingProxyType[str, TRPOConfig] = MappingProxyType({
    "Reacher": TRPOConfig(env_id="Reacher-v5", iterations=100, batch_size=5000, gamma=0.99, gae_lambda=0.95),
    "Hopper": TRPOConfig(env_id="Hopper-v5", iterations=200, batch_size=5000, gamma=0.99, gae_lambda=0.97),
    "Walker2d": TRPOConfig(env_id="Walker2d-v5", iterations=200, batch_size=5000, gamma=0.99, gae_lambda=0.97),
    "HalfCheetah": TRPOConfig(env_id="HalfCheetah-v5", iterations=200, batch_size=5000, gamma=0.99,
                              gae_lambda=0.97),
    "Ant": TRPOConfig(env_id="Ant-v5", iterations=200, batch_size=5000, gamma=0.99, gae_lambda=0.97),
    OTHER_ENVS: TRPOConfig(iterations=200, batch_size=5000, gamma=0.99, gae_lambda=0.97),
})  # fmt: skip


def env_family(env_id: str) -> str:
    """The preset tables' key of ``env_id``: its name before the version (``Hopper-v5`` → ``Hopper``) where a
    table has that row, else :data:`OTHER_ENVS`."""
    family = env_id.split("-")[0]
    return family if family in TRPO_PAPER else OTHER_ENVS


def _row(table: Mapping[str, TRPOConfig], env_id: str, overrides: Mapping[str, Any]) -> TRPOConfig:
    """The row of ``env_id``'s family in ``table`` for ``env_id``, with ``overrides`` (a new frozen instance,
    validated by its ``__post_init__``)."""
    return replace(table[env_family(env_id)], env_id=env_id, **overrides)


TRPO_PRESETS = Presets(
    "TRPO",
    quick=lambda env_id="Hopper-v5", **overrides: _row(TRPO_QUICK, env_id, overrides),
    paper=lambda env_id="Hopper-v5", **overrides: _row(TRPO_PAPER, env_id, overrides),
    zoo=lambda env_id="Hopper-v5", **overrides: _row(TRPO_ZOO, env_id, overrides),  # below SB3_MATCHING
)


def trpo_preset(name: str, env_id: str = "Hopper-v5", **overrides: Any) -> TRPOConfig:
    """The named TRPO preset (:data:`TRPO_PRESETS`: ``quick`` = :data:`TRPO_QUICK`, ``paper`` =
    :data:`TRPO_PAPER`, ``zoo`` = :data:`TRPO_ZOO`, the row of ``env_id``'s family) for ``env_id`` with
    ``overrides``."""
    return TRPO_PRESETS(name, env_id=env_id, **overrides)


# The preset of an expert when none is named (``smoothpolicy expert``, ``experts.expert_config``): ``zoo``,
# since 2026-12-22. Measured (docs/BENCHMARKS.md): at 300k Hopper steps, 3 seeds, zoo reaches 1.20x
# [0.95, 1.99] of sb3-contrib's TRPO with rl-baselines3-zoo's row (no significant difference), quick 0.31x
# [0.23, 0.51]; over 5 seeds (2 fresh) 0.98x [0.71, 1.30], Walker2d 5 seeds 1.20x [0.81, 1.92]: on par, not
# better. GAIL's and SPaCIL's generator keeps ``quick`` (zoo normalizes the environment's reward, which
# GAIL replaces), and the committed experts of the SPaCIL results name ``--preset quick``.
EXPERT_PRESET = "zoo"


# --------------------------------------------------------------------------------------------------
# Networks (SPaCIL B.1.1 initialization)
# --------------------------------------------------------------------------------------------------


def sb3_reference(cfg: TRPOConfig, seed: int | None = None) -> tuple[Any, Any]:
    """sb3-contrib's TRPO with the hyperparameters of ``cfg`` (the reference our TRPO is compared with):
    same batch over the same number of environment copies, GAE, CG, line search, critic updates, KL bound,
    tanh networks and initial log-std, observation normalization (``VecNormalize``; rewards scaled with
    ``cfg.gamma`` only where ``cfg.normalize_reward``), SB3's orthogonal init where ``cfg.init`` is
    ``"orthogonal"`` (else ``ortho_init=False``, PyTorch's default).

    Returns:
        ``(model, vec_env)``; train with ``model.learn(total_timesteps=...)``.
    """
    from sb3_contrib import TRPO
    from stable_baselines3.common.env_util import make_vec_env
    from stable_baselines3.common.vec_env import VecNormalize

    seed = cfg.seed if seed is None else seed
    env = VecNormalize(
        make_vec_env(cfg.env_id, n_envs=cfg.num_envs, seed=seed),
        norm_reward=cfg.normalize_reward,
        gamma=cfg.gamma,
    )
    model = TRPO(
        "MlpPolicy",
        env,
        learning_rate=cfg.value_lr,
        n_steps=cfg.batch_size // cfg.num_envs,
        batch_size=cfg.value_minibatch,
        gamma=cfg.gamma,
        gae_lambda=cfg.gae_lambda,
        cg_max_steps=cfg.cg_iters,
        cg_damping=cfg.damping,
        line_search_shrinking_factor=cfg.line_search_shrink,
        line_search_max_iter=cfg.line_search_steps,
        n_critic_updates=cfg.value_epochs,
        target_kl=cfg.max_kl,
        policy_kwargs=dict(
            net_arch=dict(pi=list(cfg.policy_hidden), vf=list(cfg.value_hidden)),
            activation_fn=torch.nn.Tanh,
            log_std_init=cfg.log_std_init,
            ortho_init=cfg.init == "orthogonal",
        ),
        seed=seed,
        device="cpu",
    )
    return model, env


# The options under which our TRPO's update is sb3-contrib's (tests/algorithms/test_trpo_parity.py checks
# one update against its ``train()``); ``init="uniform"`` is :func:`sb3_reference`'s ``ortho_init=False``.
SB3_MATCHING: dict[str, Any] = {
    "kl_over_actions": "mean",
    "line_search_kl": "new_old",
    "normalizer_update": "while_sampling",
    "init": "uniform",
    "value_adam_eps": 1e-5,
}


def sb3_matching(cfg: TRPOConfig) -> TRPOConfig:
    """``cfg`` with :data:`SB3_MATCHING`: the same update as :func:`sb3_reference` (up to the random streams
    and the conjugate gradient's 1e-4 · N(0, I) start)."""
    return replace(cfg, **SB3_MATCHING)


# zoo: rl-baselines3-zoo's tuned TRPO row for the MuJoCo tasks (hyperparams/trpo.yml, "Hopper-v4",
# "Walker2d-v4", "Ant-v4"; "HalfCheetah-v4" with target_kl 0.04) on our loop with sb3-contrib's update
# (SB3_MATCHING, SB3's orthogonal init) and sb3's reward scaling: 2 copies × 1024 steps, γ 0.99, λ 0.95,
# CG 25 / damping 0.1, critic 20 epochs × 128 at 1e-3, SB3's default 64-64 tanh networks, observation and
# reward normalization, 1M steps (489 iterations). The zoo has no MuJoCo Reacher row: Reacher and every
# other family take the MuJoCo row.
_ZOO_MUJOCO = dict(
    iterations=489,
    batch_size=2048,
    num_envs=2,
    gamma=0.99,
    gae_lambda=0.95,
    cg_iters=25,
    damping=0.1,
    value_epochs=20,
    value_minibatch=128,
    value_lr=1e-3,
    policy_hidden=(64, 64),
    value_hidden=(64, 64),
    normalize_reward=True,
    eval_every=12,
    **{**SB3_MATCHING, "init": "orthogonal"},
)
TRPO_ZOO: MappingProxyType[str, TRPOConfig] = MappingProxyType({
    **{f: TRPOConfig(env_id=f"{f}-v5", **_ZOO_MUJOCO) for f in ("Reacher", "Hopper", "Walker2d", "Ant")},
    "HalfCheetah": TRPOConfig(env_id="HalfCheetah-v5", **{**_ZOO_MUJOCO, "max_kl": 0.04}),
    OTHER_ENVS: TRPOConfig(**_ZOO_MUJOCO),
})  # fmt: skip


def paper_init_(mlp: MLP, generator: torch.Generator) -> MLP:
    """SPaCIL B.1.1: every weight and bias ~ U(-k, k) with k = 1/sqrt(fan_in); the last layer has
    zero bias and its weights multiplied by 0.1. In place; returns ``mlp``."""
    linears = [m for m in mlp.modules() if isinstance(m, nn.Linear)]
    with torch.no_grad():
        for layer in linears:
            k = 1.0 / math.sqrt(layer.in_features)
            layer.weight.copy_((torch.rand(layer.weight.shape, generator=generator) * 2 - 1) * k)
            layer.bias.copy_((torch.rand(layer.bias.shape, generator=generator) * 2 - 1) * k)
        linears[-1].weight.mul_(0.1)
        linears[-1].bias.zero_()
    return mlp


def uniform_init_(mlp: MLP, generator: torch.Generator) -> MLP:
    """Every weight and bias ~ U(-k, k) with k = 1/sqrt(fan_in): the distribution of PyTorch's default
    ``nn.Linear`` initialization (what sb3-contrib's policies get with ``ortho_init=False``), drawn from
    ``generator``. In place; returns ``mlp``."""
    with torch.no_grad():
        for layer in (m for m in mlp.modules() if isinstance(m, nn.Linear)):
            k = 1.0 / math.sqrt(layer.in_features)
            layer.weight.copy_((torch.rand(layer.weight.shape, generator=generator) * 2 - 1) * k)
            layer.bias.copy_((torch.rand(layer.bias.shape, generator=generator) * 2 - 1) * k)
    return mlp


def orthogonal_init_(mlp: MLP, generator: torch.Generator, output_gain: float) -> MLP:
    """SB3's ``ortho_init``: orthogonal weights with gain √2 in the hidden layers and ``output_gain`` in
    the last layer (SB3: 0.01 for the policy mean, 1 for the value), zero biases. In place; returns
    ``mlp``."""
    linears = [m for m in mlp.modules() if isinstance(m, nn.Linear)]
    with torch.no_grad():
        for i, layer in enumerate(linears):
            gain = output_gain if i == len(linears) - 1 else math.sqrt(2.0)
            nn.init.orthogonal_(layer.weight, gain=gain, generator=generator)
            layer.bias.zero_()
    return mlp


def init_network_(mlp: MLP, kind: str, generator: torch.Generator, *, output_gain: float) -> MLP:
    """Initialize ``mlp`` in place by :attr:`TRPOConfig.init` ``kind`` (``output_gain``: the orthogonal
    last layer's gain); returns ``mlp``."""
    if kind == "paper":
        return paper_init_(mlp, generator)
    if kind == "uniform":
        return uniform_init_(mlp, generator)
    if kind == "orthogonal":
        return orthogonal_init_(mlp, generator, output_gain)
    raise ValueError(f"init must be one of 'paper', 'uniform', 'orthogonal', got {kind!r}.")


def build_actor_critic(
    cfg: TRPOConfig, obs_dim: int, act_dim: int, act_low, act_high, generator: torch.Generator, extra=None
) -> tuple[ControlPolicy, MLP]:
    """The Gaussian policy (normalizer inside) and the value network, initialized by ``cfg.init``
    (default: B.1.1)."""
    policy = make_policy(
        "gaussian_mlp",
        obs_dim,
        act_dim,
        cfg.policy_hidden,
        activation=cfg.activation,
        normalize=cfg.normalize_obs,
        act_low=act_low,
        act_high=act_high,
        log_std_init=cfg.log_std_init,
        extra=extra,
    )
    net = policy.net
    assert isinstance(net, GaussianMLP)
    init_network_(net.mean_net, cfg.init, generator, output_gain=0.01)
    value = init_network_(
        MLP(obs_dim, 1, cfg.value_hidden, cfg.activation), cfg.init, generator, output_gain=1.0
    )
    return policy, value


# --------------------------------------------------------------------------------------------------
# Pure math
# --------------------------------------------------------------------------------------------------


def flat_params(module: nn.Module) -> torch.Tensor:
    """All parameters of ``module`` as one vector ``(p,)``."""
    return torch.cat([p.detach().reshape(-1) for p in module.parameters()])


def set_flat_params_(module: nn.Module, flat: torch.Tensor) -> None:
    """Copy the vector ``flat: (p,)`` into the parameters of ``module`` (in order)."""
    i = 0
    with torch.no_grad():
        for p in module.parameters():
            n = p.numel()
            p.copy_(flat[i : i + n].view_as(p))
            i += n


def flat_grad(y: torch.Tensor, params, **kwargs) -> torch.Tensor:
    """``∂y/∂params`` as one vector (zeros for parameters ``y`` does not depend on)."""
    params = list(params)
    grads = torch.autograd.grad(y, params, allow_unused=True, **kwargs)
    return torch.cat([(torch.zeros_like(p) if g is None else g).reshape(-1) for g, p in zip(grads, params)])


def gaussian_log_prob(mean: torch.Tensor, log_std: torch.Tensor, act: torch.Tensor) -> torch.Tensor:
    """Log-density of a diagonal Gaussian: ``mean, act: (n, d)``, ``log_std: (d,)`` -> ``(n,)``."""
    var = torch.exp(2 * log_std)
    return (-((act - mean) ** 2) / (2 * var) - log_std - 0.5 * math.log(2 * math.pi)).sum(-1)


def gaussian_kl(
    mean_p: torch.Tensor, log_std_p: torch.Tensor, mean_q: torch.Tensor, log_std_q: torch.Tensor
) -> torch.Tensor:
    """``KL(p || q)`` of diagonal Gaussians: means ``(n, d)``, log-stds ``(d,)`` -> ``(n,)``."""
    var_p, var_q = torch.exp(2 * log_std_p), torch.exp(2 * log_std_q)
    return (log_std_q - log_std_p + (var_p + (mean_p - mean_q) ** 2) / (2 * var_q) - 0.5).sum(-1)


def conjugate_gradient(
    avp: Callable[[torch.Tensor], torch.Tensor],
    b: torch.Tensor,
    iters: int,
    residual_tol: float = 1e-10,
    x0: torch.Tensor | None = None,
) -> torch.Tensor:
    """Approximately solve ``A x = b`` for a symmetric positive definite ``A`` given by ``avp(v) = A v``.

    ``b: (p,)`` -> ``x: (p,)``; stops early when the squared residual falls below ``residual_tol``.
    ``x0: (p,)`` is the starting point (default zero; sb3-contrib starts from 1e-4 · N(0, I), which costs
    one more product ``A x0``).
    """
    if x0 is None:
        x = torch.zeros_like(b)
        r = b.clone()
    else:
        x = x0.clone()
        r = b - avp(x)
    p = r.clone()
    rr = r @ r
    for _ in range(int(iters)):
        if rr < residual_tol:
            break
        ap = avp(p)
        alpha = rr / (p @ ap)
        x = x + alpha * p
        r = r - alpha * ap
        rr_new = r @ r
        p = r + (rr_new / rr) * p
        rr = rr_new
    return x


def fisher_vector_product(
    net: GaussianMLP, feats: torch.Tensor, v: torch.Tensor, damping: float, kl_over_actions: str = "sum"
) -> torch.Tensor:
    """``(F + damping I) v`` where ``F`` is the Hessian, at the current parameters, of the mean
    ``KL(π_current(fixed) || π_θ)`` over ``feats: (n, obs_dim)`` (the Fisher information); ``v: (p,)``.
    ``kl_over_actions="mean"``: the KL averaged over the action dimensions instead of summed (``F / act_dim``)."""
    params = list(net.parameters())
    mean = net(feats)
    log_std = net.log_std
    kl = gaussian_kl(mean.detach(), log_std.detach(), mean, log_std).mean()
    if kl_over_actions == "mean":
        kl = kl / mean.shape[-1]
    grad = flat_grad(kl, params, create_graph=True)
    hv = flat_grad(grad @ v, params)
    return hv + float(damping) * v


def gae(
    reward: np.ndarray,
    value: np.ndarray,
    next_value: np.ndarray,
    terminated: np.ndarray,
    end: np.ndarray,
    gamma: float,
    lam: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Generalized advantage estimation over contiguous trajectory segments.

    Args:
        reward, value, next_value: ``(n,)``: r_t, V(s_t), V(s_{t+1}).
        terminated: ``(n,)`` s_{t+1} is terminal (``next_value`` is not used).
        end: ``(n,)`` the segment ends after step t (no lookahead past it).
        gamma, lam: discount γ and GAE parameter τ.

    Returns:
        ``(advantage, value_target)``, each ``(n,)``, ``value_target = advantage + value``.
    """
    n = len(reward)
    adv = np.zeros(n)
    delta = reward + gamma * next_value * (1.0 - terminated.astype(np.float64)) - value
    running = 0.0
    for t in range(n - 1, -1, -1):
        if end[t]:
            running = 0.0
        running = delta[t] + gamma * lam * running
        adv[t] = running
    return adv, adv + value


@dataclass(frozen=True)
class TRPOStepInfo:
    """What one TRPO step did.

    Attributes:
        surrogate_before: objective (surrogate minus extra term) before the step.
        surrogate_after: objective after the step (equal to before if the step was rejected).
        extra_before: the extra term before the step (0 when none).
        kl: mean KL(old || new) after the step.
        step_fraction: accepted fraction of the full natural-gradient step (0: rejected).
        grad_norm: norm of the objective's gradient.
    """

    surrogate_before: float
    surrogate_after: float
    extra_before: float
    kl: float
    step_fraction: float
    grad_norm: float


def trpo_step(
    net: GaussianMLP,
    feats: torch.Tensor,
    act: torch.Tensor,
    adv: torch.Tensor,
    *,
    max_kl: float,
    damping: float,
    cg_iters: int,
    line_search_steps: int,
    line_search_shrink: float,
    extra_loss: Callable[[GaussianMLP, torch.Tensor], torch.Tensor] | None = None,
    line_search_kl: str = "old_new",
    kl_over_actions: str = "sum",
    cg_init: torch.Tensor | None = None,
) -> TRPOStepInfo:
    """One TRPO update of ``net`` in place: maximize ``mean(ratio · adv) − extra_loss(net, feats)``
    subject to ``mean KL(π_old || π_new) ≤ max_kl`` (``line_search_kl="new_old"``: KL(π_new || π_old),
    sb3-contrib's).

    Args:
        net: Gaussian policy network on normalized observations.
        feats: ``(n, obs_dim)`` normalized observations.
        act: ``(n, act_dim)`` sampled actions.
        adv: ``(n,)`` advantages.
        extra_loss: a differentiable term the step also minimizes (e.g. SPaCIL's λ1 · R^π).
        line_search_kl: ``"old_new"`` or ``"new_old"``, the KL the line search bounds (and reports).
        kl_over_actions: ``"sum"`` (the KL of the joint Gaussian) or ``"mean"`` (averaged over the action
            dimensions, sb3-contrib's): the KL of the Fisher, the bound and the report.
        cg_init: ``(p,)`` the conjugate gradient's starting point (default zero).
    """
    if line_search_kl not in ("old_new", "new_old"):
        raise ValueError(f"line_search_kl must be 'old_new' or 'new_old', got {line_search_kl!r}.")
    if kl_over_actions not in ("sum", "mean"):
        raise ValueError(f"kl_over_actions must be 'sum' or 'mean', got {kl_over_actions!r}.")
    kl_scale = 1.0 / act.shape[-1] if kl_over_actions == "mean" else 1.0
    params = list(net.parameters())
    with torch.no_grad():
        old_mean = net(feats)
        old_log_std = net.log_std.detach().clone()
        old_logp = gaussian_log_prob(old_mean, old_log_std, act)

    def objective() -> tuple[torch.Tensor, torch.Tensor]:
        logp = gaussian_log_prob(net(feats), net.log_std, act)
        surr = (torch.exp(logp - old_logp) * adv).mean()
        extra = extra_loss(net, feats) if extra_loss is not None else torch.zeros(())
        return surr - extra, extra

    obj, extra = objective()
    g = flat_grad(obj, params)

    def fvp(v: torch.Tensor) -> torch.Tensor:
        return fisher_vector_product(net, feats, v, damping, kl_over_actions)

    step_dir = conjugate_gradient(fvp, g, cg_iters, x0=cg_init)
    shs = 0.5 * step_dir @ fvp(step_dir)
    theta = flat_params(net)
    obj_before = float(obj.detach())
    if not torch.isfinite(shs) or shs <= 0:
        return TRPOStepInfo(obj_before, obj_before, float(extra.detach()), 0.0, 0.0, float(g.norm()))
    full_step = step_dir * torch.sqrt(2 * max_kl / (2 * shs))  # so that ½ sᵀFs = max_kl
    fraction = 1.0
    with torch.no_grad():
        for _ in range(int(line_search_steps)):
            set_flat_params_(net, theta + fraction * full_step)
            new_obj, _ = objective()
            if line_search_kl == "old_new":
                kl = gaussian_kl(old_mean, old_log_std, net(feats), net.log_std).mean()
            else:
                kl = gaussian_kl(net(feats), net.log_std, old_mean, old_log_std).mean()
            if kl_over_actions == "mean":
                kl = kl * kl_scale
            if torch.isfinite(new_obj) and float(kl) <= max_kl and float(new_obj) > obj_before:
                return TRPOStepInfo(
                    obj_before, float(new_obj), float(extra.detach()), float(kl), fraction, float(g.norm())
                )
            fraction *= line_search_shrink
        set_flat_params_(net, theta)
    return TRPOStepInfo(obj_before, obj_before, float(extra.detach()), 0.0, 0.0, float(g.norm()))


def fit_value(
    value: MLP,
    optimizer: torch.optim.Optimizer,
    feats: torch.Tensor,
    target: torch.Tensor,
    *,
    epochs: int,
    minibatch: int,
    generator: torch.Generator,
    permutations: list[torch.Tensor] | None = None,
) -> float:
    """Adam epochs of mean-squared error on ``feats: (n, obs_dim) -> target: (n,)``; returns the last loss.

    Epoch ``e`` visits the batch in the order ``torch.randperm(n, generator=generator)`` in consecutive
    minibatches of ``minibatch`` (the last one shorter), or in the order ``permutations[e]`` (``(n,)``
    each) when given (e.g. the orders of another implementation's run)."""
    n = feats.shape[0]
    loss = torch.zeros(())
    if permutations is not None and len(permutations) != int(epochs):
        raise ValueError(f"permutations must hold one order per epoch ({epochs}), got {len(permutations)}.")
    for e in range(int(epochs)):
        perm = torch.randperm(n, generator=generator) if permutations is None else permutations[e]
        for start in range(0, n, int(minibatch)):
            idx = perm[start : start + int(minibatch)]
            loss = ((value(feats[idx]).squeeze(-1) - target[idx]) ** 2).mean()
            optimizer.zero_grad()
            loss.backward()
            optimizer.step()
    return float(loss.detach())


def sample_actions(
    policy: ControlPolicy,
    generator: torch.Generator,
    seen: list[tuple[np.ndarray, torch.Tensor]] | None = None,
    seen_stats: list[tuple[torch.Tensor, torch.Tensor]] | None = None,
) -> Callable[[np.ndarray], np.ndarray]:
    """``obs: (b, obs_dim) -> act: (b, act_dim)`` drawn from the Gaussian policy with ``generator``.

    With a list ``seen``, every call first folds ``obs`` into the policy's normalizer (if it has one) and
    appends ``(obs, features)``, the normalized input the policy acted on (sb3's ``VecNormalize``
    order: :attr:`TRPOConfig.normalizer_update` ``"while_sampling"``); with a list ``seen_stats`` too, it
    appends the normalizer's ``(mean, var)`` after the fold (what :func:`seen_next_features` needs)."""
    net = policy.net

    def act_fn(obs: np.ndarray) -> np.ndarray:
        with torch.no_grad():
            if seen is not None and policy.normalizer is not None:
                policy.normalizer.update(torch.as_tensor(obs))
                if seen_stats is not None:
                    seen_stats.append((policy.normalizer.mean.clone(), policy.normalizer.var.clone()))
            feats = policy.features(torch.as_tensor(obs, dtype=torch.float32))
            if seen is not None:
                seen.append((np.array(obs, dtype=np.float64), feats))
            mean = net(feats)
            noise = torch.randn(mean.shape, generator=generator)
            return (mean + noise * net.std()).double().numpy()

    return act_fn


def seen_features(seen: list[tuple[np.ndarray, torch.Tensor]], batch_obs: np.ndarray) -> torch.Tensor:
    """The features :func:`sample_actions` recorded, step by step for all copies, in the batch's order
    (environment by environment, as :class:`~smoothpolicy.sim.gym_utils.VecSampler` flattens):
    ``(n, obs_dim)``. Raises ``RuntimeError`` if the recorded observations are not ``batch_obs``."""
    obs = np.stack([o for o, _ in seen])  # (T, E, obs_dim)
    feats = torch.stack([f for _, f in seen])
    n = obs.shape[0] * obs.shape[1]
    obs_flat = np.swapaxes(obs, 0, 1).reshape(n, -1)
    if not np.array_equal(obs_flat, batch_obs):
        raise RuntimeError("the observations the policy acted on are not the batch's, in its order.")
    return feats.transpose(0, 1).reshape(n, -1).contiguous()


def seen_next_features(
    policy: ControlPolicy,
    seen_stats: list[tuple[torch.Tensor, torch.Tensor]],
    next_obs: np.ndarray,
    last_obs: np.ndarray,
) -> torch.Tensor:
    """The features of a ``"while_sampling"`` batch's next observations ``next_obs: (n, obs_dim)`` (batch
    order) as the policy sees them one step later: step t's next observation normalized with the
    statistics of step t + 1 (:func:`sample_actions`' ``seen_stats``, ``(T,)`` of ``(mean, var)``), the
    last step's with the statistics after also folding in ``last_obs: (num_envs, obs_dim)``, the
    observations the next batch starts from (which the normalizer takes in at that batch's first step).
    That is sb3's rollout: V(s_{t+1}) is the value stored at step t + 1, a time limit's final
    observation is normalized by ``VecNormalize`` after the step's fold, and the last value is that of
    the new observations after their fold. Inside an episode a row equals :func:`seen_features`' next
    row exactly. ``(n, obs_dim)``; without a normalizer, ``next_obs`` as float32."""
    import copy

    obs32 = torch.as_tensor(next_obs, dtype=torch.float32)
    if policy.normalizer is None:
        return obs32
    steps, n_env = len(seen_stats), len(last_obs)
    if steps * n_env != len(next_obs):
        raise RuntimeError(f"{len(next_obs)} next observations for {steps} steps of {n_env} copies.")
    final = copy.deepcopy(policy.normalizer)
    final.update(torch.as_tensor(last_obs))
    stats = [*seen_stats[1:], (final.mean, final.var)]
    norm = copy.deepcopy(policy.normalizer)
    obs = obs32.reshape(n_env, steps, -1)  # batch order: environment by environment
    out = torch.empty_like(obs)
    with torch.no_grad():
        for t, (mean, var) in enumerate(stats):
            norm.mean.copy_(mean)
            norm.var.copy_(var)
            out[:, t] = norm(obs[:, t])
    return out.reshape(len(next_obs), -1)


def mean_action(policy: ControlPolicy) -> Callable[[torch.Tensor], torch.Tensor]:
    """``obs -> mean action`` clipped to the limits (the evaluation action of the paper)."""
    return lambda obs: policy(obs)


# --------------------------------------------------------------------------------------------------
# The training loop and its hooks
# --------------------------------------------------------------------------------------------------


class RewardScaler:
    """sb3's ``VecNormalize`` reward rule on a batch of ``num_envs`` copies stored copy by copy.

    At each step ``t``, for all copies at once: ``G ← γ G + r_t`` (each copy's discounted return), the
    running mean and variance of ``G`` take in the ``num_envs`` values (parallel update, population
    variance, float64, starting from count 1e-4, mean 0, variance 1 as sb3's ``RunningMeanStd``), and the
    scaled reward is ``clip(r_t / sqrt(var + eps), -clip, clip)``; then ``G`` is zeroed where the episode
    ended. The returns carry across batches (episodes continue across batches); :meth:`state_dict` holds
    the statistics only, since a resumed run restarts its episodes (so its returns restart at 0).

    Args:
        num_envs: environment copies.
        gamma: discount of the running return (the algorithm's γ, as rl-baselines3-zoo passes it).
        clip: bound on the scaled reward.
        eps: added to the variance before the square root.
    """

    def __init__(self, num_envs: int, gamma: float, clip: float = 10.0, eps: float = 1e-8):
        self.num_envs, self.gamma, self.clip, self.eps = int(num_envs), float(gamma), float(clip), float(eps)
        self.returns = np.zeros(self.num_envs)
        self.mean, self.var, self.count = 0.0, 1.0, 1e-4

    def _fold(self, values: np.ndarray) -> None:
        n, b_mean, b_var = len(values), float(values.mean()), float(values.var())
        total = self.count + n
        delta = b_mean - self.mean
        m2 = self.var * self.count + b_var * n + delta * delta * self.count * n / total
        self.mean, self.var, self.count = self.mean + delta * n / total, m2 / total, total

    def scale(self, reward: np.ndarray, done: np.ndarray) -> np.ndarray:
        """``reward, done: (num_envs * T,)`` copy by copy (:class:`~smoothpolicy.sim.gym_utils.Batch`) ->
        the scaled rewards ``(num_envs * T,)``, float64, in the same order."""
        r = np.asarray(reward, dtype=np.float64).reshape(self.num_envs, -1)
        d = np.asarray(done, dtype=bool).reshape(self.num_envs, -1)
        out = np.empty_like(r)
        for t in range(r.shape[1]):
            self.returns = self.returns * self.gamma + r[:, t]
            self._fold(self.returns)
            out[:, t] = np.clip(r[:, t] / math.sqrt(self.var + self.eps), -self.clip, self.clip)
            self.returns[d[:, t]] = 0.0
        return out.reshape(-1)

    def state_dict(self) -> dict[str, torch.Tensor]:
        return {"reward_scaler": torch.tensor([self.mean, self.var, self.count], dtype=torch.float64)}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        self.mean, self.var, self.count = (float(v) for v in state["reward_scaler"].tolist())


class TRPOHooks:
    """What an algorithm built on TRPO's loop changes in it; this base class is plain TRPO.

    :func:`train_with_hooks` calls, per iteration and in this order: :meth:`reward` (after the batch's
    observations were folded into the normalizer), :meth:`extra_loss` (after the advantages), the TRPO
    step, the value fit, then :meth:`after_update`. :meth:`setup` runs once, right after the policy and
    value networks were built from the same generator (so an algorithm's own networks draw their
    initialization from the stream at that point). GAIL/SPaCIL (:mod:`smoothpolicy.algorithms.gail`) is
    the discriminator, the regularizers and these hooks.
    """

    def setup(self, policy: ControlPolicy, value: MLP, generator: torch.Generator) -> None:
        """Build the hook's own modules and optimizers (before any checkpoint is loaded)."""

    def reward(self, batch: Any, obs: torch.Tensor) -> np.ndarray:
        """``(n,)`` rewards the generator learns from (default: the environment's, ``batch.reward``).

        ``obs: (n, obs_dim)`` raw observations of ``batch`` as float32."""
        return batch.reward

    def extra_loss(
        self, net: GaussianMLP, feats: torch.Tensor
    ) -> Callable[[GaussianMLP, torch.Tensor], torch.Tensor] | None:
        """A term the TRPO step also minimizes (:func:`trpo_step`'s ``extra_loss``), or ``None``."""
        return None

    def after_update(self, batch: Any, obs: torch.Tensor, step: TRPOStepInfo) -> dict[str, float]:
        """Work after the policy and value updates (e.g. a discriminator step); returns metrics for the
        iteration's record."""
        return {}

    def state_dict(self) -> dict[str, Any]:
        """What the checkpoint must hold for the hook to continue (merged into the checkpoint)."""
        return {}

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Restore :meth:`state_dict` from a checkpoint."""


@dataclass(frozen=True)
class TRPORecord:
    """One iteration of :func:`train_with_hooks` (a line of metrics.jsonl, with the hook's metrics
    ``extra`` written beside these fields)."""

    iteration: int
    env_steps: int
    episodes: int
    train_return: float
    train_length: float
    eval_return: float
    best_eval_return: float
    surrogate_before: float
    surrogate_after: float
    kl: float
    step_fraction: float
    value_loss: float
    policy_std: float
    sample_seconds: float
    update_seconds: float
    steps_per_second: float
    extra: dict[str, float] = field(default_factory=dict)

    def to_json(self) -> dict[str, Any]:
        out = asdict(self)
        return {**{k: v for k, v in out.items() if k != "extra"}, **out["extra"]}


# Model selection: :func:`train_with_hooks` evaluates iteration ``it`` (from 0) on the resets
# ``SELECTION_BASE + SELECTION_STRIDE · it + k``, k < eval_episodes (``eval_resets="common"``: on
# ``SELECTION_BASE + k`` whatever the iteration), and keeps the best as ``policy.pt``. The one
# statement of that rule (TRPO experts and GAIL/SPaCIL share the loop, so they share it): those resets must stay
# below the evaluation splits' (smoothpolicy.evaluation.splits: test from 2·10⁶, val from 3·10⁶).
SELECTION_BASE, SELECTION_STRIDE = 10**6, 1000


def selection_seed(iteration: int, resets: str = "per_iteration") -> int:
    """The reset seed of the first episode of the model selection's evaluation after ``iteration`` (from 0),
    under ``TRPOConfig.eval_resets`` = ``resets`` (``"common"``: the same for every iteration)."""
    if resets == "common":
        return SELECTION_BASE
    return SELECTION_BASE + SELECTION_STRIDE * int(iteration)


def selection_resets(cfg: TRPOConfig) -> tuple[int, int]:
    """The lowest and highest reset seed the choice of ``policy.pt`` (the best evaluated iteration) uses: the
    first evaluated iteration is ``eval_every − 1`` (or the last, if earlier), the last is always evaluated."""
    first = min(cfg.eval_every, cfg.iterations) - 1
    lo = selection_seed(first, cfg.eval_resets)
    return lo, selection_seed(cfg.iterations - 1, cfg.eval_resets) + cfg.eval_episodes - 1


def check_selection_resets(cfg: TRPOConfig) -> None:
    """Refuse a run whose model selection would look at evaluation-split resets: ``policy.pt`` is a choice,
    so its resets must stay below the lowest split's (``gym_episode_seed``: val 3·10⁶, test 2·10⁶). Called
    by every trainer on TRPO's loop (:func:`train`, ``gail.train``) before anything is read or written.

    Raises:
        UsageError: one sentence naming the iterations, the evaluation episodes and the limit.
    """
    from smoothpolicy.evaluation.splits import SPLITS, gym_episode_seed

    lowest = min(gym_episode_seed(s) for s in SPLITS)
    hi = selection_resets(cfg)[1]
    if hi >= lowest:
        raise UsageError(
            f"iterations {cfg.iterations} with eval_episodes {cfg.eval_episodes} would choose policy.pt on "
            f"resets up to {hi}, which reach the evaluation splits' resets (from {lowest}); accepted: "
            + (
                f"eval_episodes ≤ {lowest - SELECTION_BASE} with eval_resets 'common'."
                if cfg.eval_resets == "common"
                else f"{SELECTION_STRIDE} × (iterations − 1) + eval_episodes ≤ {lowest - SELECTION_BASE}."
            )
        )


def evaluate_mean_action(policy: ControlPolicy, env_id: str, episodes: int, seed: int) -> float:
    """Average return of the mean action over ``episodes`` episodes (the paper's evaluation)."""
    from smoothpolicy.sim.gym_utils import run_episodes

    return float(run_episodes(mean_action(policy), env_id, episodes, seed).returns.mean())


def snapshot(module: nn.Module) -> dict[str, torch.Tensor]:
    """A detached copy of ``module``'s state dict (what checkpoints hold)."""
    return {k: v.detach().clone() for k, v in module.state_dict().items()}


def resume_check(saved: dict[str, Any], now: dict[str, Any]) -> list[str]:
    """Fields in which a resumed TRPO-family run's config differs, the iteration count aside (a run may
    be extended). A field missing from a TRPO config saved before it existed (top level, or under ``trpo``
    for the GAIL family) stands for its default (:func:`~smoothpolicy.config.field_defaults`: the
    behaviour such runs had)."""
    defaults = field_defaults(TRPOConfig)

    def upgrade(cfg: dict[str, Any]) -> dict[str, Any]:
        if "env_id" in cfg:
            return {**defaults, **cfg}
        if isinstance(cfg.get("trpo"), dict):
            return {**cfg, "trpo": {**defaults, **cfg["trpo"]}}
        return cfg

    return same_config_except("iterations", "trpo.iterations")(upgrade(saved), upgrade(now))


def train(
    cfg: TRPOConfig,
    out: str | Path,
    *,
    resume: bool = False,
    progress: bool = True,
    preset: str | None = None,
) -> Path:
    """Train a Gaussian policy on the environment's reward with TRPO; write the run folder ``out``.

    Returns ``out``. ``policy.pt`` is the best policy on the evaluation environment (mean action).
    A Ctrl-C writes ``policy-last.pt`` and leaves the last complete iteration's checkpoint. ``preset``
    (the name the config came from) and the device (the CPU) are recorded in ``config.json``. A budget whose
    model selection would reach the evaluation splits' resets is refused first (:func:`check_selection_resets`).
    """
    check_selection_resets(cfg)  # before anything is read or written
    meta = {"device": "cpu", **({} if resume else {"preset": preset})}  # a resumed run keeps its preset
    run = RunFolder(out, "trpo", asdict(cfg), resume=resume, check=resume_check, meta=meta)
    return train_with_hooks(cfg, run, TRPOHooks(), resume=resume, progress=progress)


def train_with_hooks(
    cfg: TRPOConfig, run: RunFolder, hooks: TRPOHooks, *, resume: bool = False, progress: bool = True
) -> Path:
    """The TRPO loop on the run folder ``run`` (created by the caller), changed by ``hooks``.

    One iteration: sample, normalizer update, ``hooks.reward``, GAE, ``hooks.extra_loss``, TRPO step,
    value fit, ``hooks.after_update``, evaluation every ``eval_every`` iterations (the best is kept as
    ``policy.pt``; its resets: :func:`selection_seed`, which the caller checked with
    :func:`check_selection_resets` before creating ``run``), one record, one checkpoint. Returns ``run.path``.
    """
    from smoothpolicy.runio import progress_bar
    from smoothpolicy.sim.gym_utils import VecSampler, env_info

    info = env_info(cfg.env_id)
    gen = torch.Generator().manual_seed(cfg.seed)
    meta = {"algorithm": run.algorithm, "env_id": cfg.env_id, "gymnasium": info.gymnasium_version}
    policy, value = build_actor_critic(
        cfg, info.obs_dim, info.act_dim, info.act_low, info.act_high, gen, meta
    )
    net = policy.net
    assert isinstance(net, GaussianMLP)
    hooks.setup(policy, value, gen)
    value_opt = torch.optim.Adam(value.parameters(), lr=cfg.value_lr, eps=cfg.value_adam_eps)
    start, best_eval, env_steps = 0, -math.inf, 0
    if resume and run.has_checkpoint():
        state = run.load_checkpoint()
        policy.load_state_dict(state["policy"])
        value.load_state_dict(state["value"])
        value_opt.load_state_dict(state["value_opt"])
        gen.set_state(state["generator"])
        hooks.load_state_dict(state)
        start, best_eval, env_steps = (
            int(state["iteration"]),
            float(state["best_eval"]),
            int(state["env_steps"]),
        )
    if resume:  # records after the checkpoint (an iteration interrupted after its line) are dropped
        run.truncate_metrics(start)
    # Episodes in flight are not checkpointed: a resumed run restarts them with iteration-derived seeds.
    sampler = VecSampler(cfg.env_id, cfg.num_envs, seed=cfg.seed * 100_003 + start * 1_009)
    seen: list[tuple[np.ndarray, torch.Tensor]] | None = (
        [] if cfg.normalizer_update == "while_sampling" else None
    )
    seen_stats: list[tuple[torch.Tensor, torch.Tensor]] = []
    act_fn = sample_actions(policy, gen, seen, seen_stats)
    scaler = RewardScaler(cfg.num_envs, cfg.gamma) if cfg.normalize_reward else None
    if scaler is not None and resume and run.has_checkpoint():
        scaler.load_state_dict(state)
    bar = progress_bar(
        range(start, cfg.iterations), desc=f"{run.algorithm} {cfg.env_id}", disable=not progress, leave=True
    )
    try:
        for it in bar:
            t0 = time.perf_counter()
            if seen is not None:
                seen.clear()
                seen_stats.clear()
            batch = sampler.sample(act_fn, cfg.batch_size)
            t1 = time.perf_counter()
            if policy.normalizer is not None and seen is None:
                policy.normalizer.update(torch.as_tensor(batch.obs))
            obs = torch.as_tensor(batch.obs, dtype=torch.float32)
            with torch.no_grad():
                reward = hooks.reward(batch, obs)
                if scaler is not None:
                    reward = scaler.scale(reward, batch.done)
                feats = policy.features(obs) if seen is None else seen_features(seen, batch.obs)
                next_feats = (
                    policy.features(torch.as_tensor(batch.next_obs, dtype=torch.float32))
                    if seen is None
                    else seen_next_features(policy, seen_stats, batch.next_obs, sampler.obs)
                )
                v, v_next = (
                    value(feats).squeeze(-1).double().numpy(),
                    value(next_feats).squeeze(-1).double().numpy(),
                )
            adv, target = gae(reward, v, v_next, batch.terminated, batch.end, cfg.gamma, cfg.gae_lambda)
            adv_t = torch.as_tensor(adv, dtype=torch.float32)
            if cfg.normalize_advantage:
                adv_t = (adv_t - adv_t.mean()) / (adv_t.std() + 1e-8)
            step = trpo_step(
                net,
                feats,
                torch.as_tensor(batch.act, dtype=torch.float32),
                adv_t,
                max_kl=cfg.max_kl,
                damping=cfg.damping,
                cg_iters=cfg.cg_iters,
                line_search_steps=cfg.line_search_steps,
                line_search_shrink=cfg.line_search_shrink,
                extra_loss=hooks.extra_loss(net, feats),
                line_search_kl=cfg.line_search_kl,
                kl_over_actions=cfg.kl_over_actions,
            )
            value_loss = fit_value(
                value,
                value_opt,
                feats,
                torch.as_tensor(target, dtype=torch.float32),
                epochs=cfg.value_epochs,
                minibatch=cfg.value_minibatch,
                generator=gen,
            )
            extra = hooks.after_update(batch, obs, step)
            env_steps += batch.size
            eval_return = math.nan
            if (it + 1) % cfg.eval_every == 0 or it + 1 == cfg.iterations:
                eval_return = evaluate_mean_action(
                    policy, cfg.env_id, cfg.eval_episodes, selection_seed(it, cfg.eval_resets)
                )
                if eval_return > best_eval:
                    best_eval = eval_return
                    save_policy(policy, run.policy_file())
            t2 = time.perf_counter()
            rec = TRPORecord(
                iteration=it + 1,
                env_steps=env_steps,
                episodes=len(batch.episode_returns),
                train_return=float(batch.episode_returns.mean()) if len(batch.episode_returns) else math.nan,
                train_length=float(batch.episode_lengths.mean()) if len(batch.episode_lengths) else math.nan,
                eval_return=eval_return,
                best_eval_return=best_eval,
                surrogate_before=step.surrogate_before,
                surrogate_after=step.surrogate_after,
                kl=step.kl,
                step_fraction=step.step_fraction,
                value_loss=value_loss,
                policy_std=float(net.std().mean().detach()),
                sample_seconds=t1 - t0,
                update_seconds=t2 - t1,
                steps_per_second=batch.size / (t2 - t0),
                extra=extra,
            )
            run.log(rec.to_json())
            run.save_checkpoint(
                {
                    "iteration": it + 1,
                    "env_steps": env_steps,
                    "best_eval": best_eval,
                    "policy": snapshot(policy),
                    "value": snapshot(value),
                    "value_opt": value_opt.state_dict(),
                    "generator": gen.get_state(),
                    **(scaler.state_dict() if scaler is not None else {}),
                    **hooks.state_dict(),
                }
            )
            bar.set_postfix(ret=f"{rec.train_return:.1f}", eval=f"{eval_return:.1f}")
    except KeyboardInterrupt:
        save_policy(policy, run.policy_file(last=True))
        raise
    finally:
        bar.close()
        sampler.close()
        run.close()
    save_policy(policy, run.policy_file(last=True))
    if not run.policy_file().exists():
        save_policy(policy, run.policy_file())
    return run.path
