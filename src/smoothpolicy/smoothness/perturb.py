"""Worst-case state perturbation by projected gradient ascent in an ε-ball.

This is the inner maximization of VERONICA Eq. 6 and of SPaCIL Algorithm 1:
``δ* = argmax_{||δ|| <= ε} D(f(x), f(x + δ))`` per row of ``x``, solved by ``K`` steps of
``δ^k = Π(δ^{k-1} + η ∇_δ D)`` from ``δ^0 ~ N(0, init_std²)``. With ``unroll=True`` the steps stay in
the autograd graph, so ``δ^K`` is a differentiable function of the parameters of ``f`` (the follower of
the Stackelberg game, VERONICA Eq. 9–10).
"""

from __future__ import annotations

from collections.abc import Callable

import torch

from smoothpolicy.smoothness import _validate as check
from smoothpolicy.smoothness.divergences import (
    Divergence,
    Output,
    batch_size,
    detach_output,
    get_divergence,
)


def project(delta: torch.Tensor, eps: float, norm: str = "l2") -> torch.Tensor:
    """Project each row of ``delta: (batch, dim)`` onto the ε-ball of ``norm``.

    ℓ2: ``δ · min(1, ε / ||δ||₂)`` (SPaCIL Eq. 38); ℓ∞: ``clamp(δ, −ε, ε)``. Differentiable (almost
    everywhere), so it can sit inside an unrolled graph.
    """
    if norm == "linf":
        return delta.clamp(-eps, eps)
    length = delta.reshape(delta.shape[0], -1).norm(dim=1).clamp_min(torch.finfo(delta.dtype).tiny)
    scale = (eps / length).clamp(max=1.0)
    return delta * scale.reshape((-1,) + (1,) * (delta.dim() - 1))


def initial_perturbation(
    x: torch.Tensor, init_std: float, generator: torch.Generator | None = None
) -> torch.Tensor:
    """``δ^0 ~ N(0, init_std²)`` with ``x``'s shape, dtype and device, drawn from ``generator``."""
    noise = torch.randn(
        x.shape, generator=generator, dtype=x.dtype, device=generator.device if generator else x.device
    )
    return noise.to(x.device) * init_std


def worst_case_perturbation(
    fn: Callable[[torch.Tensor], Output],
    x: torch.Tensor,
    *,
    eps: float,
    steps: int,
    step_size: float,
    init_std: float,
    norm: str = "l2",
    unroll: bool = False,
    generator: torch.Generator | None = None,
    divergence: str | Divergence = "sq_l2",
    sigma: float = 1.0,
    clean: Output | None = None,
) -> torch.Tensor:
    """``K = steps`` steps of projected gradient ascent on ``D(fn(x), fn(x + δ))`` per row of ``x``.

    Args:
        fn: batched function ``(batch, dim) -> (batch, k)`` (a policy, a cost, a mean network).
        x: states ``(batch, dim)``.
        eps: radius of the ball, ``> 0``.
        steps: number of ascent steps ``K >= 0`` (``0`` returns the projected initial draw).
        step_size: ascent step ``η >= 0``.
        init_std: standard deviation of ``δ^0``; with ``0`` and a divergence whose gradient vanishes at
            ``δ = 0`` (all three here) the ascent cannot leave the origin.
        norm: ``"l2"`` or ``"linf"`` ball.
        unroll: keep the steps in the autograd graph (SAR); otherwise the result is detached (AR).
        generator: source of ``δ^0`` (explicit randomness; never global seeding).
        divergence: ``"sq_l2"`` (default, ``||fn(x + δ) − fn(x)||²``), ``"jeffreys"``, ``"abs"`` or a callable.
        sigma: the fixed standard deviation for ``"jeffreys"`` when ``fn`` returns a mean only.
        clean: ``fn(x)`` if the caller already has it (saves one forward pass).

    Returns:
        ``δ: (batch, dim)`` with every row in the ε-ball.
    """
    eps = check.positive("eps", eps)
    steps = check.count("steps", steps)
    step_size = check.nonnegative("step_size", step_size)
    init_std = check.nonnegative("init_std", init_std)
    norm = check.norm(norm)
    x = check.batch("x", x)
    div = get_divergence(divergence, sigma)

    y0 = fn(x) if clean is None else clean
    if batch_size(y0) != x.shape[0]:
        raise ValueError(f"fn(x) must keep the batch size {x.shape[0]} of x, got {batch_size(y0)}.")
    if not unroll:
        y0 = detach_output(y0)
    delta = project(initial_perturbation(x, init_std, generator), eps, norm)
    for _ in range(steps):
        with torch.enable_grad():
            if unroll:
                if not delta.requires_grad:
                    delta = delta.requires_grad_(True)
                objective = div(y0, fn(x + delta)).sum()
                (grad,) = torch.autograd.grad(objective, delta, create_graph=True)
            else:
                delta = delta.detach().requires_grad_(True)
                objective = div(y0, fn(x.detach() + delta)).sum()
                (grad,) = torch.autograd.grad(objective, delta)
        delta = project(delta + step_size * grad, eps, norm)
    return delta if unroll else delta.detach()
