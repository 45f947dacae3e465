"""``smoothpolicy train sb3-ppo|sb3-sac``: SmoothPPO / SmoothSAC on a Gymnasium environment, written as a
smoothpolicy run folder.

The folder (through :mod:`smoothpolicy.runs`) holds ``config.json`` (this module's :class:`SB3Config`),
``metrics.jsonl`` (one record every ``steps / 50`` environment steps: ``iteration`` (the record's number),
``timesteps``, ``ep_return_mean`` of the episodes finished since the last record, ``episodes``, ``smoothness``
= the last update's ``train/smoothness``, ``time``), ``policy.pt`` and ``sb3_model.zip`` (SB3's own ``save``;
``SmoothPPO.load`` / ``SmoothSAC.load`` read it), ``checkpoint.pt`` (what ``--resume`` continues from,
:mod:`smoothpolicy.sb3.resume`) and ``eval-final.json`` (:func:`evaluate_final`, on the test split's episode
seeds). ``policy.pt`` is the actor's deterministic policy copied into a smoothpolicy ``ControlPolicy`` (so
``load_policy`` and ``export`` accept the folder): PPO, the mean network clamped to the action bounds as
SB3's ``predict`` clips; SAC, the mean network, ``tanh`` and the rescaling to the bounds (``squash``). For an
environment that is a smoothpolicy task (``smoothpolicy/<Name>-v0``) ``config.json`` also names the ``task``, so
``evaluate`` / ``compare`` accept the folder; for other environments (e.g. ``Pendulum-v1``) evaluate with
:func:`smoothpolicy.evaluation.evaluate_gym_policy`.

Presets are named config instances (:data:`SB3_PRESETS`): ``quick`` is :class:`SB3Config`'s defaults (SB3's own
hyperparameters, any environment); ``zoo`` is rl-baselines3-zoo's tuned row for the algorithm and environment
(:data:`SB3_ZOO`: PPO and SAC on Pendulum-v1; PPO's row trains 4 environment copies with gSDE).

Requirements: a Box observation space (flat vectors) and a bounded Box action space; SB3's default
``MlpPolicy`` (a flatten extractor without weights) with ``net_arch = hidden``.
"""

from __future__ import annotations

import io
import time
from dataclasses import asdict, dataclass, replace
from pathlib import Path
from types import MappingProxyType
from typing import Any, Literal

import numpy as np
import torch

from smoothpolicy.config import Presets, check, field_defaults
from smoothpolicy.policies import ControlPolicy, make_policy, save_policy
from smoothpolicy.runio import UsageError
from smoothpolicy.runs import RunFolder, eval_file_name
from smoothpolicy.smoothness import KINDS, SmoothnessRegularizer
from smoothpolicy.smoothness.regularizers import RegularizerKind

SB3_MODEL = "sb3_model.zip"


@dataclass(frozen=True)
class SB3Config:
    """Every setting of an SB3 run; ``config.json`` is this record.

    Attributes:
        env: Gymnasium id (e.g. ``Pendulum-v1``, ``smoothpolicy/Kuka3Reach-v0``).
        algorithm: ``sb3-ppo`` or ``sb3-sac``.
        steps: total environment steps (on ``--resume``, the new total).
        seed: SB3's seed (it seeds Python's, numpy's and torch's global generators, its own rule) and the
            smoothness term's generator.
        reg: smoothness regularizer on the actor's deterministic action (``smoothness.KINDS``).
        coef: its weight α (0: SB3's algorithm unchanged).
        temporal_coef: weight β of CAPS' temporal term on consecutive observations.
        eps: perturbation radius ε (``ar``, ``sar``; the matched σ of ``gaussian``).
        adv_steps: PGD steps K (``ar``, ``sar``).
        lr_adv: PGD step size.
        init_std: std of δ⁰ (``ar``, ``sar``).
        spatial_std: σ_s of ``caps-spatial``.
        lcp_projections: ``lcp``: 0 exact, m > 0 random projections.
        norm: ``l2`` or ``linf`` ball.
        hidden: actor (and critic) hidden widths (SB3's ``net_arch``).
        spectral_norm: spectral normalization of the actor's linear layers (``SmoothPPO(spectral_norm=True)``).
        learning_rate: Adam step size of the actor and critic (SB3's default 3e-4, PPO and SAC alike).
        n_steps: PPO: steps per rollout (SB3's default 2048).
        batch_size: mini-batch size; 0 = SB3's default (PPO 64, SAC 256).
        learning_starts: SAC: steps before the first update (SB3's default 100).
        n_envs: environment copies stepped together (SB3's ``DummyVecEnv``; copy i reset with seed + i).
        gamma: discount factor (SB3's default 0.99).
        use_sde: generalized state-dependent exploration (SB3's ``use_sde``; the deterministic policy, which the
            smoothness term and ``policy.pt`` use, is the mean either way).
        sde_sample_freq: gSDE: draw a new noise matrix every this many steps (-1: once per rollout, SB3's
            default).
        eval_episodes: episodes of ``eval-final.json`` after training (0: none).
        torch_threads: CPU threads.
    """

    env: str = "Pendulum-v1"
    algorithm: Literal["sb3-ppo", "sb3-sac"] = "sb3-ppo"
    steps: int = 50_000
    seed: int = 0
    reg: RegularizerKind = "none"
    coef: float = 0.0
    temporal_coef: float = 0.0
    eps: float = 0.05
    adv_steps: int = 1
    lr_adv: float = 0.05
    init_std: float = 0.01
    spatial_std: float = 0.05
    lcp_projections: int = 0
    norm: Literal["l2", "linf"] = "l2"
    hidden: tuple[int, ...] = (64, 64)
    spectral_norm: bool = False
    learning_rate: float = 3e-4
    n_steps: int = 2048
    batch_size: int = 0
    learning_starts: int = 100
    n_envs: int = 1
    gamma: float = 0.99
    use_sde: bool = False
    sde_sample_freq: int = -1
    eval_episodes: int = 10
    torch_threads: int = 1

    def __post_init__(self) -> None:
        check(
            self,
            positive_int=("steps", "torch_threads", "n_steps", "n_envs"),
            nonneg_int=("adv_steps", "lcp_projections", "batch_size", "learning_starts", "eval_episodes"),
            positive=("eps", "spatial_std", "learning_rate"),
            nonneg=("coef", "temporal_coef", "lr_adv", "init_std"),
            unit=("gamma",),
            widths=("hidden",),
        )
        if not isinstance(self.use_sde, bool):
            raise UsageError(f"use_sde must be true or false, got {self.use_sde!r}.")
        freq = self.sde_sample_freq
        if isinstance(freq, bool) or not isinstance(freq, int) or freq < -1 or freq == 0:
            raise UsageError(
                f"sde_sample_freq must be -1 (once per rollout) or an integer >= 1, got {freq!r}."
            )
        if self.reg not in KINDS:  # also covered by the Literal check; kept for a direct constructor call
            raise UsageError(f"reg must be one of {', '.join(KINDS)}, got {self.reg!r}.")

    def regularizer(self) -> SmoothnessRegularizer | None:
        if self.reg == "none":
            return None
        return SmoothnessRegularizer(self.reg, eps=self.eps, steps=self.adv_steps, step_size=self.lr_adv,
                                     init_std=self.init_std, norm=self.norm, spatial_std=self.spatial_std,
                                     projections=self.lcp_projections)  # fmt: skip

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


# ----------------------------------------------------------------------------------------- presets
# Presets are named config instances (DESIGN.md conventions, 2). quick: SB3Config's defaults, i.e. SB3's own
# hyperparameters (a 2-core laptop: Pendulum-v1 in minutes). zoo: the rows of rl-baselines3-zoo's
# hyperparams/<algo>.yml ("Pendulum-v1: n_timesteps 20000, learning_rate 1e-3" for SAC; for PPO "n_envs 4,
# n_timesteps 1e5, n_steps 1024, gae_lambda 0.95, gamma 0.9, n_epochs 10, ent_coef 0.0, learning_rate 1e-3,
# clip_range 0.2, use_sde True, sde_sample_freq 4", of which gae_lambda, n_epochs, ent_coef and clip_range are
# SB3's defaults), the rest SB3's defaults as there; one row per (algorithm, environment), the environment
# fixed by the row.
SB3_QUICK: MappingProxyType[str, SB3Config] = MappingProxyType(
    {"sb3-ppo": SB3Config(algorithm="sb3-ppo"), "sb3-sac": SB3Config(algorithm="sb3-sac")}
)
SB3_ZOO: MappingProxyType[tuple[str, str], SB3Config] = MappingProxyType({
    ("sb3-sac", "Pendulum-v1"): SB3Config(algorithm="sb3-sac", env="Pendulum-v1", steps=20_000, learning_rate=1e-3),
    ("sb3-ppo", "Pendulum-v1"): SB3Config(algorithm="sb3-ppo", env="Pendulum-v1", steps=100_000, n_envs=4, n_steps=1024,
                                          gamma=0.9, learning_rate=1e-3, use_sde=True, sde_sample_freq=4),
})  # fmt: skip


def _zoo(algorithm: str, env: str | None = None) -> SB3Config:
    env = env or SB3Config.env
    if (algorithm, env) not in SB3_ZOO:
        rows = ", ".join(f"{a} on {e}" for a, e in SB3_ZOO)
        raise UsageError(
            f"--preset zoo has no rl-baselines3-zoo row for {algorithm} on {env}; accepted: {rows}."
        )
    return SB3_ZOO[(algorithm, env)]


SB3_PRESETS = Presets(
    "SB3",
    quick=lambda algorithm, env=None: replace(SB3_QUICK[algorithm], env=env or SB3Config.env),
    zoo=_zoo,
)
# the preset names each algorithm has a row of (for `--preset`'s choices)
PRESET_NAMES = {"sb3-ppo": ("quick", "zoo"), "sb3-sac": ("quick", "zoo")}


def task_of_env(env_id: str) -> str | None:
    """The smoothpolicy task whose Gymnasium id is ``env_id`` (``None`` for any other environment)."""
    from smoothpolicy.sim.env import env_id as task_env_id
    from smoothpolicy.tasks import TASKS

    return next((name for name in TASKS if task_env_id(name) == env_id), None)


def _activation_name(module_cls: type) -> str:
    from smoothpolicy.policies.networks import ACTIVATIONS

    for name, cls in ACTIVATIONS.items():
        if cls is module_cls:
            return name
    raise UsageError(f"the SB3 policy's activation {module_cls.__name__} has no smoothpolicy counterpart.")


def _copy_linears(src: list[torch.nn.Linear], dst: list[torch.nn.Linear]) -> None:
    if len(src) != len(dst):
        raise RuntimeError(f"SB3 actor has {len(src)} linear layers; the smoothpolicy MLP has {len(dst)}.")
    with torch.no_grad():
        for s, d in zip(src, dst):
            d.weight.copy_(s.weight.detach().cpu())
            d.bias.copy_(s.bias.detach().cpu())


def to_control_policy(model: Any, extra: dict[str, Any] | None = None) -> ControlPolicy:
    """The deterministic policy of a (Smooth)PPO or (Smooth)SAC model with Box spaces as a ``ControlPolicy``
    (a spectral-normalized layer is copied as its eval-mode weight ``W / σ̂``)."""
    training = model.policy.training
    # eval mode: a spectral-normalized weight read in training mode would run a power-iteration step on u, v
    model.policy.set_training_mode(False)
    try:
        return _to_control_policy(model, extra)
    finally:
        model.policy.set_training_mode(training)


def _to_control_policy(model: Any, extra: dict[str, Any] | None) -> ControlPolicy:
    from stable_baselines3 import SAC

    space = model.action_space
    low, high = np.asarray(space.low, dtype=np.float64), np.asarray(space.high, dtype=np.float64)
    obs_dim, act_dim = int(np.prod(model.observation_space.shape)), int(np.prod(space.shape))
    if isinstance(model, SAC):
        actor = model.actor
        src = [m for m in actor.latent_pi if isinstance(m, torch.nn.Linear)] + [actor.mu]
        hidden = [m.out_features for m in src[:-1]]
        policy = make_policy("mlp", obs_dim, act_dim, hidden, activation=_activation_name(actor.activation_fn),
                             normalize=False, act_low=low, act_high=high, squash=True, extra=extra)  # fmt: skip
        linears = [m for m in policy.net.net if isinstance(m, torch.nn.Linear)]
        _copy_linears(src, linears[:-1])
        with torch.no_grad():  # c + h ⊙ tanh(z): SB3's unscale_action of the squashed action
            linears[-1].weight.copy_(torch.diag(torch.as_tensor((high - low) / 2.0, dtype=torch.float32)))
            linears[-1].bias.copy_(torch.as_tensor((high + low) / 2.0, dtype=torch.float32))
    else:
        sb3 = model.policy
        src = [m for m in sb3.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)] + [sb3.action_net]
        hidden = [m.out_features for m in src[:-1]]
        policy = make_policy("mlp", obs_dim, act_dim, hidden, activation=_activation_name(sb3.activation_fn),
                             normalize=False, act_low=low, act_high=high, extra=extra)  # fmt: skip
        _copy_linears(src, [m for m in policy.net.net if isinstance(m, torch.nn.Linear)])
    return policy.eval()


J_EPS, J_STEPS, J_STEP_SIZE = 0.01, 10, 0.002  # J (SPaCIL Eq. 17) at the visited observations, raw units


def evaluate_final(policy: ControlPolicy, env_id: str, episodes: int) -> dict[str, Any]:
    """The deterministic policy on ``episodes`` test-split episodes of ``env_id``: per-episode return, CAPS'
    FFT smoothness and action total variation, each mean with its 95 % bootstrap interval; J at the visited
    observations; the certified Lipschitz bound."""
    from smoothpolicy.evaluation.splits import gym_episode_seed
    from smoothpolicy.evaluation.stats import bootstrap_ci
    from smoothpolicy.policies import lipschitz_bound
    from smoothpolicy.sim.gym_utils import run_episodes
    from smoothpolicy.smoothness import action_total_variation, fft_smoothness, smoothness_metric

    seed = gym_episode_seed("test")
    with torch.no_grad():
        eps = run_episodes(lambda o: policy(o), env_id, episodes, seed, num_envs=1)
    per = {
        "return": [float(r) for r in eps.returns],
        "fft_smoothness": [fft_smoothness(a) for a in eps.act],
        "action_tv": [action_total_variation(a) for a in eps.act],
    }
    summary: dict[str, Any] = {}
    for key, values in per.items():
        summary[f"{key}_mean"] = float(np.mean(values))
        summary[f"{key}_mean_ci95"] = bootstrap_ci(values, "task_error_mean")
    states = torch.as_tensor(np.concatenate(eps.obs), dtype=torch.float32)
    gen = torch.Generator().manual_seed(seed)
    j = smoothness_metric(
        policy.unclamped, states, eps=J_EPS, steps=J_STEPS, step_size=J_STEP_SIZE, generator=gen
    )
    return {
        "split": "test",
        "env_id": env_id,
        "seed": seed,
        "episodes": per,
        "summary": summary,
        "J": float(j),
        "j_settings": {"eps": J_EPS, "steps": J_STEPS, "step_size": J_STEP_SIZE},
        "lipschitz_bound": lipschitz_bound(policy),
    }


@dataclass(frozen=True)
class SB3Result:
    """What :func:`train` did: the folder, the deterministic policy, the environment steps done, whether
    Ctrl-C stopped it, and on ``resume`` whether the continuation is exact (``None`` for a new run)."""

    out_dir: Path
    policy: ControlPolicy
    timesteps: int
    interrupted: bool
    resumed_exactly: bool | None = None


# a resumed run may change these (the new total, the final evaluation, the threads); every other field must match
RESUMABLE_CHANGES = ("steps", "eval_episodes", "torch_threads")


def resume_differences(saved: dict[str, Any], now: dict[str, Any]) -> list[str]:
    """The fields other than :data:`RESUMABLE_CHANGES` in which ``now`` differs from a folder's config; a field
    the folder's ``config.json`` lacks (written before the field existed) stands for its default."""
    from smoothpolicy.runs import same_config_except

    return same_config_except(*RESUMABLE_CHANGES)({**field_defaults(SB3Config), **saved}, now)


def make_model(cfg: SB3Config, env: Any):
    """The SmoothPPO / SmoothSAC model of ``cfg`` on ``env`` (SB3's defaults for everything else; ``cfg.n_envs``
    is ``env``'s business: :func:`make_env`)."""
    from smoothpolicy.sb3.algorithms import SmoothPPO, SmoothSAC

    ppo = cfg.algorithm == "sb3-ppo"
    cls, kw = (
        (SmoothPPO, {"n_steps": cfg.n_steps})
        if ppo
        else (SmoothSAC, {"learning_starts": cfg.learning_starts})
    )
    if cfg.batch_size:
        kw["batch_size"] = cfg.batch_size
    if cfg.use_sde:
        kw.update(use_sde=True, sde_sample_freq=cfg.sde_sample_freq)
    return cls("MlpPolicy", env, learning_rate=cfg.learning_rate, smoothness=cfg.regularizer(), smoothness_coef=cfg.coef,
               temporal_coef=cfg.temporal_coef, spectral_norm=cfg.spectral_norm, seed=cfg.seed, device="cpu",
               verbose=0, gamma=cfg.gamma, policy_kwargs=dict(net_arch=list(cfg.hidden)), **kw)  # fmt: skip


def _check_env(cfg: SB3Config):
    import gymnasium as gym
    from gymnasium import spaces

    from smoothpolicy.sim.env import register_envs

    register_envs()
    try:
        env = gym.make(cfg.env)
    except gym.error.Error as exc:
        raise UsageError(f"env {cfg.env!r} cannot be made by Gymnasium ({exc}).") from exc
    ok_obs = isinstance(env.observation_space, spaces.Box) and len(env.observation_space.shape) == 1
    box = env.action_space
    ok_act = isinstance(box, spaces.Box) and np.isfinite(box.low).all() and np.isfinite(box.high).all()
    if not (ok_obs and ok_act):
        env.close()
        raise UsageError(
            f"env {cfg.env!r} must have a flat Box observation space and a bounded Box action space, got "
            f"{env.observation_space} and {env.action_space}."
        )
    return env


def train(
    cfg: SB3Config,
    out_dir: str | Path,
    *,
    resume: bool = False,
    progress: bool = True,
    verbose: bool = True,
    preset: str | None = None,
) -> SB3Result:
    """Train and write the run folder (see the module docstring).

    A checkpoint (``checkpoint.pt``, :mod:`smoothpolicy.sb3.resume`) is written at the first rollout start
    after every ``steps / 20`` environment steps, when training ends and on Ctrl-C (which still writes the
    policy and the SB3 model, ``interrupted``). ``resume=True`` continues the run in ``out_dir`` from it up
    to ``cfg.steps`` in all (SB3's ``load`` and ``learn(reset_num_timesteps=False)``); the folder must hold
    an ``cfg.algorithm`` run whose config equals ``cfg`` except for :data:`RESUMABLE_CHANGES`. A
    continuation from a checkpoint taken right after an episode ended is the uninterrupted run bit for bit
    (``resumed_exactly``); from mid-episode the environment starts a new episode (its state is in no SB3 file).
    ``preset`` is recorded beside the config.
    """
    import gymnasium as gym
    from stable_baselines3.common.callbacks import BaseCallback
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv

    from smoothpolicy.runio import progress_bar
    from smoothpolicy.sb3.algorithms import SmoothPPO, SmoothSAC
    from smoothpolicy.sb3.resume import (
        ResetRecorder,
        checkpoint_to_resume,
        load_model,
        restore_training_state,
        training_state,
    )

    first = _check_env(cfg)  # every check before the folder is touched
    # one ResetRecorder per environment copy (n_envs == 1: SB3 wraps the Monitor in its DummyVecEnv itself)
    recorders = [ResetRecorder(first)] + [ResetRecorder(gym.make(cfg.env)) for _ in range(cfg.n_envs - 1)]
    env = (
        Monitor(recorders[0]) if cfg.n_envs == 1 else DummyVecEnv([lambda r=r: Monitor(r) for r in recorders])
    )
    task = task_of_env(cfg.env)
    record = {**cfg.to_json(), **({"task": task} if task else {})}
    differ = resume_differences
    state: dict[str, Any] | None = None
    if resume:  # every check before anything in the folder changes: its algorithm, config, checkpoint, steps
        try:
            state = checkpoint_to_resume(out_dir, cfg.algorithm, record, differ, cfg.steps)
        except UsageError:
            env.close()
            raise
    # refuses a folder holding another run (or, on resume, another algorithm or config); SB3 trains on the CPU
    run = RunFolder(out_dir, cfg.algorithm, record, resume=resume, check=differ,
                    meta={"preset": preset, "device": "cpu"})  # fmt: skip
    threads = torch.get_num_threads()
    torch.set_num_threads(cfg.torch_threads)
    every, ckpt_every, t0 = max(cfg.steps // 50, 1), max(cfg.steps // 20, 1), time.perf_counter()
    if state is None:
        model, n_records, exact = make_model(cfg, env), 0, None
    else:
        model = load_model(SmoothPPO if cfg.algorithm == "sb3-ppo" else SmoothSAC, state, env)
        restore_training_state(model, state, recorders)
        n_records = int(state["metrics_records"])
        run.truncate_metrics(n_records)  # the records after the checkpoint are written again
        exact = None

    def checkpoint() -> None:
        run.save_checkpoint(training_state(model, recorders, metrics_records=n_records))

    class _Log(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.returns: list[float] = []
            self.last_ckpt = int(model.num_timesteps)
            self.bar = progress_bar(
                total=cfg.steps,
                desc=f"{cfg.algorithm} {cfg.env}",
                disable=not progress,
                unit="step",
                leave=True,
            )
            self.bar.update(int(model.num_timesteps))

        def _on_training_start(self) -> None:
            nonlocal exact
            if state is not None:  # the first reset replayed the checkpoint's last reset: same observation?
                exact = bool(np.array_equal(np.asarray(self.model._last_obs), state["last_obs"].numpy()))

        def _on_rollout_start(self) -> None:  # between SB3's updates: a consistent state to continue from
            if self.num_timesteps - self.last_ckpt >= ckpt_every:
                checkpoint()
                self.last_ckpt = self.num_timesteps

        def _on_step(self) -> bool:
            nonlocal n_records
            self.bar.update(cfg.n_envs)  # one step of each copy
            for info in self.locals.get("infos", []):
                if info.get("episode") is not None:
                    self.returns.append(float(info["episode"]["r"]))
            if self.num_timesteps // every > (self.num_timesteps - cfg.n_envs) // every:  # crossed a multiple
                n_records += 1
                run.log({"iteration": n_records, "timesteps": int(self.num_timesteps),
                         "ep_return_mean": float(np.mean(self.returns)) if self.returns else None,
                         "episodes": len(self.returns), "smoothness": self.model.smoothness_last,
                         "time": time.perf_counter() - t0}, tensorboard=False)  # fmt: skip
                self.returns = []
            return True

    log, interrupted = _Log(), False
    remaining = cfg.steps - int(model.num_timesteps)
    if remaining <= 0 and verbose:
        print(f"[{cfg.algorithm}] the run already has {model.num_timesteps} steps (--steps {cfg.steps}); "
              "nothing to train", flush=True)  # fmt: skip
    try:
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=log, progress_bar=False,
                        reset_num_timesteps=state is None)  # fmt: skip
    except KeyboardInterrupt:
        interrupted = True
    finally:
        log.bar.close()
        torch.set_num_threads(threads)
    checkpoint()
    extra = {
        "algorithm": cfg.algorithm,
        "reg": cfg.reg,
        "env_id": cfg.env,
        **({"task": task} if task else {}),
    }
    policy = to_control_policy(model, extra)
    save_policy(policy, run.policy_file())
    buf = io.BytesIO()
    model.save(buf)
    run.write_bytes(SB3_MODEL, buf.getvalue())
    env.close()
    if cfg.eval_episodes > 0 and not interrupted:
        run.write_json(eval_file_name("final"), evaluate_final(policy, cfg.env, cfg.eval_episodes))
    if verbose:
        state_word = "interrupted" if interrupted else "finished"
        how = {None: "", True: " (resumed exactly)", False: " (resumed; a new episode at the resume)"}[exact]
        print(f"[{cfg.algorithm}] {state_word} after {model.num_timesteps} steps{how}; run folder {run.path}",
              flush=True)  # fmt: skip
    return SB3Result(run.path, policy, int(model.num_timesteps), interrupted, exact)
