"""Trivial reference predictors: everything empty, and the per-location training prior.

They take the same inputs and return the same ``OccOutput`` as the networks, so they go through
the same checkpoint and evaluation path. Their ``features`` are a single zero channel.
"""

from __future__ import annotations

from collections.abc import Iterable

import torch
from torch import nn

from reliocc.classes import EMPTY, IGNORE
from reliocc.data.grid import VoxelGrid
from reliocc.errors import ConfigError
from reliocc.models.outputs import OccOutput

_NEG = -1.0e4
"""A logit this far below the others has softmax probability exactly 0 in float32."""


class _Trivial(nn.Module):
    uncertainty = None
    dropout = 0.0

    def __init__(self, name: str, grid: VoxelGrid, num_classes: int) -> None:
        super().__init__()
        self.name = name
        self.grid = grid
        self.num_classes = num_classes

    def _output(self, logits: torch.Tensor) -> OccOutput:
        b = logits.shape[0]
        return OccOutput(logits=logits, features=logits.new_zeros((b, 1, *self.grid.shape)), sigma=None)


class EmptyPredictor(_Trivial):
    """Predicts ``EMPTY`` with probability 1 at every voxel."""

    def __init__(self, grid: VoxelGrid, num_classes: int) -> None:
        super().__init__("empty", grid, num_classes)

    def forward(self, inputs, **_: object) -> OccOutput:
        images = inputs.images
        logits = images.new_full((images.shape[0], self.num_classes, *self.grid.shape), _NEG)
        logits[:, EMPTY] = 0.0
        return self._output(logits)


class PriorPredictor(_Trivial):
    """The per-location class distribution of the training labels (argmax: the most frequent class).

    ``log_prior`` (C, X, Y, Z) holds log((n_c + 1/C) / (n + 1)) per voxel: the empirical
    frequencies with one pseudo-observation spread over the classes, so the argmax is the most
    frequent training class (ties and never-valid voxels: the lowest class id, ``EMPTY``).
    """

    def __init__(self, grid: VoxelGrid, num_classes: int, log_prior: torch.Tensor | None = None) -> None:
        super().__init__("prior", grid, num_classes)
        if log_prior is None:
            log_prior = torch.full((num_classes, *grid.shape), -float(torch.log(torch.tensor(float(num_classes)))))
        if tuple(log_prior.shape) != (num_classes, *grid.shape):
            raise ConfigError(f"prior: expected log_prior of shape {(num_classes, *grid.shape)}, got {tuple(log_prior.shape)}")
        self.register_buffer("log_prior", log_prior.to(torch.float32))

    def forward(self, inputs, **_: object) -> OccOutput:
        b = inputs.images.shape[0]
        return self._output(self.log_prior.unsqueeze(0).expand(b, -1, -1, -1, -1))


def voxel_class_counts(labels: Iterable[torch.Tensor], grid: VoxelGrid, num_classes: int) -> torch.Tensor:
    """Per-voxel class counts (C, X, Y, Z) int64 over label volumes (X, Y, Z) or (B, X, Y, Z); 255 skipped."""
    counts = torch.zeros((num_classes, grid.num_voxels), dtype=torch.int64)
    index = torch.arange(grid.num_voxels)
    for volume in labels:
        volume = torch.as_tensor(volume)
        if volume.ndim not in (3, 4) or tuple(volume.shape[-3:]) != grid.shape:
            raise ConfigError(f"prior: label volume of shape {tuple(volume.shape)} does not match the model grid {grid.shape}")
        for scan in volume.reshape(-1, grid.num_voxels).long():
            valid = scan != IGNORE
            if bool((scan[valid] >= num_classes).any()):
                raise ConfigError(f"prior: labels must be in 0..{num_classes - 1} or {IGNORE}")
            counts.index_put_((scan[valid], index[valid]), torch.ones(int(valid.sum()), dtype=torch.int64), accumulate=True)
    return counts.reshape(num_classes, *grid.shape)


def location_log_prior(counts: torch.Tensor) -> torch.Tensor:
    """(C, X, Y, Z) counts -> log((n_c + 1/C) / (n + 1)) float32, the prior's log-probabilities."""
    counts = counts.to(torch.float64)
    num_classes = counts.shape[0]
    probs = (counts + 1.0 / num_classes) / (counts.sum(dim=0, keepdim=True) + 1.0)
    return torch.log(probs).to(torch.float32)


def fit_prior(labels: Iterable[torch.Tensor], grid: VoxelGrid, num_classes: int) -> PriorPredictor:
    """Fit the per-location prior from the training label volumes."""
    return PriorPredictor(grid, num_classes, location_log_prior(voxel_class_counts(labels, grid, num_classes)))
