"""``build_model``: a network (or trivial predictor) from its name and settings, initialised from a seed."""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

from reliocc.classes import NUM_CLASSES
from reliocc.data.grid import VoxelGrid
from reliocc.methods.base import Method
from reliocc.methods.references import is_reference
from reliocc.methods.registry import parse_method
from reliocc.models.config import Architecture, parse_architecture
from reliocc.models.lidar import LidarOccupancyNet
from reliocc.models.occnet import OccupancyNet
from reliocc.models.trivial import EmptyPredictor, PriorPredictor, location_log_prior


def build_model(
    name: str,
    grid: VoxelGrid,
    *,
    architecture: Architecture | dict[str, Any] | None = None,
    method: Method | dict[str, Any] | None = None,
    num_classes: int = NUM_CLASSES,
    seed: int = 0,
    label_counts: torch.Tensor | None = None,
) -> nn.Module:
    """Build ``name`` on ``grid`` (the model grid).

    Args:
        name: the model's name; ``empty`` and ``prior`` are the reference predictors
            (``reliocc.methods.references``; the prior from ``label_counts``, uniform without), any
            other name is a network.
        grid: the model grid (the stored grid downsampled by ``data.grid_downsample``).
        architecture: ``params.models.architecture`` (a dataclass or its mapping; camera networks only: a
            method whose ``sensor`` is ``lidar`` builds ``reliocc.models.lidar.LidarOccupancyNet`` from its own settings).
        method: ``params.models.online[name]`` (a dataclass or its mapping; networks only).
        num_classes: C = S + 1.
        seed: initial weights come from ``torch.Generator().manual_seed(seed)``.
        label_counts: (C, X, Y, Z) per-voxel class counts of the training labels (the prior's fit).
    """
    if is_reference(name):
        if name == "empty":
            return EmptyPredictor(grid, num_classes)
        return PriorPredictor(grid, num_classes, None if label_counts is None else location_log_prior(label_counts))
    settings = method if isinstance(method, Method) else parse_method(name, method)
    if settings.sensor == "lidar":  # the scan network has its own sizes (its method), no camera architecture
        with torch.random.fork_rng(devices=[]):
            lidar = LidarOccupancyNet(name, settings, grid, num_classes)
        lidar.initialise(torch.Generator().manual_seed(seed))
        return lidar
    arch = architecture if isinstance(architecture, Architecture) else parse_architecture(architecture)
    # Layer constructors draw torch's default init from the global RNG; fork_rng restores its
    # state afterwards (nothing is seeded) and every weight is then redrawn from our generator.
    with torch.random.fork_rng(devices=[]):
        model = OccupancyNet(name, arch, grid, num_classes, settings)
    model.initialise(torch.Generator().manual_seed(seed))
    return model
