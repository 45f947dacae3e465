"""Running observation normalizer (mean and variance by Chan et al.'s parallel update)."""

from __future__ import annotations

import torch
from torch import nn


class RunningNormalizer(nn.Module):
    """Normalizes ``obs: (batch, dim)`` to ``clip((obs - mean) / sqrt(var + eps), -clip, clip)``.

    The statistics are buffers (saved in the state dict) and change only through :meth:`update`,
    never through ``forward``; they are float64 so that long runs do not lose precision.

    Args:
        dim: observation size.
        eps: added to the variance before the square root.
        clip: bound on the normalized value (``None`` for no clipping).
    """

    def __init__(self, dim: int, eps: float = 1e-8, clip: float | None = 10.0):
        super().__init__()
        if int(dim) < 1:
            raise ValueError(f"dim must be a positive integer, got {dim!r}.")
        self.register_buffer("mean", torch.zeros(int(dim), dtype=torch.float64))
        self.register_buffer("var", torch.ones(int(dim), dtype=torch.float64))
        self.register_buffer("count", torch.zeros((), dtype=torch.float64))
        self.eps = float(eps)
        self.clip = None if clip is None else float(clip)
        self.dim = int(dim)

    @torch.no_grad()
    def update(self, obs: torch.Tensor) -> None:
        """Fold a batch ``obs: (batch, dim)`` into the running mean and (population) variance."""
        obs = torch.as_tensor(obs, dtype=torch.float64).reshape(-1, self.dim)
        n = obs.shape[0]
        if n == 0:
            return
        if not torch.isfinite(obs).all():
            raise ValueError("obs passed to RunningNormalizer.update contains NaN or inf values.")
        b_mean = obs.mean(0)
        b_var = obs.var(0, unbiased=False)
        total = self.count + n
        delta = b_mean - self.mean
        new_mean = self.mean + delta * (n / total)
        m2 = self.var * self.count + b_var * n + delta.pow(2) * self.count * n / total
        self.mean.copy_(new_mean)
        self.var.copy_(m2 / total)
        self.count.copy_(total)

    def forward(self, obs: torch.Tensor) -> torch.Tensor:
        """``obs: (batch, dim) -> (batch, dim)`` in ``obs``'s dtype."""
        mean = self.mean.to(obs.dtype)
        std = torch.sqrt(self.var + self.eps).to(obs.dtype)
        out = (obs - mean) / std
        if self.clip is not None:
            out = out.clamp(-self.clip, self.clip)
        return out
