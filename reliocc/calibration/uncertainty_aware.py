"""ReliOcc's uncertainty-aware calibration and its ablations (network frozen).

An uncertainty head (MLP on the standardised voxel feature v_i) predicts sigma_i > 0. The
calibrated distribution is

    T_i = max(k1 sigma_i + k2, MIN_TEMPERATURE),   probs_i = softmax((w * z_i + b) / T_i)

with w (C,) the diagonal of W (from the identity) and b (C,) a bias (from 0). The loss is

    weight_au * L_au + weight_ru * L_ru + weight_calib * L_calib        (paper: 1.5, 1.0, 4.0)

    L_au    = CE(z_i + sigma_i eps_i, y_i), eps_i ~ N(0, I) from the generator (frozen logits z)
    L_ru    = -sum_c t_c log softmax(head(lambda v_i + (1 - lambda) v_j))_c,
              t = onehot(y_i) + onehot(y_j), lambda = sigma_i / (sigma_i + sigma_j),
              j a random permutation of the batch (the frozen completion head ``head``)
    L_calib = NLL of probs

Variants: ``reliocc_cal`` (L_au + L_ru), ``reliocc_cal_abs`` (L_au), ``reliocc_cal_rel`` (L_ru),
``reliocc_cal_scale`` (L_calib only: sigma is trained by the calibration NLL alone),
``reliocc_cal_noaffine`` (L_au + L_ru with w = 1 and b = 0 whatever ``affine`` says).

A diagonal W with unequal entries, or a bias, can change the argmax: ``preserves_argmax`` is
False unless the config sets ``affine: false`` (w fixed at 1, b at 0; only T_i then acts).
"""

from __future__ import annotations

import dataclasses
import math

import torch
import torch.nn.functional as F
from torch import nn

from reliocc.calibration.protocol import Calibrator, VoxelBatch
from reliocc.calibration.config import MIN_TEMPERATURE, SIGMA_FLOOR, ReliOccCalConfig
from reliocc.calibration.scores import negative_log_likelihood
from reliocc.losses.uncertainty import absolute_uncertainty_loss, relative_uncertainty_loss
from reliocc.models.outputs import VoxelOutputs

FEATURE_STD_FLOOR = 1e-6
"""Features with a smaller calib-split standard deviation are only centred."""


class UncertaintyAwareCalibration(Calibrator):
    """``reliocc_cal``: softmax((w z + b) / T_sigma) with sigma from an MLP on v, L_au + L_ru + L_calib."""

    name = "reliocc_cal"
    Config = ReliOccCalConfig
    needs_features = True
    needs_head = True
    uses_au = True
    uses_ru = True

    def __init__(self, *, num_classes: int, feature_dim: int, config: ReliOccCalConfig) -> None:
        super().__init__(num_classes=num_classes, feature_dim=feature_dim, config=config)
        d, h = feature_dim, config.hidden
        # Plain tensors (no nn.Linear, whose default init draws from the global RNG).
        # ``reset_parameters`` draws the hidden layer from the fit's generator; the output layer
        # starts at 0, so sigma = init_sigma everywhere and, with k1 = 0 and k2 = 1, the unfitted
        # module returns softmax(z).
        self.w1 = nn.Parameter(torch.zeros(h, d))
        self.b1 = nn.Parameter(torch.zeros(h))
        self.w2 = nn.Parameter(torch.zeros(1, h))
        self.b2 = nn.Parameter(torch.tensor([_softplus_inverse(config.init_sigma - SIGMA_FLOOR)]))
        self.register_buffer("feature_mean", torch.zeros(d))
        self.register_buffer("feature_std", torch.ones(d))
        self.k1 = nn.Parameter(torch.tensor(float(config.init_k1)))
        self.k2 = nn.Parameter(torch.tensor(float(config.init_k2)))
        self.diag_weight = nn.Parameter(torch.ones(num_classes), requires_grad=config.affine)
        self.bias = nn.Parameter(torch.zeros(num_classes), requires_grad=config.affine)

    @property
    def preserves_argmax(self) -> bool:
        return not self.cfg.affine

    def reset_parameters(self, generator: torch.Generator) -> None:
        bound = 1.0 / math.sqrt(self.feature_dim)  # nn.Linear's default range, drawn from our generator
        for tensor in (self.w1, self.b1):
            tensor.data.copy_(_uniform(tensor.shape, bound, generator).to(tensor.device))
        self.w2.data.zero_()
        self.b2.data.fill_(_softplus_inverse(self.cfg.init_sigma - SIGMA_FLOOR))
        self.k1.data.fill_(self.cfg.init_k1)
        self.k2.data.fill_(self.cfg.init_k2)
        self.diag_weight.data.fill_(1.0)
        self.bias.data.zero_()

    def sigma(self, features: torch.Tensor) -> torch.Tensor:
        """Per-voxel uncertainty (N,) > 0 from the voxel features (N, D)."""
        # The standardisation (x - mean) / std folded into the first layer (two (N, D) passes fewer).
        w1 = self.w1 / self.feature_std
        hidden = F.relu(F.linear(features, w1, self.b1 - w1 @ self.feature_mean))
        return F.softplus(F.linear(hidden, self.w2, self.b2)).squeeze(-1) + SIGMA_FLOOR

    def temperature(self, sigma: torch.Tensor) -> torch.Tensor:
        """T_sigma = max(k1 sigma + k2, MIN_TEMPERATURE), (N,)."""
        return (self.k1 * sigma + self.k2).clamp_min(MIN_TEMPERATURE)

    def _affine(self, logits: torch.Tensor, sigma: torch.Tensor) -> torch.Tensor:
        """(w * z + b) / T_sigma, (N, C)."""
        return torch.addcmul(self.bias, self.diag_weight, logits) * self.temperature(sigma).reciprocal()[:, None]

    def scaled_logits(self, logits, *, features=None, depth=None):  # type: ignore[override]
        return self._affine(logits, self.sigma(features))

    def prepare(self, outputs: VoxelOutputs, *, generator: torch.Generator):  # type: ignore[override]
        features = outputs.features.double()
        self.feature_mean.copy_(features.mean(dim=0))
        std = features.std(dim=0, correction=0)
        self.feature_std.copy_(torch.where(std > FEATURE_STD_FLOOR, std, torch.ones_like(std)))
        return None, {}

    def loss_terms(self, batch: VoxelBatch, *, head, generator) -> dict[str, torch.Tensor]:  # type: ignore[override]
        sigma = self.sigma(batch.features)
        log_p = F.log_softmax(self._affine(batch.logits, sigma), dim=-1)
        terms = {"calib": negative_log_likelihood(log_p, batch.labels)}
        if self.uses_au:  # unweighted by class: the calibration objective sees the calib split's own balance
            terms["au"] = absolute_uncertainty_loss(batch.logits, sigma, batch.labels, None, generator)
        if self.uses_ru:  # the paper's target onehot(y_i) + onehot(y_j) sums to 2: twice the online (halved) loss
            terms["ru"] = 2.0 * relative_uncertainty_loss(batch.features, sigma, batch.labels, head, None, generator)
        return terms

    def loss_weights(self) -> dict[str, float]:
        return {"calib": self.cfg.weight_calib, "au": self.cfg.weight_au, "ru": self.cfg.weight_ru}

    def fit_info(self) -> dict[str, float]:
        return {"k1": float(self.k1.detach()), "k2": float(self.k2.detach()),
                "diag_weight_mean": float(self.diag_weight.mean()), "bias_abs_max": float(self.bias.abs().max())}


class ScalingOnlyCalibration(UncertaintyAwareCalibration):
    """``reliocc_cal_scale``: T_sigma, sigma trained by the calibration NLL only."""

    name = "reliocc_cal_scale"
    needs_head = False
    uses_au = False
    uses_ru = False


class AbsoluteUncertaintyCalibration(UncertaintyAwareCalibration):
    """``reliocc_cal_abs``: scaling + L_au."""

    name = "reliocc_cal_abs"
    needs_head = False
    uses_ru = False


class RelativeUncertaintyCalibration(UncertaintyAwareCalibration):
    """``reliocc_cal_rel``: scaling + L_ru."""

    name = "reliocc_cal_rel"
    uses_au = False


class ArgmaxPreservingCalibration(UncertaintyAwareCalibration):
    """``reliocc_cal_noaffine``: the full loss with w = 1 and b = 0 fixed (``affine: false``), so only
    T_sigma acts and the argmax, hence IoU and mIoU, stay the baseline's."""

    name = "reliocc_cal_noaffine"

    def __init__(self, *, num_classes: int, feature_dim: int, config: ReliOccCalConfig) -> None:
        super().__init__(num_classes=num_classes, feature_dim=feature_dim,
                         config=dataclasses.replace(config, affine=False))


def _softplus_inverse(y: float) -> float:
    """x with softplus(x) = y > 0."""
    return y + math.log(-math.expm1(-y))


def _uniform(shape: torch.Size, bound: float, generator: torch.Generator) -> torch.Tensor:
    return (torch.rand(shape, generator=generator, device=generator.device) * 2.0 - 1.0) * bound
