"""Per-voxel scores the calibrators share: predictive entropy, NLL, a top-1 ECE for diagnostics.

The reported metrics come from ``reliocc.metrics``; ``top1_ece`` here only prints a before/after
number when a calibrator is fitted (15 equal-width (lo, hi] bins over all voxels given).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from reliocc.models.outputs import VoxelOutputs


def predictive_entropy(logits: torch.Tensor) -> torch.Tensor:
    """Entropy -sum_c p_c log p_c of softmax(logits) in nats, (N, C) -> (N,).

    Computed as -sum softmax * log_softmax, which stays finite when a probability underflows
    to 0 (p * log p with p = 0 would be 0 * -inf = NaN, the Calib3D DeptS bug). Values are
    clamped to [0, log C] so rounding never gives a negative entropy.
    """
    log_p = F.log_softmax(logits.float(), dim=-1)
    entropy = -(log_p.exp() * log_p).sum(dim=-1)
    return entropy.clamp(min=0.0, max=float(torch.log(torch.tensor(float(logits.shape[-1])))))


def negative_log_likelihood(log_probs: torch.Tensor, labels: torch.Tensor) -> torch.Tensor:
    """Mean -log p_y over voxels: log_probs (N, C), labels (N,) int64 in 0..C-1 -> scalar."""
    return -log_probs.gather(1, labels[:, None]).mean()


def top1_ece(probs: torch.Tensor, labels: torch.Tensor, bins: int = 15) -> float:
    """Expected calibration error of the top-1 confidence, (lo, hi] bins, fraction in [0, 1].

    probs (N, C), labels (N,). Bin b holds confidences in (b/bins, (b+1)/bins]; a confidence of
    exactly 0 cannot occur for a top-1 probability (it is at least 1/C).
    """
    if probs.shape[0] == 0:
        return float("nan")
    confidence, prediction = probs.max(dim=-1)
    correct = (prediction == labels).double()
    index = (torch.ceil(confidence.double() * bins) - 1).clamp(0, bins - 1).long()
    count = torch.zeros(bins, dtype=torch.float64, device=probs.device).index_add_(0, index, torch.ones_like(correct))
    conf_sum = torch.zeros_like(count).index_add_(0, index, confidence.double())
    acc_sum = torch.zeros_like(count).index_add_(0, index, correct)
    return float((conf_sum - acc_sum).abs().sum() / probs.shape[0])


@torch.no_grad()
def calibration_scores(
    outputs: VoxelOutputs, calibrator: torch.nn.Module | None = None, *, bins: int = 15, chunk: int = 1 << 18
) -> dict[str, float]:
    """NLL (nats), top-1 ECE and accuracy of softmax(z) (``calibrator`` None) or of a calibrator,
    over all voxels of ``outputs``, plus the fraction of voxels whose argmax the calibrator changed.

    Runs in chunks of ``chunk`` voxels (bounded memory); the ECE histogram is summed over chunks.
    """
    n = len(outputs)
    count = torch.zeros(bins, dtype=torch.float64)
    conf_sum = torch.zeros_like(count)
    acc_sum = torch.zeros_like(count)
    nll_sum = changed = correct_sum = 0.0
    for lo in range(0, n, chunk):
        logits = outputs.logits[lo : lo + chunk]
        labels = outputs.labels[lo : lo + chunk]
        if calibrator is None:
            probs = torch.softmax(logits.float(), dim=-1)
        else:
            probs = calibrator(logits, features=outputs.features[lo : lo + chunk], depth=outputs.depth[lo : lo + chunk])
        probs = probs.double().cpu()
        labels = labels.cpu()
        nll_sum += float(-probs.gather(1, labels[:, None]).clamp_min(1e-300).log().sum())
        confidence, prediction = probs.max(dim=-1)
        hit = (prediction == labels).double()
        correct_sum += float(hit.sum())
        changed += float((prediction != logits.argmax(dim=-1).cpu()).sum())
        index = (torch.ceil(confidence * bins) - 1).clamp(0, bins - 1).long()
        count.index_add_(0, index, torch.ones_like(hit))
        conf_sum.index_add_(0, index, confidence)
        acc_sum.index_add_(0, index, hit)
    return {
        "nll": nll_sum / n,
        "ece": float((conf_sum - acc_sum).abs().sum() / n),
        "accuracy": correct_sum / n,
        "argmax_changed": changed / n,
    }
