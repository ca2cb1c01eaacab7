"""Bin indices of per-voxel confidences: the 15 ECE bins and the fine PRR histogram.

ECE bins are equal-width over [0, 1] with (lo, hi] edges and c = 0 in the first bin; the index is
computed in float64 as ceil(c * M) - 1, which is exact for float32 confidences (c * M needs
24 + log2(M) bits), so it agrees with comparisons against ``numpy.linspace(0, 1, M + 1)`` edges.

PRR only needs the order of confidences. Its fine histogram bins
``g(c) = (c + min(-log2(1 - c), FINE_BIN_OCTAVES) / FINE_BIN_OCTAVES) / 2`` uniformly over [0, 1]
(see ``definitions``): half of the resolution is uniform in c, half uniform in log2(1 - c) for the
near-certain voxels. Equal confidences always share a bin, so ties are rejected together.
Rankings by a learned uncertainty sigma bin a similar mix of c = 1 / (1 + sigma) and log2(sigma).
"""

from __future__ import annotations

import numpy as np
import torch

from reliocc.errors import ConfigError
from reliocc.metrics.definitions import FINE_BIN_OCTAVES, SIGMA_LOG2_RANGE


def check_bin_counts(ece_bins: int, prr_bins: int) -> None:
    """Both counts must be positive integers; the PRR histogram needs at least 2 bins."""
    if not isinstance(ece_bins, int) or ece_bins < 1:
        raise ConfigError(f"ece_bins must be a positive integer; got {ece_bins!r}")
    if not isinstance(prr_bins, int) or prr_bins < 2:
        raise ConfigError(f"prr_bins must be an integer >= 2; got {prr_bins!r}")


def ece_bin_edges(num_bins: int) -> np.ndarray:
    """(num_bins + 1,) float64 edges 0, 1/M, ..., 1; bin m holds lo < c <= hi (c = 0 in bin 0)."""
    return np.linspace(0.0, 1.0, num_bins + 1)


def ece_bin_index(confidence64: torch.Tensor, num_bins: int) -> torch.Tensor:
    """(n,) float64 confidences in [0, 1] -> (n,) int32 bin in 0..num_bins-1, (lo, hi] edges."""
    index = torch.mul(confidence64, num_bins).ceil_().to(torch.int32)
    return index.sub_(1).clamp_(0, num_bins - 1)


def confidence_fine_index(confidence: torch.Tensor, num_bins: int) -> torch.Tensor:
    """(n,) confidences in [0, 1] -> (n,) int32 fine PRR bin, non-decreasing in the confidence.

    Bin k holds g(c) in [k, k + 1) / num_bins with g(c) = c / 2 + min(-log2(1 - c), L) / (2 L),
    L = FINE_BIN_OCTAVES: bins 2 / num_bins wide in c at low confidence and num_bins / (2 L) per
    halving of 1 - c near 1. Only c = 1 reaches the last bin (for float32 confidences).
    """
    g = torch.log2(torch.rsub(confidence, 1.0))  # log2(1 - c) in [-inf, 0]
    g.mul_(-0.5 / FINE_BIN_OCTAVES).clamp_(max=0.5).add_(confidence, alpha=0.5)
    return g.mul_(num_bins).clamp_(0, num_bins - 1).to(torch.int32)


def sigma_fine_index(sigma: torch.Tensor, num_bins: int) -> torch.Tensor:
    """(n,) sigma > 0 -> (n,) int32 fine PRR bin that grows with confidence c = 1 / (1 + sigma).

    Bin k holds h(sigma) in [k, k + 1) / num_bins with h = c / 2 + (hi - log2 sigma) / (2 (hi - lo)),
    (lo, hi) = SIGMA_LOG2_RANGE and the log part clamped to [0, 1]: half of the resolution is
    uniform in c (sigma from about 0.05 to 20), half uniform in log2(sigma) (92 bins per halving).
    """
    lo, hi = SIGMA_LOG2_RANGE
    if sigma.dtype in (torch.float16, torch.bfloat16):
        sigma = sigma.to(torch.float32)
    h = torch.log2(sigma).sub_(hi).mul_(-0.5 / (hi - lo)).clamp_(0.0, 0.5)
    h.add_(torch.add(sigma, 1.0).reciprocal_(), alpha=0.5)
    return h.mul_(num_bins).clamp_(0, num_bins - 1).to(torch.int32)

