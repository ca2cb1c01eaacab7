"""Meta-calibration (MetaC, Ma & Blaschko 2021), miscoverage variant, for voxels.

1. Entropy threshold eta (nats): hold out n1 = min(#correct // 10, threshold_samples) (at least 1)
   correctly classified calib voxels, drawn with the generator; eta is the (1 - miscoverage)
   quantile (``higher``) of their predictive entropy, so about ``miscoverage`` of correct voxels
   are rejected.
2. Temperature scaling fitted (NLL) on the other calib voxels whose entropy is below eta.
3. Apply: entropy < eta -> softmax(z / T); otherwise the uniform distribution 1/C.

Rejected voxels therefore get confidence 1/C, and their argmax is class 0 (``EMPTY``, the first
of equal maxima), as the paper does (it reports MetaC's accuracy drop), so ``preserves_argmax``
is False. The entropy is that of the uncalibrated softmax.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from reliocc.calibration.protocol import Calibrator
from reliocc.calibration.config import MetaCConfig
from reliocc.calibration.scores import predictive_entropy
from reliocc.calibration.temps import temperature_scale
from reliocc.errors import ConfigError
from reliocc.models.outputs import VoxelOutputs


def entropy_threshold(entropy: torch.Tensor, miscoverage: float) -> float:
    """The (1 - miscoverage) quantile of ``entropy`` (N,), taking the higher sample (Meta-Cal's rule)."""
    return float(torch.quantile(entropy.double().cpu(), 1.0 - miscoverage, interpolation="higher"))


class MetaCalibration(Calibrator):
    """Entropy below the threshold -> temperature scaling; above -> uniform 1/C."""

    name = "metac"
    Config = MetaCConfig

    def __init__(self, *, num_classes: int, feature_dim: int, config: MetaCConfig) -> None:
        super().__init__(num_classes=num_classes, feature_dim=feature_dim, config=config)
        self.log_temperature = nn.Parameter(torch.tensor(math.log(config.init_temperature)))
        # +inf until fitted: nothing is rejected and the module is plain temperature scaling.
        self.register_buffer("threshold", torch.tensor(float("inf")))

    def reset_parameters(self, generator: torch.Generator) -> None:
        self.log_temperature.data.fill_(math.log(self.cfg.init_temperature))
        self.threshold.fill_(float("inf"))

    @property
    def preserves_argmax(self) -> bool:
        return False

    @property
    def temperature(self) -> torch.Tensor:
        return self.log_temperature.exp()

    def accepted(self, logits: torch.Tensor) -> torch.Tensor:
        """(N,) bool: voxels whose uncalibrated entropy is below the threshold (get TempS)."""
        return predictive_entropy(logits) < self.threshold

    def scaled_logits(self, logits, *, features=None, depth=None):  # type: ignore[override]
        """z / T (the accepted voxels' logits; ``forward`` replaces the rejected ones by 1/C)."""
        return temperature_scale(logits, self.temperature)

    def log_probs(self, logits, *, features=None, depth=None):  # type: ignore[override]
        scaled = F.log_softmax(temperature_scale(logits, self.temperature), dim=-1)
        uniform = torch.full_like(scaled, -math.log(self.num_classes))
        return torch.where(self.accepted(logits)[:, None], scaled, uniform)

    def forward(self, logits, *, features=None, depth=None):  # type: ignore[override]
        """Calibrated probabilities; rejected voxels get exactly 1/C in every class."""
        self._check_inputs(logits, features, depth)
        scaled = F.softmax(temperature_scale(logits, self.temperature), dim=-1)
        return scaled.masked_fill_(~self.accepted(logits)[:, None], 1.0 / self.num_classes)  # in place: no second (N, C)

    def prepare(self, outputs: VoxelOutputs, *, generator: torch.Generator):  # type: ignore[override]
        entropy = predictive_entropy(outputs.logits).cpu()
        correct = (outputs.logits.argmax(dim=-1) == outputs.labels).cpu()
        correct_index = correct.nonzero().squeeze(1)
        if correct_index.numel() == 0:
            raise ConfigError("metac: no correctly classified calib voxel to set the entropy threshold")
        n1 = max(1, min(correct_index.numel() // 10, self.cfg.threshold_samples))
        order = torch.randperm(correct_index.numel(), generator=generator, device=generator.device).cpu()
        held_out = correct_index[order[:n1]]
        eta = entropy_threshold(entropy[held_out], self.cfg.miscoverage)
        self.threshold.fill_(eta)
        trainable = entropy < eta
        trainable[held_out] = False
        rejected = float((entropy >= eta).double().mean())
        return trainable.nonzero().squeeze(1), {
            "threshold_nats": eta, "threshold_samples": float(n1), "rejected_fraction": rejected,
        }

    def fit_info(self) -> dict[str, float]:
        return {"temperature": float(self.temperature.detach())}
