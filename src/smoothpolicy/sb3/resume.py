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
* how the environment was last reset (:class:`ResetRecorder`): its seed, or its generator's state before that
  reset, so that the reset a resumed run starts with draws what that reset drew.

:func:`restore_training_state` puts these back after ``load``. When the checkpoint was taken just after an
episode ended (the environment had just been reset), the resumed run is the uninterrupted run bit for bit.
Mid-episode it cannot be: the environment's own state (a MuJoCo ``MjData``, a classic-control ``state``) is in
no SB3 file, so the resumed run starts a new episode there (``exact`` is ``False``) and continues from there.
"""

from __future__ import annotations

import io
import json
import random
from typing import Any

import gymnasium as gym
import numpy as np
import torch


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


def training_state(model: Any, recorder: ResetRecorder, **extra: Any) -> dict[str, Any]:
    """The checkpoint of ``model`` (a SmoothPPO / SmoothSAC on a ``DummyVecEnv`` of one environment wrapped in
    ``recorder``); ``extra`` (numbers, strings) is stored beside it."""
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
        "env_reset": recorder.last_reset,
        "last_obs": torch.zeros(0)
        if model._last_obs is None
        else torch.as_tensor(np.asarray(model._last_obs)),
        **extra,
    }
    gen = getattr(model, "_smooth_generator", None)
    if gen is not None:
        state["smooth_rng"] = gen.get_state()
    if getattr(model, "replay_buffer", None) is not None:
        rb = model.replay_buffer
        size = rb.buffer_size if rb.full else rb.pos
        state["replay"] = {name: torch.as_tensor(getattr(rb, name)[:size]) for name in _replay_fields(model)}
        state["replay_pos"], state["replay_full"] = int(rb.pos), bool(rb.full)
    return state


def load_model(cls: type, state: dict[str, Any], env: Any) -> Any:
    """SB3's ``load`` of the model bytes in ``state`` onto ``env`` (CPU)."""
    return cls.load(io.BytesIO(state["sb3_model"].numpy().tobytes()), env=env, device="cpu")


def restore_training_state(model: Any, state: dict[str, Any], recorder: ResetRecorder) -> None:
    """Put back, after ``load``, what SB3's file does not hold (see the module docstring); the next
    ``learn(..., reset_num_timesteps=False)`` resets the environment as the checkpoint's last reset did."""
    if "replay" in state:
        rb = model.replay_buffer
        for name, values in state["replay"].items():
            getattr(rb, name)[: values.shape[0]] = values.numpy()
        rb.pos, rb.full = int(state["replay_pos"]), bool(state["replay_full"])
    _set_bitgen_state(model.action_space.np_random, state["action_space_rng"])
    if "smooth_rng" in state:
        model._generator().set_state(state["smooth_rng"])
    recorder.replay_next_reset(state["env_reset"])
    torch.set_rng_state(state["torch_rng"])
    np_state = json.loads(state["numpy_rng"])
    np_state["state"]["key"] = np.asarray(np_state["state"]["key"], dtype=np.uint32)
    np.random.set_state(np_state)  # noqa: NPY002 - SB3 draws from numpy's global generator
    py_version, py_internal, py_gauss = json.loads(state["python_rng"])
    random.setstate((py_version, tuple(py_internal), py_gauss))
