"""The disturbances of VERONICA §4 ("Policy Robustness"): sensor noise, transition noise, model mismatch.

A :class:`Disturbance` is parsed from a string (the ``--disturbance`` option):

* ``none`` — the nominal simulation;
* ``sensor:ζ`` — every observed state ``x`` is replaced by ``x + δ`` with ``δ ~ U([-ζ, ζ]^nx)`` (an
  ℓ∞ ball of radius ζ) before the observation is built; the goal part of the observation is exact;
* ``transition:ζ`` — the same noise is added to the simulator's state after every step
  (VERONICA's "environment uncertainty");
* ``mass:Δ`` — the robot's links are ``Δ`` kg heavier (``mass:-0.25``: every link 0.25 kg lighter,
  floored at the task's ``min_link_mass``); the MuJoCo model is compiled anew from the task's rewritten
  robot description (:meth:`Task.mismatch_variant`), so the inertias and every derived constant
  are consistent (no ``body_mass`` edit without ``mj_setConst``).

Noise is drawn up front for a whole batch of episodes from a seeded ``numpy.random.Generator``
(:func:`draw_noise`), so two policies evaluated with the same seed see the same noise: comparisons
are paired. A noise radius of 0 gives exactly the undisturbed rollout.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Literal

import numpy as np

from smoothpolicy.runio import UsageError
from smoothpolicy.tasks import Task

DisturbanceKind = Literal["none", "sensor", "transition", "mass"]
KINDS: tuple[str, ...] = ("none", "sensor", "transition", "mass")
_ACCEPTED = "none, sensor:ZETA, transition:ZETA or mass:DELTA (e.g. sensor:0.01, mass:-0.25)"


@dataclass(frozen=True)
class Disturbance:
    """One disturbance of the robustness protocol.

    Attributes:
        kind: ``none``, ``sensor`` (observation noise), ``transition`` (state-transition noise) or
            ``mass`` (model mismatch).
        value: the noise radius ζ (state units, ℓ∞) for ``sensor``/``transition``; the link-mass change
            Δ (kg) for ``mass``; 0 for ``none``.
    """

    kind: DisturbanceKind = "none"
    value: float = 0.0

    def __post_init__(self) -> None:
        if self.kind not in KINDS:
            raise UsageError(f"disturbance kind {self.kind!r} is not known; accepted: {_ACCEPTED}.")
        if not math.isfinite(self.value):
            raise UsageError(f"disturbance value must be a finite number, got {self.value!r}.")
        if self.kind in ("sensor", "transition") and self.value < 0:
            raise UsageError(f"{self.kind} noise radius must be >= 0, got {self.value!r}.")
        if self.kind == "none" and self.value != 0:
            raise UsageError(f"disturbance 'none' takes no value, got {self.value!r}.")

    @property
    def label(self) -> str:
        """The string form, e.g. ``sensor:0.01`` (parses back to the same disturbance)."""
        return "none" if self.kind == "none" else f"{self.kind}:{self.value:g}"

    @property
    def slug(self) -> str:
        """File-name form, e.g. ``sensor_0.01`` (the evaluation file is ``eval-<slug>.json``)."""
        return "none" if self.kind == "none" else f"{self.kind}_{self.value:g}"

    @property
    def noise_radius(self) -> float:
        """ζ of a sensor or transition disturbance, else 0."""
        return float(self.value) if self.kind in ("sensor", "transition") else 0.0

    def sim_task(self, task: Task) -> Task:
        """The task the simulator runs: the lighter-links variant for ``mass``, else ``task`` itself.

        The policy still observes and is scored with the nominal task's observation and cost.
        """
        if self.kind == "mass":
            return task.mismatch_variant(mass_delta=self.value, min_link_mass=task.min_link_mass)
        return task


NONE = Disturbance()


def parse_disturbance(text: str | Disturbance) -> Disturbance:
    """Parse ``none``, ``sensor:ζ``, ``transition:ζ`` or ``mass:Δ``.

    Raises:
        UsageError: one sentence naming the string and the accepted forms.
    """
    if isinstance(text, Disturbance):
        return text
    if not isinstance(text, str) or not text.strip():
        raise UsageError(f"--disturbance {text!r} is empty or not a string; accepted: {_ACCEPTED}.")
    s = text.strip().lower()
    if s == "none":
        return NONE
    kind, sep, value = s.partition(":")
    if kind not in ("sensor", "transition", "mass"):
        raise UsageError(f"--disturbance {text!r} has unknown kind {kind!r}; accepted: {_ACCEPTED}.")
    if not sep or not value:
        raise UsageError(f"--disturbance {text!r} needs a value after ':'; accepted: {_ACCEPTED}.")
    try:
        number = float(value)
    except ValueError:
        raise UsageError(
            f"--disturbance {text!r}: {value!r} is not a number; accepted: {_ACCEPTED}."
        ) from None
    if not math.isfinite(number):
        raise UsageError(f"--disturbance {text!r}: the value must be finite; accepted: {_ACCEPTED}.")
    if kind in ("sensor", "transition") and number < 0:
        raise UsageError(f"--disturbance {text!r}: the noise radius must be >= 0; accepted: {_ACCEPTED}.")
    return Disturbance(kind, number)  # type: ignore[arg-type]


def uniform_linf_noise(rng: np.random.Generator, shape: tuple[int, ...], zeta: float) -> np.ndarray:
    """Noise uniform in the ℓ∞ ball of radius ``zeta``: ``U([-ζ, ζ])`` per entry, float64 of ``shape``.

    ``zeta = 0`` gives exact zeros (and draws nothing, so no stream is consumed).
    """
    if zeta < 0:
        raise ValueError(f"zeta must be >= 0, got {zeta!r}.")
    if zeta == 0:
        return np.zeros(shape)
    return rng.uniform(-float(zeta), float(zeta), size=shape)


def draw_noise(
    disturbance: Disturbance, task: Task, episodes: int, seed: int, T: int | None = None
) -> np.ndarray | None:
    """The whole noise of a batch of episodes, drawn once: ``(episodes, T, nx)`` or ``None``.

    Entry ``[i, t]`` is added to the observed state at step ``t`` (``sensor``) or to the state after
    step ``t`` (``transition``) of episode ``i``. The stream depends only on ``seed``, the kind and
    the episode index, never on the policy, so every policy evaluated with ``seed`` sees the same
    noise. ``None`` for ``none``/``mass`` and for a zero radius (identical to no noise).
    """
    if disturbance.kind not in ("sensor", "transition") or disturbance.value == 0:
        return None
    T = task.T if T is None else int(T)
    kind_id = 1 if disturbance.kind == "sensor" else 2
    rng = np.random.default_rng([int(seed), kind_id])
    return uniform_linf_noise(rng, (int(episodes), T, task.nx), disturbance.value)


__all__ = [
    "KINDS",
    "NONE",
    "Disturbance",
    "DisturbanceKind",
    "draw_noise",
    "parse_disturbance",
    "uniform_linf_noise",
]
