"""L_occ: class-weighted cross entropy plus MonoScene's scene-class affinity losses.

Every function here takes *valid* voxels only, flattened over the batch: ``logits (N, C)`` and
``labels (N,)`` in 0..C-1 (the caller drops ``IGNORE`` voxels first with :func:`valid_voxels`).
The scene-class affinity losses are pooled over the whole batch, as MonoScene does.

    L_occ = CE_w(z, y) + L_scal^geo(z, y) + L_scal^sem(z, y)

    CE_w      = sum_i w[y_i] * (-log softmax(z_i)[y_i]) / sum_i w[y_i],   w_c = 1 / ln(n_c + 0.001)
    L_scal^geo = BCE(P, 1) + BCE(R, 1) + BCE(S, 1) of the occupancy precision P, recall R and
                 specificity S computed from p_occ = 1 - p_empty against y != 0
    L_scal^sem = mean over classes c present in y of BCE(P_c, 1) + BCE(R_c, 1) + BCE(S_c, 1),
                 with p_c the softmax probability of class c against y == c

BCE(x, 1) = -log(max(x, 1e-30)), so at most ~69 (torch's binary cross entropy caps at 100); the
input, not the output, is clamped so that a zero ratio gives a zero, not a NaN, gradient.
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F

from reliocc.classes import EMPTY, IGNORE
from reliocc.errors import ConfigError

_MIN_RATIO = 1e-30
"""Ratios are clamped here before the log: finite value (~69) and finite gradient (1e30)."""
_MIN_COUNT = math.e
"""Counts below e would give weights above 1 (or negative for 0): they are raised to e."""


def class_weights(counts: torch.Tensor) -> torch.Tensor:
    """MonoScene's class weights ``1 / ln(n_c + 0.001)`` from training voxel counts.

    Args:
        counts: (C,) number of valid training voxels of each class (raw counts, not fractions).

    Returns:
        (C,) float32 weights. Counts below e (absent or nearly absent classes) are raised to e so
        that the weight stays finite, positive and at most 1.
    """
    counts = torch.as_tensor(counts, dtype=torch.float64)
    if counts.ndim != 1 or bool((counts < 0).any()) or not bool(torch.isfinite(counts).all()):
        raise ConfigError(f"class counts must be a 1-D tensor of finite non-negative values, got {counts.tolist()}")
    counts = counts.clamp(min=_MIN_COUNT)
    return (1.0 / torch.log(counts + 0.001)).to(torch.float32)


def valid_voxels(logits: torch.Tensor, labels: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Flatten (B, C, X, Y, Z) logits and (B, X, Y, Z) labels to the valid voxels.

    Returns:
        logits (M, C), labels (M,) int64 (valid voxels in (batch, voxel) C order), and the
        (B*X*Y*Z,) boolean mask of valid voxels.
    """
    flat_labels = labels.reshape(-1)
    mask = flat_labels != IGNORE
    return gather_voxels(logits, mask), flat_labels[mask].long(), mask


def gather_voxels(volume: torch.Tensor, mask: torch.Tensor) -> torch.Tensor:
    """(B, C, X, Y, Z) (or (B, C, N)) -> (M, C) at the voxels where the flat (B*N,) ``mask`` is True.

    Advanced indexing on the channel-first tensor: about 2x cheaper (forward and backward) than
    moving the channels last and masking, which copies the whole volume.
    """
    b, c = volume.shape[:2]
    batch_index, voxel_index = mask.reshape(b, -1).nonzero(as_tuple=True)
    return volume.reshape(b, c, -1)[batch_index, :, voxel_index]


def weighted_cross_entropy(logits: torch.Tensor, labels: torch.Tensor, weights: torch.Tensor | None) -> torch.Tensor:
    """Class-weighted mean cross entropy ``sum w[y] nll / sum w[y]``; 0 when there are no voxels."""
    if labels.numel() == 0:
        return logits.sum() * 0.0
    return F.cross_entropy(logits, labels, weight=weights)


def _neg_log(x: torch.Tensor) -> torch.Tensor:
    return -torch.log(x.clamp(min=_MIN_RATIO))


def _affinity_terms(prob: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """BCE(precision) + BCE(recall) + BCE(specificity) per column.

    Args:
        prob: (N, K) predicted probability of the positive side of K binary problems.
        target: (N, K) float 0/1 ground truth of the same problems.

    Returns:
        (K,) summed terms; a term whose denominator is 0 contributes 0 (MonoScene skips it).
    """
    true_pos = (prob * target).sum(0)
    pred_pos = prob.sum(0)
    gt_pos = target.sum(0)
    gt_neg = (1.0 - target).sum(0)
    true_neg = ((1.0 - prob) * (1.0 - target)).sum(0)
    zero = torch.zeros_like(true_pos)
    precision = torch.where(pred_pos > 0, _neg_log(true_pos / pred_pos.clamp(min=1e-12)), zero)
    recall = torch.where(gt_pos > 0, _neg_log(true_pos / gt_pos.clamp(min=1e-12)), zero)
    specificity = torch.where(gt_neg > 0, _neg_log(true_neg / gt_neg.clamp(min=1e-12)), zero)
    return precision + recall + specificity


def geo_scal_loss(logits: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """MonoScene's geometric scene-class affinity loss on valid voxels (N, C), (N,)."""
    if labels.numel() == 0:
        return logits.sum() * 0.0
    p_occupied = 1.0 - torch.softmax(logits, dim=1)[:, EMPTY]
    occupied = (labels != EMPTY).to(logits.dtype)
    return _affinity_terms(p_occupied[:, None], occupied[:, None]).sum()


def sem_scal_loss(logits: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """MonoScene's semantic scene-class affinity loss on valid voxels, mean over present classes."""
    if labels.numel() == 0:
        return logits.sum() * 0.0
    num_classes = logits.shape[1]
    probs = torch.softmax(logits, dim=1)
    onehot = F.one_hot(labels, num_classes).to(logits.dtype)
    present = onehot.sum(0) > 0
    terms = _affinity_terms(probs, onehot)
    return terms[present].sum() / present.sum()


def occupancy_loss(logits: torch.Tensor, labels: torch.Tensor, weights: torch.Tensor | None) -> dict[str, torch.Tensor]:
    """The three terms of L_occ on valid voxels: ``{"ce", "geo_scal", "sem_scal"}`` (scalars)."""
    return {
        "ce": weighted_cross_entropy(logits, labels, weights),
        "geo_scal": geo_scal_loss(logits, labels),
        "sem_scal": sem_scal_loss(logits, labels),
    }
