"""Per-voxel predictions and confidences: the semantic top-1 and the geometric (occupancy) view.

Semantic: prediction = argmax over the C classes (empty included; the first maximum on ties, as
``torch.argmax``), confidence = the top-1 probability. Geometric: prediction = argmax != 0 (the
SSC convention, so it agrees with the reported IoU), confidence = p_occ = 1 - p_empty when
predicted occupied, else p_empty. The two can disagree with p_occ > 0.5: with p_empty = 0.4 and
two classes at 0.3 the voxel is predicted empty with confidence 0.4.
"""

from __future__ import annotations

import torch

from reliocc.classes import EMPTY


def top1(probs: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Top-1 probability and its class, the first maximum on ties (as ``torch.argmax``).

    Args:
        probs: (C, n) probabilities of n voxels, C <= 256 (each class row contiguous).
    Returns:
        confidence (n,) of probs' dtype and prediction (n,) uint8.

    ``torch.max(dim)`` with indices, ``masked_fill_`` and ``torch.where`` are several times slower
    on CPU than a plain ``amax`` plus one equality pass and uint8 arithmetic per class, so this
    does the latter; no (C, n) temporary is made.
    """
    num_classes, n = probs.shape
    if num_classes > 256:
        raise ValueError(f"top1 supports at most 256 classes; got {num_classes}")
    confidence = probs.amax(0)
    prediction = torch.zeros(n, dtype=torch.uint8, device=probs.device)
    hit = torch.empty(n, dtype=torch.uint8, device=probs.device)
    written = torch.empty_like(prediction)
    # Descending over classes, so the lowest class attaining the maximum is written last:
    # prediction += hit * (cls - prediction).
    for cls in range(num_classes - 1, -1, -1):
        torch.eq(probs[cls], confidence, out=hit.view(torch.bool))
        torch.mul(prediction, hit, out=written)
        prediction.sub_(written).add_(hit, alpha=cls)
    return confidence, prediction


def geometric_view(p_empty: torch.Tensor, prediction: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Occupancy prediction and its confidence.

    Args:
        p_empty: (n,) probability of the empty class.
        prediction: (n,) semantic argmax.
    Returns:
        predicted_occupied (n,) bool and confidence (n,) of p_empty's dtype.
    """
    occupied = prediction != EMPTY
    confidence = torch.where(occupied, torch.rsub(p_empty, 1.0), p_empty)
    return occupied, confidence
