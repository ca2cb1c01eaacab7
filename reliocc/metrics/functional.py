"""The scalar face of the metrics: one tally in, one ``Score`` out, through the batched formulas.

Each function calls its formula of ``reliocc.metrics.formulas`` on a batch of one, so a scalar here
is the very number ``compute()`` and the bootstrap's point estimate give. A ``Score`` is
``(value, reason)``: the value is NaN exactly when the metric is undefined, and then ``reason`` says
why; otherwise ``reason`` is None. Tallies of shape (..., 2) count [wrong, right] voxels; PRR
tallies are ordered by increasing confidence (bin 0 is rejected first). The reliability diagram and
the rejection curves (arrays, not metrics) are drawn here.
"""

from __future__ import annotations

import math

import numpy as np

from reliocc.metrics import formulas
from reliocc.metrics.specs import SPECS

Score = tuple[float, str | None]

NAN = float("nan")


def undefined(reason: str) -> Score:
    """An undefined metric: NaN and why."""
    return NAN, reason


def _score(values: np.ndarray, reason: str) -> Score:
    """The single value of a batched formula's (1,) result, with ``reason`` when it is NaN."""
    value = float(values[0])
    return (NAN, reason) if math.isnan(value) else (value, None)


# ------------------------------------------------------------------------------------------ IoU
def occupancy_scores(confusion: np.ndarray) -> dict[str, Score]:
    """Completion IoU, precision and recall of occupancy (class != 0) from a (C, C) [gt, pred] matrix."""
    states = formulas.SumStates.single({"confusion": np.asarray(confusion, dtype=np.int64)})
    return {key: _metric(states, key) for key in ("iou", "precision", "recall")}


def class_iou(confusion: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-class IoU TP / (TP + FP + FN) and ground-truth support, both (C,) (``formulas.class_iou``).

    A class absent from both the ground truth and the prediction scores 0 (the SemanticKITTI
    convention, which averages over every class).
    """
    cm = np.asarray(confusion)
    return formulas.class_iou(cm[None])[0], cm.sum(1).astype(np.int64)


def mean_iou(confusion: np.ndarray) -> tuple[Score, Score, list[int]]:
    """SemanticKITTI mIoU over the semantic classes 1..C-1 and the mean over those present in the
    ground truth: (miou, miou_present, present classes)."""
    cm = np.asarray(confusion, dtype=np.int64)
    states = formulas.SumStates.single({"confusion": cm})
    present = [c for c in range(1, cm.shape[0]) if cm[c].sum() > 0] if cm.sum() else []
    return _metric(states, "miou"), _metric(states, "miou_present"), present


def _metric(states: formulas.SumStates, key: str) -> Score:
    spec = SPECS[key]
    values = formulas.evaluate(states, [spec])[key]
    return _score(values, formulas.why_undefined(states, spec) if math.isnan(values[0]) else "")


# ------------------------------------------------------------------------------------------ ECE
def expected_calibration_error(tally: np.ndarray, confidence_sum: np.ndarray) -> Score:
    """ECE = sum_m |B_m| / N * |acc(B_m) - conf(B_m)| = sum_m |right_m - sum conf_m| / N (``formulas.ece``).

    Args:
        tally: (M, 2) int [wrong, right] counts per bin.
        confidence_sum: (M,) float sum of confidences per bin.
    """
    tally = np.asarray(tally, dtype=np.int64)
    return _score(formulas.ece(tally[None], np.asarray(confidence_sum, dtype=np.float64)[None]), "no valid voxels")


def reliability_diagram(tally: np.ndarray, confidence_sum: np.ndarray, edges: np.ndarray) -> dict[str, list]:
    """Per-bin data of a reliability diagram: edges, count, mean confidence, accuracy (NaN when empty)."""
    tally = np.asarray(tally, dtype=np.int64)
    count = tally.sum(1)
    safe = np.maximum(count, 1).astype(np.float64)
    mean_confidence = np.where(count > 0, np.asarray(confidence_sum, dtype=np.float64) / safe, np.nan)
    accuracy = np.where(count > 0, tally[:, 1] / safe, np.nan)
    return {
        "bin_lower": [float(x) for x in edges[:-1]],
        "bin_upper": [float(x) for x in edges[1:]],
        "count": [int(x) for x in count],
        "mean_confidence": [float(x) for x in mean_confidence],
        "accuracy": [float(x) for x in accuracy],
    }


# ------------------------------------------------------------------------------------------ PRR
def rejection_area(tally: np.ndarray) -> float:
    """Area under the model's rejection curve (kept errors / N versus rejected fraction), in [0, 1]."""
    return float(formulas.rejection_area(np.asarray(tally, dtype=np.int64)[None])[0])


def prediction_rejection_ratio(tally: np.ndarray) -> Score:
    """PRR = (A_random - A_model) / (A_random - A_oracle) (Malinin et al. 2019; ``formulas.prr``).

    With eps = E / N: A_random = eps / 2, A_oracle = eps^2 / 2, so PRR = (E N - S) / (E (N - E)).
    1 for a perfect ranking, 0 for a random (or constant) one, -1 for the worst.

    Args:
        tally: (K, 2) int [wrong, right] counts per confidence bin, increasing confidence.
    """
    tally = np.asarray(tally, dtype=np.int64)
    return _score(formulas.prr(tally[None]), formulas.rejection_reason(tally))


def relis_prediction_rejection_ratio(tally: np.ndarray) -> Score:
    """The PRR naver/relis reports, for comparison only (a fraction, not percent; ``formulas.prr_relis``).

    relis draws its oracle reaching zero after a fraction eps / 100 of the data (a percent/fraction
    slip), so A_oracle = eps^2 / 200 and its value is about PRR * (1 - eps). It also counts ignored
    pixels as errors, which is not reproduced here: only valid voxels enter.
    """
    tally = np.asarray(tally, dtype=np.int64)
    return _score(formulas.prr_relis(tally[None]), formulas.rejection_reason(tally))


def rejection_curves(tally: np.ndarray, points: int) -> dict[str, list[float]]:
    """Kept errors / N versus the rejected fraction, for the model, random rejection and the oracle.

    The model curve is linear inside each bin (random order among equal-bin voxels).
    """
    tally = np.asarray(tally, dtype=np.int64)
    counts = tally.sum(1)
    fraction = np.linspace(0.0, 1.0, points)
    total = int(counts.sum())
    if total == 0:
        nan = [NAN] * points
        return {"rejected_fraction": fraction.tolist(), "model": nan, "random": nan, "oracle": nan}
    keep = counts > 0
    rejected = np.concatenate(([0.0], np.cumsum(counts[keep]).astype(np.float64)))
    removed = np.concatenate(([0.0], np.cumsum(tally[keep, 0]).astype(np.float64)))
    total_errors = float(removed[-1])
    eps = total_errors / total
    model = (total_errors - np.interp(fraction * total, rejected, removed)) / total
    return {
        "rejected_fraction": fraction.tolist(),
        "model": np.maximum(model, 0.0).tolist(),
        "random": (eps * (1.0 - fraction)).tolist(),
        "oracle": np.maximum(eps - fraction, 0.0).tolist(),
    }
