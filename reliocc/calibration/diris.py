"""Dirichlet scaling (DiriS, Kull et al. 2019) with ODIR regularisation.

probs = softmax(W log softmax(z) + b), W (C, C) from the identity and b (C,) from 0, so the
unfitted module returns softmax(z). Loss = NLL + ODIR:

    ODIR(W, b) = lambda / (C (C - 1)) * sum_{i != j} W_ij^2 + mu / C * sum_j b_j^2

(off-diagonal weights and biases pulled to 0, the diagonal left free). A general W can change
the argmax, so ``preserves_argmax`` is False.
"""

from __future__ import annotations


import torch
import torch.nn.functional as F
from torch import nn

from reliocc.calibration.protocol import Calibrator, VoxelBatch
from reliocc.calibration.config import DiriSConfig
from reliocc.calibration.scores import negative_log_likelihood


def odir_penalty(weight: torch.Tensor, bias: torch.Tensor, odir_lambda: float, odir_mu: float) -> torch.Tensor:
    """lambda/(K(K-1)) * sum of off-diagonal W^2 + mu/K * sum b^2; weight (K, K), bias (K,) -> scalar."""
    k = weight.shape[0]
    off_diagonal = weight - torch.diag(torch.diagonal(weight))
    return odir_lambda / (k * (k - 1)) * off_diagonal.square().sum() + odir_mu / k * bias.square().sum()


class DirichletScaling(Calibrator):
    """softmax(W log softmax(z) + b) with a full (C, C) matrix W and bias b."""

    name = "diris"
    Config = DiriSConfig

    def __init__(self, *, num_classes: int, feature_dim: int, config: DiriSConfig) -> None:
        super().__init__(num_classes=num_classes, feature_dim=feature_dim, config=config)
        self.weight = nn.Parameter(torch.eye(num_classes))
        self.bias = nn.Parameter(torch.zeros(num_classes))

    def reset_parameters(self, generator: torch.Generator) -> None:
        self.weight.data.copy_(torch.eye(self.num_classes))
        self.bias.data.zero_()

    @property
    def preserves_argmax(self) -> bool:
        return False

    def scaled_logits(self, logits, *, features=None, depth=None):  # type: ignore[override]
        return F.log_softmax(logits, dim=-1) @ self.weight.T + self.bias

    def loss_terms(self, batch: VoxelBatch, *, head, generator) -> dict[str, torch.Tensor]:  # type: ignore[override]
        log_p = self.log_probs(batch.logits)
        return {
            "nll": negative_log_likelihood(log_p, batch.labels),
            "odir": odir_penalty(self.weight, self.bias, self.cfg.odir_lambda, self.cfg.odir_mu),
        }

    def loss_weights(self) -> dict[str, float]:
        return {"nll": 1.0, "odir": 1.0}

    def fit_info(self) -> dict[str, float]:
        diagonal = torch.diagonal(self.weight)
        off = self.weight - torch.diag(diagonal)
        return {
            "diag_mean": float(diagonal.mean()),
            "offdiag_abs_max": float(off.abs().max()),
            "bias_abs_max": float(self.bias.abs().max()),
        }
