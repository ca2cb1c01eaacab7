"""Depth-aware scaling (DeptS, Kong et al. 2024, Calib3D) on voxel-centre depth.

    alpha_i = max(k1 d_i + k2, MIN_DEPTH_SCALE)          d_i = voxel-centre depth in metres
    probs_i = softmax(z_i / (alpha_i T1))   if H(softmax z_i) > eta
              softmax(z_i / (alpha_i T2))   otherwise

H is the entropy (nats) of the uncalibrated softmax, computed without NaN when a probability
underflows; T1 = exp(.), T2 = exp(.) and the clamp on alpha keep every temperature positive,
so the argmax never changes. T1 starts above T2 (the paper). Calib3D's bugs are not repeated:
its entropy has no guard (NaN sends confident points to the wrong group) and its temperature
k d + b can reach 0 or go negative.
"""

from __future__ import annotations

import math

import torch
from torch import nn

from reliocc.calibration.protocol import Calibrator
from reliocc.calibration.config import MIN_DEPTH_SCALE, DeptSConfig
from reliocc.calibration.scores import predictive_entropy
from reliocc.calibration.temps import temperature_scale
from reliocc.errors import ConfigError
from reliocc.models.outputs import VoxelOutputs

class DepthAwareScaling(Calibrator):
    """Two entropy-selected temperatures, each scaled by a linear function of depth."""

    name = "depts"
    Config = DeptSConfig
    needs_depth = True

    def __init__(self, *, num_classes: int, feature_dim: int, config: DeptSConfig) -> None:
        super().__init__(num_classes=num_classes, feature_dim=feature_dim, config=config)
        self.log_t1 = nn.Parameter(torch.tensor(math.log(config.init_t1)))
        self.log_t2 = nn.Parameter(torch.tensor(math.log(config.init_t2)))
        self.k1 = nn.Parameter(torch.tensor(float(config.init_k1)))
        self.k2 = nn.Parameter(torch.tensor(float(config.init_k2)))

    def reset_parameters(self, generator: torch.Generator) -> None:
        cfg = self.cfg
        for param, value in ((self.log_t1, math.log(cfg.init_t1)), (self.log_t2, math.log(cfg.init_t2)),
                             (self.k1, cfg.init_k1), (self.k2, cfg.init_k2)):
            param.data.fill_(value)

    @property
    def preserves_argmax(self) -> bool:
        return True

    def depth_scale(self, depth: torch.Tensor) -> torch.Tensor:
        """alpha = max(k1 d + k2, MIN_DEPTH_SCALE): depth (N,) metres -> (N,)."""
        return (self.k1 * depth + self.k2).clamp_min(MIN_DEPTH_SCALE)

    def temperature(self, logits: torch.Tensor, depth: torch.Tensor) -> torch.Tensor:
        """Per-voxel temperature alpha_i * (T1 if H_i > eta else T2), (N,) > 0."""
        high = predictive_entropy(logits) > self.cfg.threshold
        return self.depth_scale(depth) * torch.where(high, self.log_t1.exp(), self.log_t2.exp())

    def scaled_logits(self, logits, *, features=None, depth=None):  # type: ignore[override]
        return temperature_scale(logits, self.temperature(logits, depth))

    def prepare(self, outputs: VoxelOutputs, *, generator: torch.Generator):  # type: ignore[override]
        depth = outputs.depth
        if not bool(torch.isfinite(depth).all()) or float(depth.min()) < 0:
            raise ConfigError("depts: voxel-centre depth must be finite and >= 0 metres")
        high = predictive_entropy(outputs.logits) > self.cfg.threshold
        return None, {"high_entropy_fraction": float(high.double().mean())}

    def fit_info(self) -> dict[str, float]:
        return {"t1": float(self.log_t1.exp()), "t2": float(self.log_t2.exp()),
                "k1": float(self.k1.detach()), "k2": float(self.k2.detach())}
