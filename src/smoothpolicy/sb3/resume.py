"""What an SB3 run needs to continue where it stopped, beyond SB3's own ``save``.

SB3's ``save`` keeps the parameters, the optimizers, the counters (``num_timesteps``, ``_n_updates``) and the
settings; its ``load`` then re-seeds Python's, numpy's and torch's global generators, the action space and the
environment with the algorithm's seed, leaves SAC's replay buffer empty, and resets the environment. So a
checkpoint (:func:`training_state`, a dict of tensors, numbers and strings that ``torch.load(weights_only=True)``
reads) also holds:

* the SB3 model file itself (its bytes), so that the model and the rest are one atomic file;
* the global generators' states (torch, numpy's legacy ``np.random``, Python's ``random``), the action space's,
  and the smoothness term's generator;
* SAC's replay buffer contents (the filled part);
* how each environment was last reset (:class:`ResetRecorder`, one per copy of a ``DummyVecEnv``): its seed, or
  its generator's state before that reset, so that the reset a resumed run starts with draws what that reset drew;
* the last observation and episode starts SB3 holds between rollouts, and a ``VecNormalize``'s running
  statistics (:func:`vecnormalize_state`; ``train ppo`` normalizes its observations).

:func:`restore_training_state` puts these back after ``load``; for a ``VecNormalize`` environment
:func:`reset_as_checkpointed` then resets the environment itself (a reset through ``VecNormalize`` would count
the first observation into its statistics a second time) and hands SB3 the observation, so that
``learn(reset_num_timesteps=False)`` starts no reset of its own. When the checkpoint was taken just after an
episode ended (the environment had just been reset), the resumed run is the uninterrupted run bit for bit.
Mid-episode it cannot be: the environment's own state (a MuJoCo ``MjData``, a classic-control ``state``) is in
no SB3 file, so the resumed run starts a new episode there (``exact`` is ``False``) and continues from there.
"""

from __future__ import annotations

import io
import json
import random
from collections.abc import Sequence
from typing import Any

import gymnasium as gym
import numpy as np
import torch

from smoothpolicy.runio import UsageError


def _bitgen_state(gen: np.random.Generator) -> str:
    return json.dumps(gen.bit_generator.state)


def _set_bitgen_state(gen: np.random.Generator, state: str) -> None:
    gen.bit_generator.state = json.loads(state)


def _generator_from(state: str) -> np.random.Generator:
    data = json.loads(state)
    gen = np.random.Generator(getattr(np.random, data["bit_generator"])())
    gen.bit_generator.state = data
    return gen


class ResetRecorder(gym.Wrapper):
    """Passes everything through; remembers how the environment was last reset (its seed, or its generator's
    state just before an unseeded reset), and on :meth:`replay_next_reset` makes the next reset draw the same.

    Without a pending replay it changes nothing: the wrapped environment behaves as without it.
    """

    def __init__(self, env: gym.Env):
        super().__init__(env)
        self.last_reset: str = json.dumps({})
        self._pending: dict[str, Any] | None = None

    def replay_next_reset(self, record: str) -> None:
        """Make the next ``reset`` draw what the reset described by ``record`` (a :attr:`last_reset`) drew."""
        self._pending = json.loads(record)

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        pending, self._pending = self._pending, None
        if pending is not None and "seed" in pending:
            seed = pending["seed"]
        elif pending is not None and "state" in pending:
            self.unwrapped.np_random = _generator_from(pending["state"])
            seed = None
        if seed is not None:
            self.last_reset = json.dumps({"seed": int(seed)})
        else:
            self.last_reset = json.dumps({"state": _bitgen_state(self.unwrapped.np_random)})
        return self.env.reset(seed=seed, options=options)


def _replay_fields(model: Any) -> list[str]:
    buf = model.replay_buffer
    names = ["observations", "actions", "rewards", "dones", "timeouts"]
    if not buf.optimize_memory_usage:
        names.append("next_observations")
    return names


def _recorders(recorder: ResetRecorder | Sequence[ResetRecorder]) -> list[ResetRecorder]:
    return [recorder] if isinstance(recorder, ResetRecorder) else list(recorder)


def training_state(
    model: Any, recorder: ResetRecorder | Sequence[ResetRecorder], **extra: Any
) -> dict[str, Any]:
    """The checkpoint of ``model`` (an SB3 PPO / SAC, or SmoothPPO / SmoothSAC, on a ``DummyVecEnv`` whose
    environments are wrapped in ``recorder``, one per environment, possibly inside a ``VecNormalize``);
    ``extra`` (numbers, strings) is stored beside it."""
    recorders = _recorders(recorder)
    buf = io.BytesIO()
    model.save(buf)
    np_state = np.random.get_state(legacy=False)  # noqa: NPY002 - SB3 draws from numpy's global generator
    np_state["state"] = {"key": np_state["state"]["key"].tolist(), "pos": int(np_state["state"]["pos"])}
    py_version, py_internal, py_gauss = random.getstate()
    state: dict[str, Any] = {
        "sb3_model": torch.frombuffer(bytearray(buf.getvalue()), dtype=torch.uint8),
        "num_timesteps": int(model.num_timesteps),
        "torch_rng": torch.get_rng_state(),
        "numpy_rng": json.dumps(np_state),
        "python_rng": json.dumps([py_version, list(py_internal), py_gauss]),
        "action_space_rng": _bitgen_state(model.action_space.np_random),
        "env_reset": recorders[0].last_reset,
        "env_resets": json.dumps([r.last_reset for r in recorders]),
        "last_obs": torch.zeros(0)
        if model._last_obs is None
        else torch.as_tensor(np.asarray(model._last_obs)),
        **extra,
    }
    if model._last_episode_starts is not None:
        state["last_episode_starts"] = torch.as_tensor(np.asarray(model._last_episode_starts))
    vecnorm = getattr(model, "_vec_normalize_env", None)
    if vecnorm is not None:
        state["vecnormalize"] = vecnormalize_state(vecnorm)
    gen = getattr(model, "_smooth_generator", None)
    if gen is not None:
        state["smooth_rng"] = gen.get_state()
    if getattr(model, "replay_buffer", None) is not None:
        rb = model.replay_buffer
        size = rb.buffer_size if rb.full else rb.pos
        state["replay"] = {name: torch.as_tensor(getattr(rb, name)[:size]) for name in _replay_fields(model)}
        state["replay_pos"], state["replay_full"] = int(rb.pos), bool(rb.full)
    return state


def checkpoint_to_resume(
    out_dir: Any, algorithm: str, record: dict[str, Any], differ: Any, steps: int
) -> dict[str, Any]:
    """The checkpoint that ``--resume`` of an ``algorithm`` run with config ``record`` (JSON) and ``steps`` in
    all continues from; every check before anything in ``out_dir`` changes: the folder holds an
    ``algorithm`` run whose config ``differ(saved, record)`` finds no difference to, a ``checkpoint.pt``, and
    at most ``steps`` steps done.

    Raises:
        UsageError: one sentence naming what is wrong (exit 2).
    """
    from smoothpolicy.runs import RunFolder

    saved = RunFolder(out_dir, algorithm, None, resume=True, check=lambda old, _: differ(old, record))
    if not saved.has_checkpoint():
        raise UsageError(
            f"--resume: {str(saved.path)!r} holds no checkpoint.pt to continue from; start a new run without "
            "--resume in a new folder."
        )
    state = saved.load_checkpoint()
    if steps < int(state["num_timesteps"]):
        raise UsageError(
            f"--steps {steps} is below the {int(state['num_timesteps'])} steps the run in "
            f"{str(saved.path)!r} already did; give the new total."
        )
    return state


def load_model(cls: type, state: dict[str, Any], env: Any) -> Any:
    """SB3's ``load`` of the model bytes in ``state`` onto ``env`` (CPU)."""
    return cls.load(io.BytesIO(state["sb3_model"].numpy().tobytes()), env=env, device="cpu")


def restore_training_state(
    model: Any, state: dict[str, Any], recorder: ResetRecorder | Sequence[ResetRecorder]
) -> None:
    """Put back, after ``load``, what SB3's file does not hold (see the module docstring); the next reset of
    each environment (``learn(..., reset_num_timesteps=False)``'s, or :func:`reset_as_checkpointed`) draws as
    the checkpoint's last reset of it did."""
    recorders = _recorders(recorder)
    resets = json.loads(state["env_resets"]) if "env_resets" in state else [state["env_reset"]]
    if len(resets) != len(recorders):
        raise ValueError(f"the checkpoint has {len(resets)} environments, the model {len(recorders)}")
    if "replay" in state:
        rb = model.replay_buffer
        for name, values in state["replay"].items():
            getattr(rb, name)[: values.shape[0]] = values.numpy()
        rb.pos, rb.full = int(state["replay_pos"]), bool(state["replay_full"])
    _set_bitgen_state(model.action_space.np_random, state["action_space_rng"])
    if "smooth_rng" in state:
        model._generator().set_state(state["smooth_rng"])
    for rec, reset in zip(recorders, resets):
        rec.replay_next_reset(reset)
    torch.set_rng_state(state["torch_rng"])
    np_state = json.loads(state["numpy_rng"])
    np_state["state"]["key"] = np.asarray(np_state["state"]["key"], dtype=np.uint32)
    np.random.set_state(np_state)  # noqa: NPY002 - SB3 draws from numpy's global generator
    py_version, py_internal, py_gauss = json.loads(state["python_rng"])
    random.setstate((py_version, tuple(py_internal), py_gauss))


def vecnormalize_state(vecnorm: Any) -> dict[str, Any]:
    """A ``VecNormalize``'s running statistics (observations, returns) and running returns, as tensors."""
    out: dict[str, Any] = {"returns": torch.as_tensor(np.asarray(vecnorm.returns, dtype=np.float64))}
    for name in ("obs_rms", "ret_rms"):
        rms = getattr(vecnorm, name)
        out[name] = {"mean": torch.as_tensor(np.asarray(rms.mean, dtype=np.float64)),
                     "var": torch.as_tensor(np.asarray(rms.var, dtype=np.float64)), "count": float(rms.count)}  # fmt: skip
    return out


def _set_vecnormalize_state(vecnorm: Any, state: dict[str, Any], *, returns: bool) -> None:
    for name in ("obs_rms", "ret_rms"):
        rms = getattr(vecnorm, name)
        rms.mean = state[name]["mean"].numpy().copy()
        rms.var = state[name]["var"].numpy().copy()
        rms.count = float(state[name]["count"])
    if returns:
        vecnorm.returns = state["returns"].numpy().copy()


def reset_as_checkpointed(model: Any, state: dict[str, Any]) -> bool:
    """After :func:`restore_training_state`, for a model whose environment is a ``VecNormalize``: reset the
    environments below it (each replays its checkpointed reset), put the normalization statistics back and
    give SB3 the normalized observation as its last one, so that ``learn(reset_num_timesteps=False)`` does not
    reset again.

    Returns:
        Whether the continuation is exact: the replayed reset gives the checkpoint's last observation (the
        checkpoint was taken right after every environment's episode ended). Otherwise a new episode starts
        in every environment (the simulators' states are in no file), with zero running returns.
    """
    vecnorm = model._vec_normalize_env
    raw = vecnorm.venv.reset()
    vecnorm.old_obs = raw
    _set_vecnormalize_state(vecnorm, state["vecnormalize"], returns=False)
    obs = vecnorm.normalize_obs(raw)
    exact = bool(np.array_equal(obs, state["last_obs"].numpy()))
    vecnorm.returns = np.zeros(vecnorm.num_envs)
    if exact:
        _set_vecnormalize_state(vecnorm, state["vecnormalize"], returns=True)
    model._last_obs = obs
    starts = state.get("last_episode_starts")
    model._last_episode_starts = (
        starts.numpy().copy() if exact and starts is not None else np.ones((vecnorm.num_envs,), dtype=bool)
    )
    model._last_original_obs = raw
    return exact
