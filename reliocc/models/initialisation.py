"""Weight initialisation from an explicit generator (never the global RNG)."""

from __future__ import annotations

import math

import torch
from torch import nn


def init_parameters(module: nn.Module, generator: torch.Generator) -> None:
    """Re-initialise every layer from ``generator`` (torch's default schemes, no global RNG).

    Convolutions and linear layers: Kaiming-uniform weights (a = sqrt(5)) and uniform biases in
    +-1/sqrt(fan_in), as ``reset_parameters`` does; GroupNorm: weight 1, bias 0.
    """
    for layer in module.modules():
        if isinstance(layer, (nn.Conv2d, nn.Conv3d, nn.Linear)):
            nn.init.kaiming_uniform_(layer.weight, a=math.sqrt(5), generator=generator)
            if layer.bias is not None:
                fan_in = layer.weight[0].numel()
                bound = 1.0 / math.sqrt(fan_in)
                nn.init.uniform_(layer.bias, -bound, bound, generator=generator)
        elif isinstance(layer, nn.GroupNorm):
            nn.init.ones_(layer.weight)
            nn.init.zeros_(layer.bias)
