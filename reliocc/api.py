"""ReliOcc for any network: what a VoxFormer / SGN / MonoScene user adds to their own code, in one module.

Everything here works on plain tensors in the SemanticKITTI voxel order: channel-first volumes
(B, C, X, Y, Z) (x forward, y left, z up; labels (B, X, Y, Z), 255 = ignore). A network with another
layout permutes into it first. Nothing reads files or params.yaml; every random draw comes from the
``torch.Generator`` you pass. See docs/api.md.

Online (training your network)::

    sigma_head = SigmaHead(D, hidden=8)                      # (..., D) -> (..., 1), sigma > 0
    extra, terms = reliocc_losses(logits, features, labels, sigma_head, VoxelwiseHead(your_head), generator)
    loss = your_loss + extra                                 # + 4 L_au + 6 L_ru (the paper's alpha, beta)

Offline (your network frozen)::

    outputs = concatenate_voxels([voxel_outputs(logits, features, labels) for each calib batch])
    calibrator, report = fit_reliocc_calibration(outputs, VoxelwiseHead(your_head), generator=g, epochs=1)
    probs = calibrated_probabilities(calibrator, logits, features)  # (B, C, X, Y, Z)

Metrics::

    metrics = OccupancyMetrics()                              # 20 classes, 15 ECE bins
    metrics.update(probs, labels, uncertainty=None)           # per batch, streaming
    metrics.compute()                                         # {"iou", "miou", "ece_sem", "prr_sem", ...}
"""

from __future__ import annotations

import torch
from torch import nn

from reliocc.calibration.config import ReliOccCalConfig
from reliocc.calibration.files import load_calibrator, save_calibrator
from reliocc.calibration.fitting import FitReport, fit_calibrator
from reliocc.calibration.uncertainty_aware import UncertaintyAwareCalibration
from reliocc.classes import CLASS_NAMES, IGNORE, NUM_CLASSES
from reliocc.errors import ConfigError
from reliocc.losses.occupancy import gather_voxels, valid_voxels
from reliocc.losses.uncertainty import absolute_uncertainty_loss, relative_uncertainty_loss
from reliocc.metrics.accumulators import OccupancyMetrics
from reliocc.metrics.label_predictions import write_label_prediction
from reliocc.models.outputs import VoxelOutputs
from reliocc.models.uncertainty import SigmaHead
from reliocc.seeds import torch_generator

__all__ = [
    "PAPER_ALPHA", "PAPER_BETA", "PAPER_CALIBRATION", "PAPER_CALIBRATION_LR",
    "SigmaHead", "VoxelwiseHead", "absolute_uncertainty_loss", "relative_uncertainty_loss", "reliocc_losses",
    "VoxelOutputs", "voxel_outputs", "concatenate_voxels", "UncertaintyAwareCalibration", "ReliOccCalConfig",
    "fit_reliocc_calibration", "FitReport", "calibrated_probabilities", "save_calibrator", "load_calibrator",
    "OccupancyMetrics", "write_label_prediction", "torch_generator", "CLASS_NAMES", "NUM_CLASSES", "IGNORE",
]

PAPER_ALPHA = 4.0
"""Weight of L_au in the online loss (paper section 5.1: (alpha, beta) = (4.0, 6.0) for VoxFormer and SGN)."""
PAPER_BETA = 6.0
"""Weight of L_ru in the online loss."""
PAPER_CALIBRATION = ReliOccCalConfig(hidden=16, init_sigma=1.0, init_k1=0.0, init_k2=1.0, affine=True,
                                     weight_au=1.5, weight_ru=1.0, weight_calib=4.0)
"""ReliOcc-Cal's settings: the paper's loss weights (L_au, L_ru, L_calib) = (1.5, 1.0, 4.0); a 16-unit
sigma MLP that starts at sigma = 1 with T_sigma = 0 sigma + 1, so the unfitted calibrator is softmax(z)."""
PAPER_CALIBRATION_LR = 1e-3
"""The paper's calibration learning rate (AdamW)."""


class VoxelwiseHead(nn.Module):
    """Your completion head, evaluated on voxel features in rows: (M, D) -> (M, C).

    L_ru runs the head on mixed features of random voxel pairs, one row per pair. A head that is a
    pointwise 3D block on channel-first volumes (``Conv3d(D, C, 1)``, with BatchNorm3d/ReLU before it, as
    VoxFormer's and SGN's last layers) is applied here to a (1, D, M, 1, 1) volume; a ``Linear(D, C)`` head
    is applied to the rows directly. Kernels larger than 1 mix neighbours and are refused.
    """

    def __init__(self, head: nn.Module) -> None:
        super().__init__()
        for module in head.modules():
            if isinstance(module, (nn.Conv1d, nn.Conv2d, nn.Conv3d)) and any(k != 1 for k in module.kernel_size):
                raise ConfigError(f"VoxelwiseHead: {module} has kernel {module.kernel_size}; the head must act on "
                                  "each voxel alone (1x1x1 kernels)")
        self.head = head
        self.rows = isinstance(head, nn.Linear)

    def forward(self, features: torch.Tensor) -> torch.Tensor:
        if self.rows:
            return self.head(features)
        volume = features.t().reshape(1, features.shape[1], features.shape[0], 1, 1)
        out = self.head(volume)
        return out.reshape(out.shape[1], -1).t()


def reliocc_losses(
    logits: torch.Tensor,
    features: torch.Tensor,
    labels: torch.Tensor,
    sigma_head: nn.Module,
    head: nn.Module,
    generator: torch.Generator,
    *,
    alpha: float = PAPER_ALPHA,
    beta: float = PAPER_BETA,
    class_weights: torch.Tensor | None = None,
) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
    """``alpha L_au + beta L_ru`` over the valid voxels of a batch, to add to your network's loss.

    Args:
        logits: (B, C, X, Y, Z) completion logits z of your head.
        features: (B, D, X, Y, Z) the voxel features v your head reads (z = head(v)).
        labels: (B, X, Y, Z) integer classes, 255 = ignore.
        sigma_head: (M, D) -> (M, 1) positive uncertainty, e.g. ``SigmaHead(D, hidden=8)``.
        head: (M, D) -> (M, C), your completion head as rows (``VoxelwiseHead(your_head)``); L_ru's
            gradients flow through it into v and sigma.
        generator: draws L_au's noise and L_ru's pairs (on the tensors' device).
        class_weights: (C,) weights of both terms, as your weighted cross entropy, or None.
    Returns:
        (the weighted sum, {"au": L_au, "ru": L_ru, "sigma_mean": mean sigma}, detached).

    L_au = CE_w(z + sigma eps, y), eps ~ N(0, I); L_ru = CE of head(lambda v_i + (1 - lambda) v_j) against
    (onehot(y_i) + onehot(y_j)) / 2 with lambda = sigma_i / (sigma_i + sigma_j), j a random permutation
    (the paper's two-hot target halved so that L_ru is on one cross entropy's scale; docs/api.md).
    """
    if logits.ndim != 5 or features.ndim != 5 or logits.shape[0] != features.shape[0] or \
            logits.shape[2:] != features.shape[2:] or labels.shape != (logits.shape[0], *logits.shape[2:]):
        raise ConfigError(f"expected logits (B, C, X, Y, Z), features (B, D, X, Y, Z) and labels (B, X, Y, Z) of one "
                          f"grid; got {tuple(logits.shape)}, {tuple(features.shape)}, {tuple(labels.shape)}")
    z, y, mask = valid_voxels(logits, labels)
    v = gather_voxels(features, mask)
    sigma = sigma_head(v)
    au = absolute_uncertainty_loss(z, sigma, y, class_weights, generator)
    ru = relative_uncertainty_loss(v, sigma.reshape(-1), y, head, class_weights, generator)
    total = alpha * au + beta * ru
    return total, {"au": au.detach(), "ru": ru.detach(), "sigma_mean": sigma.detach().mean()}


def voxel_outputs(
    logits: torch.Tensor, features: torch.Tensor, labels: torch.Tensor, depth: torch.Tensor | None = None
) -> VoxelOutputs:
    """The valid voxels of one batch of a frozen network's pass, as rows for calibration.

    Args:
        logits: (B, C, X, Y, Z); features: (B, D, X, Y, Z); labels: (B, X, Y, Z), 255 = ignore.
        depth: (B, X, Y, Z) metres from the sensor, needed by DeptS only (zeros when None).
    Returns:
        ``VoxelOutputs`` with logits (N, C) and features (N, D) float32, labels (N,) int64, depth (N,).
    """
    with torch.no_grad():
        z, y, mask = valid_voxels(logits, labels)
        v = gather_voxels(features, mask)
        d = torch.zeros(y.shape[0], device=z.device) if depth is None else depth.reshape(-1)[mask]
        return VoxelOutputs(logits=z.float(), features=v.float(), labels=y, depth=d.float())


def concatenate_voxels(parts: list[VoxelOutputs]) -> VoxelOutputs:
    """One ``VoxelOutputs`` of several batches' rows."""
    if not parts:
        raise ConfigError("concatenate_voxels: no batches given")
    return VoxelOutputs(*(torch.cat([getattr(p, name) for p in parts]) for name in ("logits", "features", "labels",
                                                                                      "depth")))


def fit_reliocc_calibration(
    outputs: VoxelOutputs,
    head: nn.Module,
    *,
    generator: torch.Generator,
    epochs: int = 1,
    lr: float = PAPER_CALIBRATION_LR,
    batch_size: int = 512,
    max_steps: int | None = None,
    config: ReliOccCalConfig = PAPER_CALIBRATION,
) -> tuple[UncertaintyAwareCalibration, FitReport]:
    """Fit ReliOcc's uncertainty-aware calibrator on a frozen network's calib-split voxels.

    probs = softmax((w z + b) / T_sigma), T_sigma = max(k1 sigma + k2, 0.01), sigma = MLP(standardised v),
    trained with 1.5 L_au + 1.0 L_ru + 4.0 NLL (AdamW, ``lr``) over shuffled batches of ``batch_size`` voxels
    for ``epochs`` passes (or ``max_steps`` steps). Your network and ``head`` stay frozen.

    Args:
        outputs: the calib split's valid voxels (``voxel_outputs`` / ``concatenate_voxels``).
        head: your completion head as rows (``VoxelwiseHead``), (M, D) -> (M, C).
    Returns:
        the fitted calibrator (``calibrator(logits (N, C), features=(N, D)) -> probs (N, C)``) and the fit report.
    """
    calibrator = UncertaintyAwareCalibration(num_classes=outputs.logits.shape[1], feature_dim=outputs.features.shape[1],
                                             config=config)
    report = fit_calibrator(calibrator, outputs, head=head, epochs=epochs, lr=lr, batch_size=batch_size,
                            generator=generator, max_steps=max_steps)
    return calibrator, report


def calibrated_probabilities(
    calibrator: nn.Module, logits: torch.Tensor, features: torch.Tensor, *, chunk_voxels: int = 1 << 18
) -> torch.Tensor:
    """(B, C, X, Y, Z) calibrated probabilities of channel-first logits and features (B, D, X, Y, Z)."""
    b, c = logits.shape[:2]
    grid = logits.shape[2:]
    z = logits.reshape(b, c, -1).transpose(1, 2).reshape(-1, c)
    v = features.reshape(b, features.shape[1], -1).transpose(1, 2).reshape(-1, features.shape[1])
    with torch.no_grad():
        probs = torch.cat([calibrator(z[i:i + chunk_voxels], features=v[i:i + chunk_voxels])
                           for i in range(0, z.shape[0], chunk_voxels)])
    return probs.reshape(b, -1, c).transpose(1, 2).reshape(b, c, *grid)
