"""Uncertainty heads on the voxel features, and dropout driven by an explicit generator."""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from reliocc.errors import ConfigError

SIGMA_EPS = 1e-4
"""sigma = softplus(.) + SIGMA_EPS keeps every uncertainty strictly positive."""


class SigmaHead(nn.Module):
    """sigma = softplus(MLP(v)) + eps, applied to channels-last voxel features.

    ``hidden = 0`` makes it a single linear layer (HAU). ``out_dim = 1`` gives the scalar sigma of
    ReliOcc and HAU; ``out_dim = D`` the per-dimension feature sigma of DUL.

    Shape:
        (..., D) -> (..., out_dim), strictly positive.
    """

    def __init__(self, in_dim: int, *, hidden: int, out_dim: int = 1) -> None:
        super().__init__()
        if hidden > 0:
            self.net: nn.Module = nn.Sequential(nn.Linear(in_dim, hidden), nn.ReLU(inplace=True), nn.Linear(hidden, out_dim))
        else:
            self.net = nn.Linear(in_dim, out_dim)
        self.out_dim = out_dim

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        return F.softplus(self.net(features)) + SIGMA_EPS


_MASK_BITS = 15
"""Dropout masks compare 15 random bits with round(p * 2**15): the rate is exact to 1.5e-5."""


def keep_mask(shape: tuple[int, ...], p: float, generator: torch.Generator, device: torch.device) -> torch.Tensor:
    """Boolean mask, True with probability 1 - p (to 2**-15), drawn from ``generator``.

    Four 15-bit uniform fields come from each 63-bit word of ``random_()``, about 3x faster on a
    CPU than one float from ``torch.rand`` per element (MC dropout draws ~60 M of them per scan).
    """
    n = math.prod(shape)
    words = torch.empty((n + 3) // 4, dtype=torch.int64, device=device).random_(generator=generator)
    fields = words.view(torch.int16)[:n] & 0x7FFF  # bit 63 of each word is 0: 15 random bits per lane
    return (fields >= round(p * (1 << _MASK_BITS))).reshape(shape)


def generator_dropout(x: torch.Tensor, p: float, generator: torch.Generator | None) -> torch.Tensor:
    """Inverted dropout whose mask comes from ``generator`` (never the global RNG).

    Each element is zeroed with probability ``p`` and the survivors are scaled by 1 / (1 - p).
    """
    if p <= 0.0:
        return x
    if generator is None:
        raise ConfigError("dropout is active but no torch.Generator was given (pass generator=...)")
    keep = keep_mask(tuple(x.shape), p, generator, x.device)
    return (x * keep).mul_(1.0 / (1.0 - p))
