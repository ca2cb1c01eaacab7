"""A calibration case whose answer is known, shared by tests/reliocc/test_calibration.py and
benchmarks/bench_calibration.py: labels drawn from softmax(u), u = head0(v); the observed logits are
z = T_true * u = head(v), so softmax(z / T_true) is the true distribution."""

from __future__ import annotations

import torch
from torch import nn

from reliocc.models.outputs import VoxelOutputs


def known_temperature_case(n: int, t_true: float, *, num_classes: int = 20, feature_dim: int = 8, seed: int = 0,
                           weight_scale: float = 0.6) -> tuple[VoxelOutputs, nn.Linear, torch.Tensor]:
    """(outputs (n voxels, depth uniform in 0..50 m), the head producing z from v (for L_ru), the true
    probabilities (n, C))."""
    g = torch.Generator().manual_seed(seed)
    features = torch.randn(n, feature_dim, generator=g)
    head = nn.Linear(feature_dim, num_classes)
    with torch.no_grad():
        head.weight.copy_(torch.randn(num_classes, feature_dim, generator=g) * weight_scale)
        head.bias.copy_(torch.randn(num_classes, generator=g))
        u = head(features)
        labels = torch.multinomial(u.softmax(-1), 1, generator=g).squeeze(1)
        head.weight.mul_(t_true)
        head.bias.mul_(t_true)
        logits = head(features)
    depth = torch.rand(n, generator=g) * 50.0
    return VoxelOutputs(logits=logits, features=features, labels=labels, depth=depth), head, u.softmax(-1)
