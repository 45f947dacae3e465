"""Small helpers around Gymnasium's MuJoCo environments: validated ``make``, batched sampling, evaluation.

Everything Gymnasium-specific used by the imitation algorithms (``trpo``, ``gail``) stays here: the
environment id check, the seeding discipline, how an episode ends (``terminated`` vs ``truncated``) and
how a batch of transitions is stored for GAE.

Shapes: ``obs: (n, obs_dim)``, ``act: (n, act_dim)``; ``n`` is the number of transitions in a batch.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass
from typing import Any

import numpy as np
import torch

from smoothpolicy.runio import UsageError

# The tasks of SPaCIL (Gymnasium's v5 versions of the paper's v2 tasks).
SPACIL_ENVS = ("Reacher-v5", "Hopper-v5", "Walker2d-v5", "HalfCheetah-v5", "Ant-v5")


def check_env_id(env_id: str) -> str:
    """Return ``env_id`` if Gymnasium knows it, else raise :class:`UsageError` with one clear sentence."""
    import gymnasium as gym

    if not isinstance(env_id, str) or env_id not in gym.registry:
        raise UsageError(
            f"--env {env_id!r} is not a registered Gymnasium environment; "
            f"use one of {', '.join(SPACIL_ENVS)} (or another id from gymnasium.registry)."
        )
    return env_id


def make_env(env_id: str, seed: int | None = None, **kwargs: Any):
    """A Gymnasium environment with a checked id, reset once with ``seed`` (when given).

    Ant's default observation (105 entries in v5) excludes contact forces, as Gymnasium does.
    """
    import gymnasium as gym

    check_env_id(env_id)
    env = gym.make(env_id, **kwargs)
    if seed is not None:
        env.reset(seed=int(seed))
        env.action_space.seed(int(seed))
    return env


@dataclass(frozen=True)
class EnvInfo:
    """What a policy needs to know about an environment.

    Attributes:
        env_id: Gymnasium id, e.g. ``Hopper-v5``.
        obs_dim: observation size.
        act_dim: action size.
        act_low: lower action limits.
        act_high: upper action limits.
        max_episode_steps: time limit of an episode.
        gymnasium_version: version of the installed gymnasium.
        mujoco_version: version of the installed mujoco (``None`` if absent).
    """

    env_id: str
    obs_dim: int
    act_dim: int
    act_low: tuple[float, ...]
    act_high: tuple[float, ...]
    max_episode_steps: int
    gymnasium_version: str
    mujoco_version: str | None


def env_info(env_id: str) -> EnvInfo:
    """Dimensions, limits and versions of ``env_id`` (raises :class:`UsageError` on a bad id)."""
    import gymnasium as gym

    env = make_env(env_id)
    try:
        try:
            import mujoco

            mj_version: str | None = mujoco.__version__
        except ImportError:  # pragma: no cover
            mj_version = None
        obs_space, act_space = env.observation_space, env.action_space
        if len(obs_space.shape) != 1 or len(act_space.shape) != 1:
            raise UsageError(
                f"--env {env_id!r} has observation shape {obs_space.shape} and action shape "
                f"{act_space.shape}; only flat Box observations and actions are supported."
            )
        return EnvInfo(
            env_id=env_id,
            obs_dim=int(obs_space.shape[0]),
            act_dim=int(act_space.shape[0]),
            act_low=tuple(float(v) for v in act_space.low),
            act_high=tuple(float(v) for v in act_space.high),
            max_episode_steps=int(env.spec.max_episode_steps or 1000),
            gymnasium_version=gym.__version__,
            mujoco_version=mj_version,
        )
    finally:
        env.close()


@dataclass(frozen=True)
class Batch:
    """Transitions of several environments, stored environment by environment (each a contiguous segment).

    Attributes:
        obs: ``(n, obs_dim)`` raw observations.
        act: ``(n, act_dim)`` actions as sampled (before clipping to the limits).
        act_env: ``(n, act_dim)`` actions sent to the environment (clipped).
        next_obs: ``(n, obs_dim)`` raw next observations (the true final observation at an episode end).
        reward: ``(n,)`` environment reward.
        terminated: ``(n,)`` the episode ended in a terminal state (no bootstrapping).
        end: ``(n,)`` the trajectory segment ends here (terminated, truncated, or end of the batch);
            GAE does not look past an ``end``.
        done: ``(n,)`` the episode ended here (terminated or truncated; not the batch's cut): what a
            running discounted return resets on (:class:`~smoothpolicy.algorithms.trpo.RewardScaler`).
        episode_returns: environment returns of the episodes completed in this batch.
        episode_lengths: lengths of the episodes completed in this batch.
    """

    obs: np.ndarray
    act: np.ndarray
    act_env: np.ndarray
    next_obs: np.ndarray
    reward: np.ndarray
    terminated: np.ndarray
    end: np.ndarray
    done: np.ndarray
    episode_returns: np.ndarray
    episode_lengths: np.ndarray

    @property
    def size(self) -> int:
        return int(self.obs.shape[0])


class VecSampler:
    """``num_envs`` copies of an environment stepped in lock-step with one batched policy call per step.

    Episodes continue across calls to :meth:`sample` (like Stable-Baselines3's rollout buffer); an
    episode in flight at the end of a batch is cut there and bootstrapped by the value function.

    Args:
        env_id: Gymnasium id.
        num_envs: number of environment copies.
        seed: seeds copy ``i`` with ``seed + i`` (their first reset); later resets continue each
            copy's own random stream.
    """

    def __init__(self, env_id: str, num_envs: int, seed: int):
        if int(num_envs) < 1:
            raise UsageError(f"num_envs must be a positive integer, got {num_envs!r}.")
        self.envs = [make_env(env_id) for _ in range(int(num_envs))]
        self.obs = np.stack([env.reset(seed=int(seed) + i)[0] for i, env in enumerate(self.envs)])
        self.act_low = self.envs[0].action_space.low.astype(np.float64)
        self.act_high = self.envs[0].action_space.high.astype(np.float64)
        self._ret = np.zeros(len(self.envs))
        self._len = np.zeros(len(self.envs), dtype=np.int64)

    @property
    def num_envs(self) -> int:
        return len(self.envs)

    def sample(self, act_fn: Callable[[np.ndarray], np.ndarray], steps: int) -> Batch:
        """Collect at least ``steps`` transitions (``ceil(steps / num_envs)`` per copy).

        Args:
            act_fn: ``obs: (num_envs, obs_dim) -> act: (num_envs, act_dim)``, the sampled actions.
            steps: total number of transitions wanted.
        """
        n_env = self.num_envs
        per_env = -(-int(steps) // n_env)
        obs_dim = self.obs.shape[1]
        shape_o = (per_env, n_env, obs_dim)
        obs_buf, next_buf = np.zeros(shape_o), np.zeros(shape_o)
        act_buf: np.ndarray | None = None
        env_buf: np.ndarray | None = None
        rew = np.zeros((per_env, n_env))
        term = np.zeros((per_env, n_env), dtype=bool)
        end = np.zeros((per_env, n_env), dtype=bool)
        ep_returns: list[float] = []
        ep_lengths: list[int] = []
        for t in range(per_env):
            act = np.asarray(act_fn(self.obs), dtype=np.float64)
            if act_buf is None:
                act_buf = np.zeros((per_env, n_env, act.shape[1]))
                env_buf = np.zeros_like(act_buf)
            act_env = np.clip(act, self.act_low, self.act_high)
            obs_buf[t], act_buf[t], env_buf[t] = self.obs, act, act_env
            for i, env in enumerate(self.envs):
                nxt, r, terminated, truncated, _ = env.step(act_env[i].astype(np.float32))
                next_buf[t, i] = nxt
                rew[t, i], term[t, i] = r, terminated
                end[t, i] = terminated or truncated
                self._ret[i] += r
                self._len[i] += 1
                if terminated or truncated:
                    ep_returns.append(float(self._ret[i]))
                    ep_lengths.append(int(self._len[i]))
                    self._ret[i], self._len[i] = 0.0, 0
                    nxt, _ = env.reset()
                self.obs[i] = nxt
        done = end.copy()
        end[-1] = True

        def flat(a: np.ndarray) -> np.ndarray:  # (T, E, ...) -> (E*T, ...), environment by environment
            return np.ascontiguousarray(np.swapaxes(a, 0, 1)).reshape(n_env * per_env, *a.shape[2:])

        assert act_buf is not None and env_buf is not None
        return Batch(
            obs=flat(obs_buf),
            act=flat(act_buf),
            act_env=flat(env_buf),
            next_obs=flat(next_buf),
            reward=flat(rew),
            terminated=flat(term),
            end=flat(end),
            done=flat(done),
            episode_returns=np.asarray(ep_returns, dtype=np.float64),
            episode_lengths=np.asarray(ep_lengths, dtype=np.int64),
        )

    def close(self) -> None:
        for env in self.envs:
            env.close()


@dataclass(frozen=True)
class Episodes:
    """Complete episodes of one policy.

    Attributes:
        obs: list of ``(T_i, obs_dim)`` observations (the state each action was taken in).
        act: list of ``(T_i, act_dim)`` actions sent to the environment.
        returns: ``(N,)`` environment returns.
        lengths: ``(N,)`` episode lengths.
    """

    obs: list[np.ndarray]
    act: list[np.ndarray]
    returns: np.ndarray
    lengths: np.ndarray


def run_episodes(
    policy: Callable[[torch.Tensor], torch.Tensor],
    env_id: str,
    episodes: int,
    seed: int,
    *,
    num_envs: int = 8,
    noise_std: torch.Tensor | None = None,
    generator: torch.Generator | None = None,
    progress: bool = False,
) -> Episodes:
    """Run ``episodes`` complete episodes of ``policy`` (batched over ``num_envs`` copies).

    Episode ``k`` starts from ``env.reset(seed=seed + k)``, so the result does not depend on
    ``num_envs``. The action is ``policy(obs)`` (e.g. the mean action of a Gaussian policy), plus
    ``noise_std * N(0, 1)`` when ``noise_std`` is given, clipped to the action limits.

    Args:
        policy: ``obs: (b, obs_dim) float32 tensor -> act: (b, act_dim)``.
        env_id: Gymnasium id.
        episodes: number of episodes.
        seed: base seed of the episodes' resets.
        num_envs: environment copies stepped together.
        noise_std: ``(act_dim,)`` standard deviation of Gaussian action noise (``None``: none).
        generator: random stream of the action noise.
        progress: show a tqdm bar over episodes.
    """
    from smoothpolicy.runio import progress_bar

    episodes = int(episodes)
    if episodes < 1:
        raise UsageError(f"episodes must be a positive integer, got {episodes!r}.")
    envs = [make_env(env_id) for _ in range(min(int(num_envs), episodes))]
    low = envs[0].action_space.low.astype(np.float64)
    high = envs[0].action_space.high.astype(np.float64)
    next_episode = 0
    slot_ep = [-1] * len(envs)
    cur_obs: list[list[np.ndarray]] = [[] for _ in envs]
    cur_act: list[list[np.ndarray]] = [[] for _ in envs]
    cur_ret = [0.0] * len(envs)
    done: dict[int, tuple[np.ndarray, np.ndarray, float]] = {}
    obs = np.zeros((len(envs), envs[0].observation_space.shape[0]))
    for i, env in enumerate(envs):
        obs[i] = env.reset(seed=int(seed) + next_episode)[0]
        slot_ep[i] = next_episode
        next_episode += 1
    bar = progress_bar(total=episodes, desc=f"episodes {env_id}", unit="episode", disable=not progress)
    try:
        while len(done) < episodes:
            active = [i for i in range(len(envs)) if slot_ep[i] >= 0]
            with torch.no_grad():
                act_t = policy(torch.as_tensor(obs[active], dtype=torch.float32))
                if noise_std is not None:
                    noise = torch.randn(act_t.shape, generator=generator)
                    act_t = act_t + noise * noise_std.to(act_t.dtype)
            act = np.clip(act_t.double().numpy(), low, high)
            for j, i in enumerate(active):
                cur_obs[i].append(obs[i].copy())
                cur_act[i].append(act[j])
                nxt, r, terminated, truncated, _ = envs[i].step(act[j].astype(np.float32))
                cur_ret[i] += float(r)
                obs[i] = nxt
                if terminated or truncated:
                    done[slot_ep[i]] = (np.stack(cur_obs[i]), np.stack(cur_act[i]), cur_ret[i])
                    bar.update(1)
                    cur_obs[i], cur_act[i], cur_ret[i] = [], [], 0.0
                    if next_episode < episodes:
                        obs[i] = envs[i].reset(seed=int(seed) + next_episode)[0]
                        slot_ep[i] = next_episode
                        next_episode += 1
                    else:
                        slot_ep[i] = -1
    finally:
        bar.close()
        for env in envs:
            env.close()
    order = sorted(done)
    return Episodes(
        obs=[done[k][0] for k in order],
        act=[done[k][1] for k in order],
        returns=np.asarray([done[k][2] for k in order]),
        lengths=np.asarray([len(done[k][0]) for k in order], dtype=np.int64),
    )
