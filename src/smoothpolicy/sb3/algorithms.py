"""``SmoothPPO`` and ``SmoothSAC``: Stable-Baselines3's PPO and SAC with a smoothness term on the actor.

Neither copies SB3's training loop. Each overrides ``train()`` only to wrap it: for the duration of SB3's own
``train()`` the tensor SB3 builds its actor loss from is replaced by :func:`~smoothpolicy.sb3.penalty.carry_penalty`
of it, so ``loss.backward()`` gives the gradient of ``loss + α·reg + β·temporal`` (PPO: the instance's
``policy.evaluate_actions``, before gradient clipping; SAC: ``actor.action_log_prob`` on the batch's
observations, the call outside ``no_grad``). The wrappers are removed when ``train()`` returns; with both
coefficients 0 nothing is wrapped and the algorithm is SB3's, bit for bit.

``spectral_norm=True`` puts ``torch.nn.utils.parametrizations.spectral_norm`` on each linear layer of the
actor's action path (PPO: ``mlp_extractor.policy_net`` and ``action_net``; SAC: ``actor.latent_pi`` and
``actor.mu``; not SAC's ``log_std`` head, not the value function or the critics), right after SB3 builds the
policy and its optimizers (the parametrization keeps the same ``Parameter`` objects, so SB3's optimizers train
them). SB3's ``save`` stores the parametrized state dict (``...parametrizations.weight.original`` and the power
iteration's ``_u``/``_v``), and ``load`` rebuilds the parametrization before loading it. Off (the default),
nothing is touched.

The penalty is logged as ``train/smoothness`` (``α·reg + β·temporal``, mean over the gradient steps of the
update), its parts as ``train/smoothness_reg`` and ``train/smoothness_temporal`` (unweighted).
Consecutive observations for the temporal term: PPO, pairs ``(o_t, o_{t+1})`` of one environment copy in the
rollout that an episode start does not separate, a random draw of the mini-batch's size per gradient step;
SAC, the replay batch's ``(observations, next_observations)``.
"""

from __future__ import annotations

import math
from typing import Any

import numpy as np
import torch
from stable_baselines3 import PPO, SAC

from smoothpolicy.sb3.penalty import carry_penalty, ppo_actor, sac_actor, smoothness_terms
from smoothpolicy.smoothness import SmoothnessRegularizer

_NOT_SAVED = ["_smooth_generator", "_smooth_pairs", "_smooth_log"]


def _coef(name: str, value: float) -> float:
    if (
        isinstance(value, bool)
        or not isinstance(value, (int, float))
        or not math.isfinite(value)
        or value < 0
    ):
        raise ValueError(f"{name} must be a finite number >= 0, got {value!r}.")
    return float(value)


class _Smoothing:
    """State and helpers shared by SmoothPPO and SmoothSAC (a mixin in front of the SB3 class)."""

    smoothness: SmoothnessRegularizer | None
    smoothness_coef: float
    temporal_coef: float
    smoothness_last: float | None = None  # the last update's train/smoothness

    spectral_norm: bool = False

    def _init_smoothing(
        self, smoothness, smoothness_coef: float, temporal_coef: float, spectral_norm: bool
    ) -> None:
        if not isinstance(spectral_norm, bool):
            raise ValueError(f"spectral_norm must be True or False, got {spectral_norm!r}.")
        self.spectral_norm = spectral_norm
        if smoothness is not None and not isinstance(smoothness, SmoothnessRegularizer):
            raise ValueError(
                f"smoothness must be a SmoothnessRegularizer or None, got {type(smoothness).__name__}."
            )
        self.smoothness = smoothness
        self.smoothness_coef = _coef("smoothness_coef", smoothness_coef)
        self.temporal_coef = _coef("temporal_coef", temporal_coef)

    @property
    def smoothing_active(self) -> bool:
        """Whether a penalty is added (a coefficient > 0 with something to weigh)."""
        reg = self.smoothness is not None and self.smoothness.kind != "none" and self.smoothness_coef > 0
        return reg or self.temporal_coef > 0

    def _needs_pairs(self) -> bool:
        return self.temporal_coef > 0 or (
            self.smoothness is not None and self.smoothness.needs_next and self.smoothness_coef > 0
        )

    def _generator(self) -> torch.Generator:
        gen = getattr(self, "_smooth_generator", None)
        if gen is None:  # seeded from the algorithm's seed; recreated (not restored) after load
            gen = torch.Generator(device=self.device).manual_seed(int(self.seed or 0) * 7_919 + 17)
            self._smooth_generator = gen
        return gen

    def _penalty(self, actor, obs: torch.Tensor, pairs) -> torch.Tensor:
        total, reg, temporal = smoothness_terms(
            actor, obs, pairs, self.smoothness, self.smoothness_coef, self.temporal_coef, self._generator()
        )
        self._smooth_log.append((float(total.detach()), reg, temporal))
        return total

    def _record_smoothness(self) -> None:
        if self._smooth_log:
            arr = np.asarray(self._smooth_log)
            self.logger.record("train/smoothness", float(arr[:, 0].mean()))
            self.logger.record("train/smoothness_reg", float(arr[:, 1].mean()))
            self.logger.record("train/smoothness_temporal", float(arr[:, 2].mean()))
            self.smoothness_last = float(arr[:, 0].mean())
        self._smooth_log = []

    def actor_linears(self) -> list[torch.nn.Linear]:
        """The linear layers of the actor's action path, input to output (those ``spectral_norm`` normalizes)."""
        raise NotImplementedError

    def _setup_smoothing(self) -> None:
        """After SB3's ``_setup_model``: reset the log, check the space, normalize the actor if asked."""
        self._smooth_log = []
        self._check_obs_space()
        if self.spectral_norm:
            for layer in self.actor_linears():
                if not torch.nn.utils.parametrize.is_parametrized(layer, "weight"):
                    torch.nn.utils.parametrizations.spectral_norm(layer)

    def _check_obs_space(self) -> None:
        from gymnasium import spaces

        if self.smoothing_active and not isinstance(self.observation_space, spaces.Box):
            raise ValueError(
                f"a smoothness term needs a Box observation space (perturbable vectors), got {self.observation_space}."
            )

    def _excluded_save_params(self) -> list[str]:
        return super()._excluded_save_params() + _NOT_SAVED  # type: ignore[misc]


class SmoothPPO(_Smoothing, PPO):
    """SB3 PPO with ``α·smoothness(actor, obs) + β·temporal`` added to its loss.

    Args:
        policy, env: as for :class:`stable_baselines3.PPO`.
        smoothness: a :class:`~smoothpolicy.smoothness.SmoothnessRegularizer` on the actor's deterministic
            output (mean action, or action probabilities for a Discrete space), or ``None``.
        smoothness_coef: α.
        temporal_coef: β of CAPS' temporal term on consecutive rollout observations.
        spectral_norm: spectral normalization of ``mlp_extractor.policy_net``'s and ``action_net``'s layers.
        **ppo_kwargs: every other argument of :class:`stable_baselines3.PPO`.
    """

    def __init__(self, policy, env, *, smoothness: SmoothnessRegularizer | None = None,
                 smoothness_coef: float = 0.0, temporal_coef: float = 0.0, spectral_norm: bool = False,
                 **ppo_kwargs: Any):  # fmt: skip
        self._init_smoothing(smoothness, smoothness_coef, temporal_coef, spectral_norm)
        self._smooth_log: list = []
        super().__init__(policy, env, **ppo_kwargs)

    def _setup_model(self) -> None:
        super()._setup_model()
        self._setup_smoothing()

    def actor_linears(self) -> list[torch.nn.Linear]:
        net = self.policy.mlp_extractor.policy_net
        return [m for m in net.modules() if isinstance(m, torch.nn.Linear)] + [self.policy.action_net]

    def _rollout_pairs(self) -> tuple[torch.Tensor, torch.Tensor] | None:
        buf = self.rollout_buffer
        if buf.generator_ready:  # SB3 flattens the buffer on its first get(); read it before
            raise RuntimeError("the rollout buffer was already flattened; pairs must be read before train().")
        obs, starts = buf.observations, buf.episode_starts  # (n_steps, n_envs, *obs_shape), (n_steps, n_envs)
        keep = starts[1:] == 0
        if not keep.any():
            return None
        x = torch.as_tensor(obs[:-1][keep], device=self.device).float()
        xn = torch.as_tensor(obs[1:][keep], device=self.device).float()
        return x, xn

    def train(self) -> None:
        if not self.smoothing_active:
            return super().train()
        pairs = self._rollout_pairs() if self._needs_pairs() else None
        original = self.policy.evaluate_actions
        actor = ppo_actor(self.policy)
        gen = self._generator()

        def evaluate_actions(obs, actions):
            values, log_prob, entropy = original(obs, actions)
            batch = None
            if pairs is not None:
                idx = torch.randint(pairs[0].shape[0], (obs.shape[0],), generator=gen, device=gen.device)
                batch = (pairs[0][idx], pairs[1][idx])
            return values, carry_penalty(log_prob, self._penalty(actor, obs, batch)), entropy

        self.policy.evaluate_actions = evaluate_actions  # this instance only, for this call
        try:
            super().train()
        finally:
            del self.policy.evaluate_actions
        self._record_smoothness()


class SmoothSAC(_Smoothing, SAC):
    """SB3 SAC with ``α·smoothness(actor, obs) + β·temporal`` added to its actor loss.

    Args:
        policy, env: as for :class:`stable_baselines3.SAC`.
        smoothness: a :class:`~smoothpolicy.smoothness.SmoothnessRegularizer` on the deterministic action
            ``tanh(mean)`` (in ``[-1, 1]``), or ``None``.
        smoothness_coef: α.
        temporal_coef: β of CAPS' temporal term on the replay batch's ``(obs, next_obs)``.
        spectral_norm: spectral normalization of ``actor.latent_pi``'s and ``actor.mu``'s layers.
        **sac_kwargs: every other argument of :class:`stable_baselines3.SAC`.
    """

    def __init__(self, policy, env, *, smoothness: SmoothnessRegularizer | None = None,
                 smoothness_coef: float = 0.0, temporal_coef: float = 0.0, spectral_norm: bool = False,
                 **sac_kwargs: Any):  # fmt: skip
        self._init_smoothing(smoothness, smoothness_coef, temporal_coef, spectral_norm)
        self._smooth_log: list = []
        super().__init__(policy, env, **sac_kwargs)

    def _setup_model(self) -> None:
        super()._setup_model()
        self._setup_smoothing()

    def actor_linears(self) -> list[torch.nn.Linear]:
        net = self.actor.latent_pi
        return [m for m in net.modules() if isinstance(m, torch.nn.Linear)] + [self.actor.mu]

    def train(self, gradient_steps: int, batch_size: int = 64) -> None:
        if not self.smoothing_active:
            return super().train(gradient_steps, batch_size)
        buffer, actor_module = self.replay_buffer, self.actor
        sample, original = buffer.sample, actor_module.action_log_prob
        actor = sac_actor(actor_module)
        last: dict[str, Any] = {}

        def sample_and_keep(*args, **kwargs):
            last["batch"] = batch = sample(*args, **kwargs)
            return batch

        def action_log_prob(obs, *args, **kwargs):
            actions, log_prob = original(obs, *args, **kwargs)
            if not torch.is_grad_enabled():  # the target's next-state actions: no penalty there
                return actions, log_prob
            batch = last.get("batch")
            pairs = (
                (obs, batch.next_observations) if batch is not None and obs is batch.observations else None
            )
            return actions, carry_penalty(log_prob, self._penalty(actor, obs, pairs))

        buffer.sample, actor_module.action_log_prob = sample_and_keep, action_log_prob
        try:
            super().train(gradient_steps, batch_size)
        finally:
            del buffer.sample, actor_module.action_log_prob
        self._record_smoothness()
