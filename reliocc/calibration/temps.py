"""Temperature scaling (TempS, Guo et al. 2017): probs = softmax(z / T) with one scalar T > 0.

T = exp(log_t) keeps it positive for any parameter value; a positive scalar never changes the
argmax. Fitted by NLL on the calib split.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from reliocc.calibration.protocol import Calibrator
from reliocc.calibration.config import TempSConfig


def temperature_scale(logits: torch.Tensor, temperature: torch.Tensor) -> torch.Tensor:
    """z / T: logits (N, C), temperature scalar or (N,) > 0 -> (N, C)."""
    if temperature.ndim == 1:
        temperature = temperature[:, None]
    return logits * temperature.reciprocal()  # one (N, C) multiplication: faster than dividing


class TemperatureScaling(Calibrator):
    """softmax(z / T), one scalar T > 0 for every voxel and class."""

    name = "temps"
    Config = TempSConfig

    def __init__(self, *, num_classes: int, feature_dim: int, config: TempSConfig) -> None:
        super().__init__(num_classes=num_classes, feature_dim=feature_dim, config=config)
        self.log_temperature = nn.Parameter(torch.tensor(math.log(config.init_temperature)))

    def reset_parameters(self, generator: torch.Generator) -> None:
        self.log_temperature.data.fill_(math.log(self.cfg.init_temperature))

    @property
    def preserves_argmax(self) -> bool:
        return True

    @property
    def temperature(self) -> torch.Tensor:
        return self.log_temperature.exp()

    def scaled_logits(self, logits, *, features=None, depth=None):  # type: ignore[override]
        return temperature_scale(logits, self.temperature)

    def fit_info(self) -> dict[str, float]:
        return {"temperature": float(self.temperature.detach())}
