"""Meta-calibration (MetaC, Ma & Blaschko 2021), miscoverage variant, for voxels, and its
argmax-keeping variant ``metac_keep``.

1. Entropy threshold eta (nats): hold out n1 = min(#correct // 10, threshold_samples) (at least 1)
   correctly classified calib voxels, drawn with the generator; eta is the (1 - miscoverage)
   quantile (``higher``) of their predictive entropy, so about ``miscoverage`` of correct voxels
   are rejected.
2. Temperature scaling fitted (NLL) on the other calib voxels whose entropy is below eta.
3. Apply: entropy < eta -> softmax(z / T); otherwise the uniform distribution 1/C.

Rejected voxels therefore get confidence 1/C, and their argmax is class 0 (``EMPTY``, the first
of equal maxima), as the paper does (it reports MetaC's accuracy drop), so ``preserves_argmax``
is False. The entropy is that of the uncalibrated softmax.

``metac_keep`` (``MetaCKeepArgmax``) is the same fit (the same threshold and temperature: it draws
the stream of ``metac``) with one change at the rejected voxels: their distribution is the uniform
one with its tie broken towards the network's argmax k*,

    p_c = (1 - KEEP_MARGIN) / C + KEEP_MARGIN [c = k*],     KEEP_MARGIN = 2^-10,

so the prediction is the network's (``preserves_argmax`` is True) and the top-1 confidence is
1/C + KEEP_MARGIN (1 - 1/C) = 0.0509 for C = 20, the uniform's 1/C raised just enough that k*
stays the strict maximum in float32 and float16. The accepted voxels get softmax(z / T), as MetaC.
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


KEEP_MARGIN = 2.0 ** -10
"""``metac_keep``: the probability a rejected voxel's argmax gets above the others (exact in float16 and
float32, ~30 float16 steps at 1/20: the argmax survives any cast; the confidence moves by < 1e-3)."""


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


def keep_argmax_uniform(logits: torch.Tensor, num_classes: int) -> torch.Tensor:
    """(N, C) logits -> (N, C) the uniform distribution with its tie broken towards each row's argmax:
    (1 - KEEP_MARGIN) / C everywhere, KEEP_MARGIN more at argmax(z) (first of equal maxima, as ``argmax``)."""
    probs = torch.full(logits.shape, (1.0 - KEEP_MARGIN) / num_classes, dtype=torch.float32, device=logits.device)
    return probs.scatter_add_(1, logits.argmax(dim=-1, keepdim=True),
                              torch.full((logits.shape[0], 1), KEEP_MARGIN, dtype=torch.float32, device=logits.device))


class MetaCKeepArgmax(MetaCalibration):
    """MetaC that keeps the network's argmax: entropy below the threshold -> temperature scaling; above ->
    the uniform distribution with the tie broken towards argmax(z) (``keep_argmax_uniform``).

    Fitted exactly as ``metac`` (same section of ``models.offline``, same random stream): the same
    threshold and temperature, so the two differ only in what a rejected voxel predicts.
    """

    name = "metac_keep"
    fit_stream = "metac"

    @property
    def preserves_argmax(self) -> bool:
        return True

    def log_probs(self, logits, *, features=None, depth=None):  # type: ignore[override]
        scaled = F.log_softmax(temperature_scale(logits, self.temperature), dim=-1)
        kept = keep_argmax_uniform(logits, self.num_classes).log().to(scaled.dtype)
        return torch.where(self.accepted(logits)[:, None], scaled, kept)

    def forward(self, logits, *, features=None, depth=None):  # type: ignore[override]
        """Calibrated probabilities; a rejected voxel gets ``keep_argmax_uniform`` of its logits."""
        self._check_inputs(logits, features, depth)
        probs = F.softmax(temperature_scale(logits, self.temperature), dim=-1)
        rejected = (~self.accepted(logits)).nonzero().squeeze(1)
        if rejected.numel():
            probs.index_copy_(0, rejected, keep_argmax_uniform(logits.index_select(0, rejected), self.num_classes)
                              .to(probs.dtype))
        return probs
