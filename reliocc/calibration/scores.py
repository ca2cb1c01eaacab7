"""Per-voxel scores the calibrators share: predictive entropy, NLL, and the before/after diagnostics
printed when a calibrator is fitted (NLL, top-1 ECE through the metrics' own tallies and formula, accuracy)."""

from __future__ import annotations

import numpy as np
import torch
import torch.nn.functional as F

from reliocc.metrics import formulas
from reliocc.metrics.definitions import PROBABILITY_SUM_TOLERANCE
from reliocc.metrics.results import as_arrays
from reliocc.metrics.specs import SPECS
from reliocc.metrics.statistics import Tallies, tally_batch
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

    Runs in chunks of ``chunk`` voxels (bounded memory). NLL, ECE and accuracy come from the
    metrics' own tallies (``reliocc.metrics.statistics.tally_batch``) and formulas (``nll_sem`` and
    ``ece_sem`` of ``formulas``, the confusion's diagonal), so they are the numbers
    ``OccupancyMetrics`` reports for these voxels (NLL with p(label) clipped at
    ``definitions.PROBABILITY_FLOOR``); probabilities are taken in float64.
    """
    n = len(outputs)
    num_classes = int(outputs.logits.shape[1])
    tallies: Tallies | None = None
    changed = 0.0
    for lo in range(0, n, chunk):
        logits = outputs.logits[lo : lo + chunk]
        labels = outputs.labels[lo : lo + chunk]
        if calibrator is None:
            probs = torch.softmax(logits.float(), dim=-1)
        else:
            probs = calibrator(logits, features=outputs.features[lo : lo + chunk], depth=outputs.depth[lo : lo + chunk])
        probs = probs.double()
        labels = labels.to(probs.device)
        changed += float((probs.argmax(dim=-1) != logits.argmax(dim=-1).to(probs.device)).sum())
        if tallies is None:
            tallies = Tallies.zeros(num_classes, bins, 2, device=probs.device)
        rows = probs.shape[0]
        tally_batch(probs.T.contiguous().view(1, num_classes, rows, 1, 1), labels.view(1, rows, 1, 1), None, tallies,
                    tolerance=PROBABILITY_SUM_TOLERANCE)
    assert tallies is not None, "calibration_scores: no voxels"
    states = formulas.SumStates.single(as_arrays(tallies.tensors()))
    values = formulas.evaluate(states, [SPECS["nll_sem"], SPECS["ece_sem"]])
    confusion = states.raw("confusion")[0]
    return {"nll": float(values["nll_sem"][0]), "ece": float(values["ece_sem"][0]),
            "accuracy": float(np.trace(confusion) / n), "argmax_changed": changed / n}
