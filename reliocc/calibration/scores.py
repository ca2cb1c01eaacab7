"""Per-voxel scores the calibrators share: predictive entropy, NLL, and the before/after diagnostics
printed when a calibrator is fitted (NLL, top-1 ECE with the metrics' own bins and formula, accuracy)."""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from reliocc.metrics.binning import ece_bin_index
from reliocc.metrics.functional import expected_calibration_error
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


@torch.no_grad()
def calibration_scores(
    outputs: VoxelOutputs, calibrator: torch.nn.Module | None = None, *, bins: int = 15, chunk: int = 1 << 18
) -> dict[str, float]:
    """NLL (nats), top-1 ECE and accuracy of softmax(z) (``calibrator`` None) or of a calibrator,
    over all voxels of ``outputs``, plus the fraction of voxels whose argmax the calibrator changed.

    Runs in chunks of ``chunk`` voxels (bounded memory); the ECE tallies (``reliocc.metrics``'
    bins and formula) are summed over chunks.
    """
    n = len(outputs)
    tally = np.zeros((bins, 2), dtype=np.int64)
    conf_sum = np.zeros(bins, dtype=np.float64)
    nll_sum = changed = correct_sum = 0.0
    for lo in range(0, n, chunk):
        logits = outputs.logits[lo : lo + chunk]
        labels = outputs.labels[lo : lo + chunk].cpu()
        if calibrator is None:
            probs = torch.softmax(logits.float(), dim=-1)
        else:
            probs = calibrator(logits, features=outputs.features[lo : lo + chunk], depth=outputs.depth[lo : lo + chunk])
        probs = probs.double().cpu()
        nll_sum += float(-probs.gather(1, labels[:, None]).clamp_min(1e-300).log().sum())
        confidence, prediction = probs.max(dim=-1)
        hit = (prediction == labels).long()
        correct_sum += float(hit.sum())
        changed += float((prediction != logits.argmax(dim=-1).cpu()).sum())
        index = ece_bin_index(confidence, bins).long()
        tally += np.stack([np.bincount(index[hit == k].numpy(), minlength=bins) for k in (0, 1)], axis=1)
        conf_sum += np.bincount(index.numpy(), weights=confidence.numpy(), minlength=bins)
    ece, _ = expected_calibration_error(tally, conf_sum)
    return {"nll": nll_sum / n, "ece": ece, "accuracy": correct_sum / n, "argmax_changed": changed / n}
