"""PPO baseline (VERONICA Fig. 5): Stable-Baselines3 PPO on the task's own Gymnasium environment.

The environment is ``smoothpolicy/<Name>-v0`` (MuJoCo, reward = −step cost, horizon ``task.T``, terminal
cost in the last step), with two wrappers that do not change the task: ``RescaleAction`` maps PPO's
``[-1, 1]`` actions to the control limits (a Gaussian with unit std on a ±320 N m range would not
learn), and ``VecNormalize`` normalizes observations (and rewards, for the value function only).

After training, the SB3 actor's mean network is copied into a smoothpolicy :class:`ControlPolicy`
(``make_policy("mlp", ...)``): the observation statistics go into its normalizer (same formula as
VecNormalize: ``clip((obs − mean)/sqrt(var + 1e-8), ±10)``), the hidden layers are copied, and the
action rescaling is folded into the last layer (``W' = diag(h) W``, ``b' = h b + c`` with ``c, h`` the
centre and half-range of the limits); the policy clamps to the limits as SB3 clips to ``[-1, 1]``. So
``policy.pt`` acts exactly like SB3's deterministic policy and ``evaluate``/``compare`` accept the folder.
The run folder also keeps ``sb3_model.zip`` and ``vecnormalize.pkl``.

Presets are named config instances (:data:`PPO_PRESETS`: ``quick`` = :data:`PPO_QUICK`, ``paper`` =
:data:`PPO_PAPER`). ``checkpoint.pt`` is written at every rollout boundary (after PPO's update, before the next
rollout; :mod:`smoothpolicy.sb3.resume`: the SB3 model, the generators, each environment's last reset and
``VecNormalize``'s statistics), so ``--resume`` continues an interrupted run from its last finished update. When
every episode ended at that boundary (``n_steps`` a multiple of the task's horizon ``T``, as in the presets, and
no episode diverged) the resumed run is the uninterrupted one bit for bit.

Note: SB3 seeds Python's, numpy's and torch's global generators from ``seed`` (its own ``set_random_seed``).
"""

from __future__ import annotations

import dataclasses
import io
import pickle
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any, Literal

import numpy as np
import torch

from smoothpolicy.config import Presets, check
from smoothpolicy.policies import ControlPolicy, make_policy, save_policy
from smoothpolicy.runio import UsageError
from smoothpolicy.runs import CONFIG, RunFolder, open_run, read_metrics, same_config_except
from smoothpolicy.tasks import TASKS, Task, make_task

SB3_MODEL = "sb3_model.zip"
VECNORMALIZE = "vecnormalize.pkl"


@dataclass(frozen=True)
class PPOConfig:
    """Every setting of a PPO run; ``config.json`` is this record.

    Attributes:
        task: registered task name.
        algorithm: always ``ppo``.
        steps: total environment steps.
        seed: seeds SB3 (and, through it, the global generators) and the environments' resets.
        n_envs: environment copies per rollout.
        n_steps: steps per copy per rollout (a rollout has ``n_envs * n_steps`` transitions).
        batch_size: PPO mini-batch size.
        n_epochs: PPO epochs per rollout.
        learning_rate: Adam step size.
        gamma: discount (high: the terminal cost comes at step T).
        gae_lambda: GAE λ.
        clip_range: PPO ratio clip.
        ent_coef: entropy bonus.
        hidden: actor and critic hidden widths (tanh).
        log_std_init: initial log-std of the Gaussian (in ``[-1, 1]`` action units).
        normalize_reward: scale rewards by a running return std (value learning only).
        torch_threads: CPU threads (1 is fastest for these networks on a loaded CPU).
        matched_run: the VERONICA run whose sample count set ``steps`` (``--match-samples``), if any.
    """

    task: str = "kuka3-reach"
    algorithm: Literal["ppo"] = "ppo"
    steps: int = 100_000
    seed: int = 0
    n_envs: int = 4
    n_steps: int = 600
    batch_size: int = 200
    n_epochs: int = 10
    learning_rate: float = 3e-4
    gamma: float = 0.995
    gae_lambda: float = 0.95
    clip_range: float = 0.2
    ent_coef: float = 0.0
    hidden: tuple[int, ...] = (64, 64)
    log_std_init: float = -0.5
    normalize_reward: bool = True
    torch_threads: int = 1
    matched_run: str | None = None

    def __post_init__(self) -> None:
        if self.task not in TASKS:
            raise UsageError(
                f"task {self.task!r} is not registered; choose one of {', '.join(sorted(TASKS))}."
            )
        check(
            self,
            positive_int=("steps", "n_envs", "n_steps", "batch_size", "n_epochs", "torch_threads"),
            positive=("learning_rate", "clip_range"),
            unit=("gamma", "gae_lambda"),
            nonneg=("ent_coef",),
            widths=("hidden",),
        )

    def validate(self) -> PPOConfig:
        """``self`` (a config validates itself when it is made, in ``__post_init__``)."""
        return self

    def to_json(self) -> dict[str, Any]:
        return asdict(self)


# ----------------------------------------------------------------------------------------- presets
# Presets are named config instances (DESIGN.md conventions, 2); the task is an option (``--task``), not a row.
# quick: PPOConfig's defaults (4 copies x 600 steps per rollout, a multiple of every task's T; gamma 0.995 as
# the terminal cost comes at step T; log-std -0.5 in [-1, 1] action units): 100k steps, minutes on 2 cores.
PPO_QUICK = PPOConfig()
# paper: VERONICA Sec. 5 (Fig. 5): "PPO is trained for 3e6 timesteps" with Stable Baselines 3 (App. D.1); the
# paper names no other PPO setting, so the rest is the quick row. Fig. 5 is kuka3-reach; other tasks take it too.
PPO_PAPER = PPOConfig(steps=3_000_000)
PPO_PRESETS = Presets("PPO", quick=lambda: PPO_QUICK, paper=lambda: PPO_PAPER)
# a resumed run may change these (the new total, the threads); every other field must match the folder's
RESUMABLE_CHANGES = ("steps", "torch_threads")


def matched_steps(run_dir: str | Path) -> tuple[int, dict[str, Any]]:
    """Environment steps equal to a VERONICA/BC run's samples: ``num_trajectories × T × iterations run``.

    ``iterations run`` is the number of records in the run's ``metrics.jsonl`` (ADMM iterations actually
    performed, each solving and fitting on the N trajectories of T steps).

    Returns:
        ``(steps, details)``.

    Raises:
        UsageError: the folder has no usable ``config.json`` or no ``metrics.jsonl`` records.
    """
    path = Path(run_dir)
    if not (path / CONFIG).is_file():
        raise UsageError(
            f"--match-samples {str(path)!r} has no config.json; give a VERONICA or BC run folder."
        )
    cfg = open_run(path).config
    if cfg.get("task") not in TASKS or not isinstance(cfg.get("num_trajectories"), int):
        raise UsageError(
            f"--match-samples: {str(path / 'config.json')!r} needs a registered 'task' and an integer "
            "'num_trajectories' (a VERONICA or BC run)."
        )
    lines = read_metrics(path)
    if not lines:
        raise UsageError(
            f"--match-samples: {str(path)!r} has no metrics.jsonl records (has the run finished?)."
        )
    T = make_task(cfg["task"]).T
    steps = int(cfg["num_trajectories"]) * T * len(lines)
    return steps, {
        "task": cfg["task"],
        "num_trajectories": cfg["num_trajectories"],
        "T": T,
        "iterations": len(lines),
    }


def config_from(
    sets: dict[str, str], match_samples: str | None = None, log=print, preset: str = "quick"
) -> PPOConfig:
    """The PPO config of ``train ppo``: the ``preset`` (:data:`PPO_PRESETS`) with the fields in ``sets``;
    ``match_samples`` (a VERONICA/BC run folder) sets ``task`` and ``steps`` from that run
    (:func:`matched_steps`).

    Raises:
        UsageError: an unknown preset, both ``steps`` and ``match_samples``, a task that differs from the
            run's, or no task.
    """
    from smoothpolicy.config import apply_overrides

    sets = dict(sets)
    base = PPO_PRESETS(preset)
    if match_samples:
        if "steps" in sets:
            raise UsageError("give either --steps or --match-samples, not both.")
        steps, details = matched_steps(match_samples)
        if sets.get("task", details["task"]) != details["task"]:
            raise UsageError(
                f"--task {sets['task']!r} differs from the task {details['task']!r} of --match-samples."
            )
        sets.update(task=details["task"], steps=str(steps), matched_run=match_samples)
        log(f"equal sample count: {details['num_trajectories']} trajectories x T={details['T']} x "
            f"{details['iterations']} iteration(s) = {steps} steps")  # fmt: skip
    if "task" not in sets:
        raise UsageError("--task is required (or --match-samples RUN to take the task of that run).")
    return apply_overrides(base, sets)


# ---------------------------------------------------------------------------------------- conversion
def sb3_to_control_policy(model: Any, vecnorm: Any | None, task: Task, cfg: PPOConfig) -> ControlPolicy:
    """Copy an SB3 PPO actor's mean network (and observation statistics) into a :class:`ControlPolicy`."""
    lb, ub = task.control_limits
    policy = make_policy(
        "mlp", task.obs_dim, task.nu, cfg.hidden, activation="tanh", normalize=vecnorm is not None,
        act_low=lb, act_high=ub,
        extra={"task": task.name, "algorithm": "ppo", "reg": "none", "obs_names": list(task.obs_names)},
    )  # fmt: skip
    sb3 = model.policy
    src = [m for m in sb3.mlp_extractor.policy_net if isinstance(m, torch.nn.Linear)] + [sb3.action_net]
    dst = [m for m in policy.net.net if isinstance(m, torch.nn.Linear)]
    if len(src) != len(dst):
        raise RuntimeError(f"SB3 actor has {len(src)} linear layers; the smoothpolicy MLP has {len(dst)}.")
    centre = torch.as_tensor((ub + lb) / 2.0, dtype=torch.float64)
    half = torch.as_tensor((ub - lb) / 2.0, dtype=torch.float64)
    with torch.no_grad():
        for k, (s, d) in enumerate(zip(src, dst)):
            W, b = s.weight.detach().double().cpu(), s.bias.detach().double().cpu()
            if k == len(src) - 1:
                W, b = half[:, None] * W, half * b + centre
            d.weight.copy_(W.float())
            d.bias.copy_(b.float())
        if vecnorm is not None:
            rms = vecnorm.obs_rms
            policy.normalizer.mean.copy_(torch.as_tensor(rms.mean, dtype=torch.float64))
            policy.normalizer.var.copy_(torch.as_tensor(rms.var, dtype=torch.float64))
            policy.normalizer.count.copy_(torch.as_tensor(float(rms.count), dtype=torch.float64))
            policy.normalizer.eps = float(vecnorm.epsilon)
            policy.normalizer.clip = float(vecnorm.clip_obs)
    return policy.eval()


def make_vec_env(cfg: PPOConfig):
    """``n_envs`` copies of the task's environment (action-rescaled, monitored, resets recorded for
    ``--resume``: :class:`~smoothpolicy.sb3.resume.ResetRecorder`, which changes nothing else), in a
    ``VecNormalize``."""
    import gymnasium as gym
    from gymnasium.wrappers import RescaleAction
    from stable_baselines3.common.monitor import Monitor
    from stable_baselines3.common.vec_env import DummyVecEnv, VecNormalize

    from smoothpolicy.sb3.resume import ResetRecorder
    from smoothpolicy.sim.env import env_id, register_envs

    register_envs()
    eid = env_id(cfg.task)

    def factory():
        return Monitor(RescaleAction(ResetRecorder(gym.make(eid)), -1.0, 1.0), info_keywords=("task_error",))

    venv = DummyVecEnv([factory for _ in range(cfg.n_envs)])
    venv.seed(cfg.seed)
    return VecNormalize(venv, norm_obs=True, norm_reward=cfg.normalize_reward, clip_obs=10.0, gamma=cfg.gamma)


def _recorders(venv: Any) -> list[Any]:
    """The :class:`~smoothpolicy.sb3.resume.ResetRecorder` of each environment of :func:`make_vec_env`."""
    from smoothpolicy.sb3.resume import ResetRecorder

    out = []
    for env in venv.venv.envs:
        while not isinstance(env, ResetRecorder):
            env = env.env
        out.append(env)
    return out


@dataclass(frozen=True)
class PPOResult:
    """What :func:`train` did: the folder, the policy, the environment steps done, whether Ctrl-C stopped it,
    and on ``resume`` whether the continuation is exact (``None`` for a new run)."""

    out_dir: Path
    policy: ControlPolicy
    timesteps: int
    interrupted: bool
    resumed_exactly: bool | None = None


def train(
    cfg: PPOConfig,
    out_dir: str | Path,
    *,
    resume: bool = False,
    progress: bool = True,
    verbose: bool = True,
    preset: str | None = None,
) -> PPOResult:
    """Train PPO and write the run folder (``config.json``, ``metrics.jsonl``, ``checkpoint.pt``, ``policy.pt``,
    ``sb3_model.zip``, ``vecnormalize.pkl``).

    ``metrics.jsonl`` gets one record per rollout: ``iteration`` (the rollout's number), ``timesteps``,
    ``ep_cost_mean`` (mean undiscounted episode cost of the episodes finished in that rollout),
    ``ep_task_error_mean`` (m), ``episodes``, ``time``. ``checkpoint.pt`` is written at every rollout boundary
    and when training ends. Ctrl-C stops training and still writes the policy of the last update
    (``interrupted`` in the result); the checkpoint stays the last boundary's.

    ``resume=True`` continues the ``ppo`` run in ``out_dir`` from its checkpoint up to ``cfg.steps`` in all; its
    config must equal ``cfg`` except for :data:`RESUMABLE_CHANGES`. A new run refuses a folder that holds any
    run (:class:`~smoothpolicy.runs.RunFolder`); every check comes before anything in the folder changes.
    ``preset`` is recorded beside the config.
    """
    from stable_baselines3 import PPO
    from stable_baselines3.common.callbacks import BaseCallback

    from smoothpolicy.runio import progress_bar
    from smoothpolicy.sb3.resume import (
        checkpoint_to_resume,
        load_model,
        reset_as_checkpointed,
        restore_training_state,
        training_state,
    )

    cfg = cfg.validate()
    task = make_task(cfg.task)
    record = cfg.to_json()
    differ = same_config_except(*RESUMABLE_CHANGES)
    state = checkpoint_to_resume(out_dir, "ppo", record, differ, cfg.steps) if resume else None
    # a new run refuses a folder holding any run; on resume, another algorithm or config; SB3 trains on the CPU
    run = RunFolder(
        out_dir, "ppo", record, resume=resume, check=differ, meta={"preset": preset, "device": "cpu"}
    )
    out = run.path
    threads = torch.get_num_threads()
    torch.set_num_threads(cfg.torch_threads)
    venv = make_vec_env(cfg)
    recorders = _recorders(venv)
    t0 = time.perf_counter()
    exact: bool | None = None
    if state is None:
        model = PPO(
            "MlpPolicy", venv, n_steps=cfg.n_steps, batch_size=cfg.batch_size, n_epochs=cfg.n_epochs,
            learning_rate=cfg.learning_rate, gamma=cfg.gamma, gae_lambda=cfg.gae_lambda, clip_range=cfg.clip_range,
            ent_coef=cfg.ent_coef, seed=cfg.seed, device="cpu", verbose=0,
            policy_kwargs=dict(net_arch=dict(pi=list(cfg.hidden), vf=list(cfg.hidden)), activation_fn=torch.nn.Tanh,
                               log_std_init=cfg.log_std_init),
        )  # fmt: skip
        n_records = 0
    else:
        model = load_model(PPO, state, venv)
        restore_training_state(model, state, recorders)
        exact = reset_as_checkpointed(model, state)
        n_records = int(state["metrics_records"])
        run.truncate_metrics(n_records)  # the records after the checkpoint are written again

    def checkpoint() -> None:
        run.save_checkpoint(training_state(model, recorders, metrics_records=n_records))

    class _Log(BaseCallback):
        def __init__(self) -> None:
            super().__init__()
            self.costs: list[float] = []
            self.errors: list[float] = []
            self.last_ckpt = int(model.num_timesteps)
            self.bar = progress_bar(
                total=cfg.steps, desc=f"ppo {cfg.task}", disable=not progress, unit="step", leave=True
            )
            self.bar.update(int(model.num_timesteps))

        def _on_rollout_start(self) -> None:  # after PPO's update, before the next rollout: a boundary
            if self.num_timesteps > self.last_ckpt:
                checkpoint()
                self.last_ckpt = self.num_timesteps

        def _on_step(self) -> bool:
            self.bar.update(cfg.n_envs)
            for info in self.locals.get("infos", []):
                ep = info.get("episode")
                if ep is not None:
                    self.costs.append(-float(ep["r"]))
                    if ep.get("task_error") is not None:
                        self.errors.append(float(ep["task_error"]))
            return True

        def _on_rollout_end(self) -> None:
            nonlocal n_records
            n_records += 1
            rec = {
                "iteration": n_records,
                "timesteps": int(self.num_timesteps),
                "ep_cost_mean": float(np.mean(self.costs)) if self.costs else None,
                "ep_task_error_mean": float(np.mean(self.errors)) if self.errors else None,
                "episodes": len(self.costs),
                "time": time.perf_counter() - t0,
            }
            run.log(rec, tensorboard=False)
            if verbose and not progress:
                print(f"[ppo] {rec['timesteps']} steps: episode cost {rec['ep_cost_mean']}", flush=True)
            self.costs, self.errors = [], []

    interrupted = False
    log = _Log()
    remaining = cfg.steps - int(model.num_timesteps)
    try:
        if remaining > 0:
            model.learn(total_timesteps=remaining, callback=log, progress_bar=False,
                        reset_num_timesteps=state is None)  # fmt: skip
        checkpoint()
    except KeyboardInterrupt:
        interrupted = True
    finally:
        log.bar.close()
        torch.set_num_threads(threads)
    policy = sb3_to_control_policy(model, venv, task, cfg)
    save_policy(policy, run.policy_file())
    buf = io.BytesIO()
    model.save(buf)
    run.write_bytes(SB3_MODEL, buf.getvalue())
    run.write_bytes(VECNORMALIZE, pickle.dumps(venv))
    venv.close()
    if verbose:
        word = "interrupted" if interrupted else "finished"
        how = {None: "", True: " (resumed exactly)", False: " (resumed; a new episode at the resume)"}[exact]
        print(f"[ppo] {word} after {model.num_timesteps} steps{how}; run folder {out}", flush=True)
    return PPOResult(out, policy, int(model.num_timesteps), interrupted, exact)


def with_overrides(cfg: PPOConfig, **overrides: Any) -> PPOConfig:
    """``cfg`` with the given fields replaced (``None`` values ignored), validated."""
    return dataclasses.replace(cfg, **{k: v for k, v in overrides.items() if v is not None}).validate()


__all__ = [
    "PPO_PAPER",
    "PPO_PRESETS",
    "PPO_QUICK",
    "RESUMABLE_CHANGES",
    "PPOConfig",
    "PPOResult",
    "make_vec_env",
    "matched_steps",
    "sb3_to_control_policy",
    "train",
    "with_overrides",
]
