"""Smoothness regularizers: none, Gaussian perturbation, adversarial (AR), Stackelberg adversarial (SAR),
and the peers' CAPS spatial / temporal and LCP gradient penalty.

``reg(policy, x)`` is ``mean_i D(π(x_i), π(x_i + δ_i))`` with

* ``gaussian``: ``δ ~ N(0, σ² I)`` (the papers' Gaussian-perturbation baseline; not projected) with its own
  scale ``noise_std``; by default σ is matched to the ε-ball: ``E‖δ‖ = ε`` in the ball's norm
  (:func:`matched_gaussian_std`), so the baseline perturbs as far as AR/SAR may,
* ``ar``: ``δ`` the worst case of :func:`worst_case_perturbation`, held fixed, so the gradient flows
  only through the policy (VERONICA Eq. 7),
* ``sar``: ``δ^K`` unrolled, so the gradient adds ``∂r/∂δ^K · dδ^K/dW`` (VERONICA Eq. 10),
* ``caps-spatial``: ``δ ~ N(0, σ_s² I)`` with CAPS' own scale ``spatial_std`` (Mysore et al. 2021, L_S),
* ``none``: zero;

and two penalties that are not of that form:

* ``caps-temporal``: ``mean_i D(π(x_i), π(x'_i))`` over consecutive states (CAPS' L_T;
  :func:`~smoothpolicy.smoothness.penalties.temporal_smoothness` for ``sq_l2``); needs ``x_next``,
* ``lcp``: ``mean_i ||∂π/∂x (x_i)||²_F`` (LCP, Chen et al. 2024;
  :func:`~smoothpolicy.smoothness.penalties.gradient_penalty`), exact or by ``projections`` random projections.
"""

from __future__ import annotations

import math
import typing
from collections.abc import Callable
from typing import Literal

import torch

from smoothpolicy.smoothness import _validate as check
from smoothpolicy.smoothness.divergences import Output, get_divergence
from smoothpolicy.smoothness.penalties import gradient_penalty
from smoothpolicy.smoothness.perturb import initial_perturbation, worst_case_perturbation

RegularizerKind = Literal["none", "gaussian", "ar", "sar", "caps-spatial", "caps-temporal", "lcp"]
KINDS: tuple[str, ...] = typing.get_args(RegularizerKind)  # the one list of regularizer kinds
PAPER_KINDS: tuple[str, ...] = KINDS[:4]  # VERONICA Table 1's regularizers (none, gaussian, ar, sar)


def expected_gaussian_norm(dim: int, norm: str = "l2") -> float:
    """``E‖z‖`` of ``z ~ N(0, I_dim)`` in ``norm``.

    ℓ2: the chi mean ``√2 Γ((d+1)/2) / Γ(d/2)``; ℓ∞: ``E max_i |z_i| = ∫_0^∞ 1 − erf(t/√2)^d dt``
    (trapezoid rule on [0, 12] with 6001 points; the integrand is below 1e-30 beyond).
    """
    d = check.count("dim", dim)
    if d < 1:
        raise ValueError(f"dim must be >= 1, got {dim!r}.")
    if check.norm(norm) == "l2":
        return math.sqrt(2.0) * math.exp(math.lgamma((d + 1) / 2) - math.lgamma(d / 2))
    t = torch.linspace(0.0, 12.0, 6001, dtype=torch.float64)
    tail = 1.0 - torch.erf(t / math.sqrt(2.0)) ** d
    return float(torch.trapezoid(tail, t))


def matched_gaussian_std(eps: float, dim: int, norm: str = "l2") -> float:
    """The Gaussian regularizer's default σ: ``σ = ε / E‖z‖`` so that ``E‖δ‖ = ε`` for ``δ ~ N(0, σ² I_dim)``.

    E.g. ℓ2, ε = 5e-3 on kuka3's 6 state dimensions: σ = 2.13e-3 per dimension (the former default,
    ``init_std = 1e-3``, gave ``E‖δ‖ = 2.35e-3``, half the ball).
    """
    return float(check.positive("eps", eps)) / expected_gaussian_norm(dim, norm)


class SmoothnessRegularizer:
    """A smoothness penalty to add to a loss.

    Args:
        kind: one of :data:`KINDS`: ``none``, ``gaussian``, ``ar``, ``sar``, ``caps-spatial``,
            ``caps-temporal``, ``lcp``.
        eps: radius of the perturbation ball (``ar``, ``sar``).
        steps: PGD steps ``K``.
        step_size: PGD step ``η``.
        init_std: std of ``δ^0`` (``ar``, ``sar``).
        noise_std: std σ of the ``gaussian`` regularizer's noise per dimension; ``None`` (default): matched
            to the ε-ball, :func:`matched_gaussian_std` (``E‖δ‖ = ε``).
        divergence: ``sq_l2`` (deterministic policies), ``jeffreys`` (Gaussian policies; SPaCIL Eq. 12),
            ``abs`` (scalar costs; SPaCIL Eq. 14).
        norm: ``l2`` or ``linf`` ball.
        sigma: the fixed std used by ``jeffreys`` when the function returns a mean only.
        spatial_std: std σ_s of the ``caps-spatial`` neighbour ``x + δ, δ ~ N(0, σ_s² I)`` per dimension.
        projections: ``lcp``: 0 = the exact Frobenius norm; ``m > 0`` = ``m`` Gaussian random projections
            (unbiased; drawn from the call's generator).
    """

    def __init__(
        self,
        kind: RegularizerKind,
        *,
        eps: float = 0.01,
        steps: int = 1,
        step_size: float = 1e-3,
        init_std: float = 1e-3,
        divergence: str = "sq_l2",
        norm: str = "l2",
        sigma: float = 1.0,
        noise_std: float | None = None,
        spatial_std: float = 0.05,
        projections: int = 0,
    ):
        if kind not in KINDS:
            raise ValueError(f"kind must be one of {', '.join(KINDS)}, got {kind!r}.")
        self.kind = kind
        self.eps = check.positive("eps", eps)
        self.steps = check.count("steps", steps)
        self.step_size = check.nonnegative("step_size", step_size)
        self.init_std = check.nonnegative("init_std", init_std)
        self.norm = check.norm(norm)
        self.sigma = check.positive("sigma", sigma)
        self.noise_std = None if noise_std is None else check.positive("noise_std", noise_std)
        self.spatial_std = check.positive("spatial_std", spatial_std)
        self.projections = check.count("projections", projections)
        self.divergence_name = divergence
        self.divergence = get_divergence(divergence, self.sigma)

    def __repr__(self) -> str:
        return (
            f"SmoothnessRegularizer({self.kind!r}, eps={self.eps}, steps={self.steps}, step_size={self.step_size}, "
            f"init_std={self.init_std}, divergence={self.divergence_name!r}, norm={self.norm!r}, "
            f"noise_std={self.noise_std}, spatial_std={self.spatial_std}, projections={self.projections})"
        )

    def gaussian_std(self, dim: int) -> float:
        """σ of the ``gaussian`` kind's noise on ``dim``-dimensional inputs (``noise_std`` or the matched one)."""
        return (
            self.noise_std if self.noise_std is not None else matched_gaussian_std(self.eps, dim, self.norm)
        )

    def __call__(
        self,
        policy: Callable[[torch.Tensor], Output],
        x: torch.Tensor,
        generator: torch.Generator | None = None,
        x_next: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """Scalar penalty, ``x: (batch, dim) -> ()`` (``x_next: (batch, dim)`` for ``caps-temporal``)."""
        return self.terms(policy, x, generator, x_next=x_next)[1]

    @property
    def needs_next(self) -> bool:
        """Whether the penalty needs the successor states ``x_next`` (``caps-temporal``)."""
        return self.kind == "caps-temporal"

    def terms(
        self,
        policy: Callable[[torch.Tensor], Output],
        x: torch.Tensor,
        generator: torch.Generator | None = None,
        clean: Output | None = None,
        x_next: torch.Tensor | None = None,
    ) -> tuple[Output, torch.Tensor]:
        """``(policy(x), penalty)``: the clean output is returned so a caller's fitting loss can reuse it
        instead of running the policy on ``x`` a second time.

        ``x_next: (batch, dim)`` (``caps-temporal`` only, required there): row ``i`` is the successor of
        ``x_i``; a row of NaN marks a point without one (it is left out of the mean; the penalty is 0 when
        no row has a successor). ``policy`` is always called on ``(batch, dim)`` rows in ``x``'s order, so it
        may carry per-row context such as a goal.
        """
        check.batch("x", x)
        if self.kind == "lcp":
            if self.divergence_name != "sq_l2":
                raise ValueError("the lcp kind penalizes the Jacobian of the output; use divergence 'sq_l2'.")
            return gradient_penalty(
                policy, x, projections=self.projections, generator=generator, return_output=True
            )
        y0 = policy(x) if clean is None else clean
        if self.kind == "caps-temporal":
            return y0, self._temporal(policy, x, y0, x_next)
        if self.kind == "none":
            first = y0[0] if isinstance(y0, tuple) else y0
            return y0, first.new_zeros(())
        if self.kind == "gaussian":
            delta = initial_perturbation(x, self.gaussian_std(x.shape[1]), generator)
        elif self.kind == "caps-spatial":
            delta = initial_perturbation(x, self.spatial_std, generator)
        else:
            delta = worst_case_perturbation(
                policy,
                x,
                eps=self.eps,
                steps=self.steps,
                step_size=self.step_size,
                init_std=self.init_std,
                norm=self.norm,
                unroll=self.kind == "sar",
                generator=generator,
                divergence=self.divergence,
                clean=y0,
            )
        return y0, self.divergence(y0, policy(x + delta)).mean()

    def _temporal(
        self,
        policy: Callable[[torch.Tensor], Output],
        x: torch.Tensor,
        y0: Output,
        x_next: torch.Tensor | None,
    ) -> torch.Tensor:
        if x_next is None:
            raise ValueError("the caps-temporal kind needs x_next, the successor of every row of x.")
        if not isinstance(x_next, torch.Tensor) or x_next.shape != x.shape:
            shape = tuple(x_next.shape) if isinstance(x_next, torch.Tensor) else type(x_next).__name__
            raise ValueError(f"x_next must be a tensor of the shape of x {tuple(x.shape)}, got {shape}.")
        has = torch.isfinite(x_next).all(1)
        if not bool(has.any()):
            first = y0[0] if isinstance(y0, tuple) else y0
            return first.new_zeros(())
        # the policy sees a batch of x's rows (a row without a successor stands in with x itself), so a
        # policy that carries per-row context (a goal per row: VERONICA's state_policy) stays aligned
        y_next = policy(torch.where(has[:, None], x_next, x))
        rows = x.shape[0]

        def pick(out: Output) -> Output:
            if isinstance(out, tuple):
                return tuple(t[has] if t.dim() > 0 and t.shape[0] == rows else t for t in out)
            return out[has]

        return self.divergence(pick(y0), pick(y_next)).mean()
