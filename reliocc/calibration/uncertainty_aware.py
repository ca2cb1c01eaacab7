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
``reliocc_cal_scale`` (L_calib only: sigma is trained by the calibration NLL alone).

A diagonal W with unequal entries, or a bias, can change the argmax: ``preserves_argmax`` is
False unless the config sets ``affine: false`` (w fixed at 1, b at 0; only T_i then acts).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import torch
import torch.nn.functional as F
from torch import nn

from reliocc.calibration.base import Calibrator, VoxelBatch
from reliocc.calibration.config import require
from reliocc.calibration.scores import negative_log_likelihood
from reliocc.losses.uncertainty import mix_pairs, soft_cross_entropy
from reliocc.models.outputs import VoxelOutputs

MIN_TEMPERATURE = 1e-2
"""Floor of T_sigma (a numerical guard that keeps the temperature positive)."""
SIGMA_FLOOR = 1e-4
"""sigma = softplus(.) + SIGMA_FLOOR > 0, so lambda = sigma_i / (sigma_i + sigma_j) is defined."""
FEATURE_STD_FLOOR = 1e-6
"""Features with a smaller calib-split standard deviation are only centred."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ReliOccCalConfig:
    hidden: int            # width of the uncertainty MLP's hidden layer
    init_sigma: float      # sigma of every voxel before fitting
    init_k1: float         # T_sigma slope before fitting
    init_k2: float         # T_sigma intercept before fitting
    affine: bool           # learn the diagonal W and bias b (paper); false keeps the argmax
    weight_au: float       # weight of L_au (paper: 1.5)
    weight_ru: float       # weight of L_ru (paper: 1.0)
    weight_calib: float    # weight of L_calib (paper: 4.0)

    def __post_init__(self) -> None:
        name = "reliocc_cal"
        require(self.hidden >= 1, name, f"hidden must be >= 1, got {self.hidden}")
        require(self.init_sigma > SIGMA_FLOOR, name, f"init_sigma must be > {SIGMA_FLOOR}, got {self.init_sigma}")
        require(self.init_k2 > MIN_TEMPERATURE, name, f"init_k2 must be > {MIN_TEMPERATURE}, got {self.init_k2}")
        require(min(self.weight_au, self.weight_ru) >= 0 and self.weight_calib > 0, name,
                f"expected weight_au, weight_ru >= 0 and weight_calib > 0, got "
                f"{self.weight_au}, {self.weight_ru}, {self.weight_calib}")


# ---------------------------------------------------------------------- losses (pure)
def mix_weight(sigma_i: torch.Tensor, sigma_j: torch.Tensor) -> torch.Tensor:
    """lambda = sigma_i / (sigma_i + sigma_j) in (0, 1): the more uncertain voxel gets the larger share."""
    return sigma_i / (sigma_i + sigma_j)


def absolute_uncertainty_loss(
    logits: torch.Tensor, sigma: torch.Tensor, labels: torch.Tensor, noise: torch.Tensor
) -> torch.Tensor:
    """L_au = mean CE(z + sigma * eps, y): logits (N, C), sigma (N,), labels (N,), noise eps (N, C).

    Unweighted by class (the online loss in ``reliocc.losses`` is class-weighted like L_occ):
    the calibration objective must see the calib split's own class balance.
    """
    return F.cross_entropy(logits + sigma[:, None] * noise, labels)


def relative_uncertainty_loss(
    head: nn.Module, features: torch.Tensor, sigma: torch.Tensor, labels: torch.Tensor,
    partner: torch.Tensor, num_classes: int,
) -> torch.Tensor:
    """L_ru: soft CE of head(lambda v_i + (1 - lambda) v_j) against onehot(y_i) + onehot(y_j).

    features (N, D), sigma (N,), labels (N,), partner (N,) long index j of each i. The mix is
    ``reliocc.losses.uncertainty.mix_pairs`` (shared with the online loss). The target sums to
    2, as the paper writes it (not weighted by lambda), so L_ru is twice the CE against the
    (0.5, 0.5) mixture; the online loss normalises the target to sum 1 instead.
    """
    mixed, _ = mix_pairs(features, sigma, partner)
    target = F.one_hot(labels, num_classes).float() + F.one_hot(labels[partner], num_classes).float()
    return soft_cross_entropy(head(mixed), target).mean()


# ---------------------------------------------------------------------- module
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
        x = (features - self.feature_mean) / self.feature_std
        hidden = F.relu(F.linear(x, self.w1, self.b1))
        return F.softplus(F.linear(hidden, self.w2, self.b2)).squeeze(-1) + SIGMA_FLOOR

    def temperature(self, sigma: torch.Tensor) -> torch.Tensor:
        """T_sigma = max(k1 sigma + k2, MIN_TEMPERATURE), (N,)."""
        return (self.k1 * sigma + self.k2).clamp_min(MIN_TEMPERATURE)

    def _affine(self, logits: torch.Tensor, sigma: torch.Tensor) -> torch.Tensor:
        """(w * z + b) / T_sigma, (N, C)."""
        return (self.diag_weight * logits + self.bias) / self.temperature(sigma)[:, None]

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
        if self.uses_au:
            noise = torch.randn(batch.logits.shape, generator=generator, device=generator.device)
            terms["au"] = absolute_uncertainty_loss(batch.logits, sigma, batch.labels, noise.to(batch.logits.device))
        if self.uses_ru:
            n = batch.labels.shape[0]
            partner = torch.randperm(n, generator=generator, device=generator.device).to(batch.labels.device)
            terms["ru"] = relative_uncertainty_loss(head, batch.features, sigma, batch.labels, partner, self.num_classes)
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


def _softplus_inverse(y: float) -> float:
    """x with softplus(x) = y > 0."""
    return y + math.log(-math.expm1(-y))


def _uniform(shape: torch.Size, bound: float, generator: torch.Generator) -> torch.Tensor:
    return (torch.rand(shape, generator=generator, device=generator.device) * 2.0 - 1.0) * bound
