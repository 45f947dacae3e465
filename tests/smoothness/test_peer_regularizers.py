"""CAPS spatial / temporal, LCP and the kinds list against closed forms on linear policies."""

from __future__ import annotations

import pytest
import torch

from smoothpolicy.smoothness import (
    KINDS,
    PAPER_KINDS,
    RegularizerKind,
    SmoothnessRegularizer,
    gradient_penalty,
    temporal_smoothness,
)


def _linear(seed: int = 0, k: int = 3, d: int = 5):
    g = torch.Generator().manual_seed(seed)
    W = torch.randn(k, d, generator=g, dtype=torch.float64)
    b = torch.randn(k, generator=g, dtype=torch.float64)
    return W, (lambda x: x @ W.T + b)


def test_kinds_list_is_the_literal_and_keeps_the_papers_kinds():
    import typing

    assert KINDS == typing.get_args(RegularizerKind)
    assert {"caps-spatial", "caps-temporal", "lcp"} <= set(KINDS)
    assert PAPER_KINDS == ("none", "gaussian", "ar", "sar")


def test_lcp_exact_is_frobenius_norm_of_linear_map():
    W, fn = _linear()
    x = torch.randn(7, 5, dtype=torch.float64)
    assert float(gradient_penalty(fn, x)) == pytest.approx(float(W.pow(2).sum()), rel=1e-12)
    reg = SmoothnessRegularizer("lcp")
    y, pen = reg.terms(fn, x)
    torch.testing.assert_close(y, fn(x))
    assert float(pen) == pytest.approx(float(W.pow(2).sum()), rel=1e-12)


def test_lcp_nonlinear_matches_jacobian_and_gradient_reaches_weights():
    torch.manual_seed(0)
    net = torch.nn.Sequential(torch.nn.Linear(4, 8), torch.nn.Tanh(), torch.nn.Linear(8, 2)).double()
    x = torch.randn(6, 4, dtype=torch.float64)
    jac = torch.func.vmap(torch.func.jacrev(net))(x)  # (6, 2, 4)
    pen = gradient_penalty(net, x)
    assert float(pen.detach()) == pytest.approx(float(jac.detach().pow(2).sum((1, 2)).mean()), rel=1e-10)
    pen.backward()
    assert net[0].weight.grad is not None and net[0].weight.grad.abs().sum() > 0


def test_lcp_random_projections_unbiased():
    W, fn = _linear(1, k=4, d=3)
    x = torch.randn(2000, 3, dtype=torch.float64)
    g = torch.Generator().manual_seed(0)
    est = float(gradient_penalty(fn, x, projections=2, generator=g))
    # each sample's estimate mean_j ||Wᵀv_j||² has variance 2 tr((WWᵀ)²) / m; the mean of 2000 of them:
    M = W @ W.T
    sd = (2 * float((M @ M).trace()) / 2 / 2000) ** 0.5
    assert abs(est - float(W.pow(2).sum())) < 4 * sd


def test_temporal_on_linear_map():
    W, fn = _linear(2)
    x = torch.randn(9, 5, dtype=torch.float64)
    xn = x + 0.1 * torch.randn(9, 5, dtype=torch.float64)
    expect = ((xn - x) @ W.T).pow(2).sum(1).mean()
    assert float(temporal_smoothness(fn, x, xn)) == pytest.approx(float(expect), rel=1e-12)
    reg = SmoothnessRegularizer("caps-temporal")
    assert float(reg(fn, x, x_next=xn)) == pytest.approx(float(expect), rel=1e-12)
    # rows without a successor (NaN) are left out of the mean
    xn2 = xn.clone()
    xn2[:4] = float("nan")
    expect2 = ((xn[4:] - x[4:]) @ W.T).pow(2).sum(1).mean()
    assert float(reg(fn, x, x_next=xn2)) == pytest.approx(float(expect2), rel=1e-12)
    with pytest.raises(ValueError, match="x_next"):
        reg(fn, x)


def test_temporal_keeps_per_row_context_aligned():
    """A policy with a goal per row (VERONICA's ``x ↦ π([x, g_i])``) is called on whole batches, so rows
    without a successor do not shift the goals: the penalty equals the per-row reference
    mean over rows with a successor of ||W [x'_i, g_i] − W [x_i, g_i]||² (the kuka3 zoo run that found
    this crashed on the row-count mismatch)."""
    W, _ = _linear(4, k=3, d=7)
    x = torch.randn(10, 5, dtype=torch.float64)
    goals = torch.randn(10, 2, dtype=torch.float64)
    xn = x + 0.1 * torch.randn(10, 5, dtype=torch.float64)
    xn[[1, 4, 5]] = float("nan")

    def fn(z):
        if z.shape[0] != goals.shape[0]:
            raise AssertionError("the policy must see one row per goal")
        return torch.cat([z, goals], dim=1) @ W.T

    has = [i for i in range(10) if i not in (1, 4, 5)]
    expect = sum(float((W[:, :5] @ (xn[i] - x[i])).pow(2).sum()) for i in has) / len(has)
    reg = SmoothnessRegularizer("caps-temporal")
    assert float(reg(fn, x, x_next=xn)) == pytest.approx(expect, rel=1e-12)


def test_caps_spatial_expectation_is_sigma2_frobenius():
    W, fn = _linear(3)
    reg = SmoothnessRegularizer("caps-spatial", spatial_std=0.2)
    x = torch.randn(200_000, 5, dtype=torch.float64)
    pen = float(reg(fn, x, generator=torch.Generator().manual_seed(0)))
    expect = 0.2**2 * float(W.pow(2).sum())
    # per-sample ||Wδ||² has variance 2σ⁴ tr((WᵀW)²)
    M = W.T @ W
    sd = (2 * 0.2**4 * float((M @ M).trace()) / x.shape[0]) ** 0.5
    assert abs(pen - expect) < 4 * sd
    # its σ is its own, not the ε-matched Gaussian one
    assert reg.spatial_std == 0.2 and reg.gaussian_std(5) != 0.2


@pytest.mark.parametrize("bad", [dict(spatial_std=0.0), dict(projections=-1), dict(spatial_std=float("nan"))])
def test_bad_arguments_are_refused(bad):
    with pytest.raises(ValueError, match=next(iter(bad))):
        SmoothnessRegularizer("lcp", **bad)
