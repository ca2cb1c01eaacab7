"""What a network returns, and the flattened per-voxel outputs calibrators are fitted on."""

from __future__ import annotations

from dataclasses import dataclass

import torch


@dataclass(frozen=True, slots=True)
class OccOutput:
    """One forward pass.

    Attributes:
        logits: (B, C, X, Y, Z) completion logits z = W v + b, C = S + 1 classes.
        features: (B, D, X, Y, Z) voxel features v before the completion head.
        sigma: (B, 1, X, Y, Z) positive per-voxel uncertainty, or None for models without one.
    """

    logits: torch.Tensor
    features: torch.Tensor
    sigma: torch.Tensor | None = None


@dataclass(frozen=True, slots=True)
class VoxelOutputs:
    """Frozen-network outputs over the valid voxels (label != 255) of a split, flattened.

    Attributes:
        logits: (N, C) float32.
        features: (N, D) float32 voxel features v.
        labels: (N,) int64 in 0..C-1.
        depth: (N,) float32 metres from the velodyne origin to the voxel centre (DeptS).
    """

    logits: torch.Tensor
    features: torch.Tensor
    labels: torch.Tensor
    depth: torch.Tensor

    def __len__(self) -> int:
        return int(self.labels.shape[0])
