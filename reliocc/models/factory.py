"""``build_model``: a network (or trivial predictor) from its name and settings, initialised from a seed."""

from __future__ import annotations

from typing import Any

import torch
from torch import nn

from reliocc.classes import NUM_CLASSES
from reliocc.data.grid import VoxelGrid
from reliocc.errors import ConfigError
from reliocc.models.config import DEFAULT_METHODS, Architecture, parse_method
from reliocc.models.occnet import OccupancyNet
from reliocc.models.trivial import TRIVIAL_MODELS, EmptyPredictor, PriorPredictor

ONLINE_MODELS = tuple(DEFAULT_METHODS)
"""baseline, reliocc, reliocc_abs, reliocc_rel, hau, dul, mcd."""


def build_model(
    name: str,
    architecture: dict[str, Any],
    grid: VoxelGrid,
    num_classes: int = NUM_CLASSES,
    *,
    method: dict[str, Any] | None = None,
    seed: int = 0,
) -> nn.Module:
    """Build ``name`` on ``grid`` (the model grid).

    Args:
        name: an online model (``ONLINE_MODELS``, or any name with a ``method`` dict) or a trivial
            predictor (``empty``, ``prior``: the prior starts uniform; fit it with ``fit_prior``).
        architecture: ``params.models.architecture`` (ignored by trivial predictors).
        grid: the model grid (the stored grid downsampled by ``data.grid_downsample``).
        num_classes: C = S + 1.
        method: ``params.models.online[name]``; None takes the paper's defaults for known names.
        seed: initial weights come from ``torch.Generator().manual_seed(seed)``.
    """
    if name == "empty":
        return EmptyPredictor(grid, num_classes)
    if name == "prior":
        return PriorPredictor(grid, num_classes)
    if method is None and name not in ONLINE_MODELS:
        known = ", ".join((*ONLINE_MODELS, *TRIVIAL_MODELS))
        raise ConfigError(f"unknown model {name!r}: expected one of {known} (or give its method settings)")
    arch, settings = Architecture.from_dict(dict(architecture)), parse_method(name, method)
    # Layer constructors draw torch's default init from the global RNG; fork_rng restores its
    # state afterwards (nothing is seeded) and every weight is then redrawn from our generator.
    with torch.random.fork_rng(devices=[]):
        model = OccupancyNet(name, arch, grid, num_classes, settings)
    model.initialise(torch.Generator().manual_seed(seed))
    return model
