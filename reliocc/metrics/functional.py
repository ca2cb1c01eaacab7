"""Metrics as pure functions of the sum-only tallies (numpy arrays; no per-voxel data needed).

A ``Score`` is ``(value, reason)``: the value is NaN exactly when the metric is undefined, and then
``reason`` says why; otherwise ``reason`` is None. Tallies of shape (..., 2) count [wrong, right]
voxels; PRR tallies are ordered by increasing confidence (bin 0 is rejected first).
"""

from __future__ import annotations

import numpy as np

Score = tuple[float, str | None]

NAN = float("nan")


def undefined(reason: str) -> Score:
    """An undefined metric: NaN and why."""
    return NAN, reason


# ------------------------------------------------------------------------------------------ IoU
def occupancy_scores(confusion: np.ndarray) -> dict[str, Score]:
    """Completion IoU, precision and recall of occupancy (class != 0) from a (C, C) [gt, pred] matrix."""
    cm = np.asarray(confusion, dtype=np.float64)
    tp = cm[1:, 1:].sum()
    fp = cm[0, 1:].sum()
    fn = cm[1:, 0].sum()
    out: dict[str, Score] = {}
    for name, denominator, reason in (
        ("iou", tp + fp + fn, "no voxel is occupied in the ground truth or the prediction"),
        ("precision", tp + fp, "no voxel is predicted occupied"),
        ("recall", tp + fn, "no voxel is occupied in the ground truth"),
    ):
        out[name] = (float(tp / denominator), None) if denominator > 0 else undefined(reason)
    return out


def class_iou(confusion: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per-class IoU TP / (TP + FP + FN) and ground-truth support, both (C,).

    A class absent from both the ground truth and the prediction scores 0 (the SemanticKITTI
    convention, which averages over every class).
    """
    cm = np.asarray(confusion, dtype=np.float64)
    tp = np.diag(cm)
    support = cm.sum(1)
    denominator = support + cm.sum(0) - tp
    iou = np.divide(tp, denominator, out=np.zeros_like(tp), where=denominator > 0)
    return iou, support.astype(np.int64)


def mean_iou(confusion: np.ndarray, classes: np.ndarray | list[int]) -> tuple[Score, Score, list[int]]:
    """SemanticKITTI mIoU over ``classes`` and the mean over those present in the ground truth.

    Returns:
        (miou, miou_present, present classes).
    """
    iou, support = class_iou(confusion)
    classes = np.asarray(classes, dtype=np.int64)
    if support.sum() == 0:
        reason = "no valid voxels"
        return undefined(reason), undefined(reason), []
    miou: Score = (float(iou[classes].mean()), None)
    present = [int(c) for c in classes if support[c] > 0]
    if not present:
        return miou, undefined("no semantic class occurs in the ground truth"), present
    return miou, (float(iou[present].mean()), None), present


# ------------------------------------------------------------------------------------------ ECE
def expected_calibration_error(tally: np.ndarray, confidence_sum: np.ndarray) -> Score:
    """ECE = sum_m |B_m| / N * |acc(B_m) - conf(B_m)| = sum_m |right_m - sum conf_m| / N.

    Args:
        tally: (M, 2) int [wrong, right] counts per bin.
        confidence_sum: (M,) float sum of confidences per bin.
    """
    tally = np.asarray(tally, dtype=np.int64)
    total = int(tally.sum())
    if total == 0:
        return undefined("no valid voxels")
    right = tally[:, 1].astype(np.float64)
    return float(np.abs(right - np.asarray(confidence_sum, dtype=np.float64)).sum() / total), None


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
def _prr_sums(tally: np.ndarray) -> tuple[int, int, float]:
    """(N, E, S) with S = 2 N^2 * A_model, A_model the area under the model's rejection curve.

    Rejecting bin b (n_b voxels, e_b errors, R_b errors still kept before it) in random order lowers
    the kept errors linearly, so its strip has area n_b (2 R_b - e_b) / (2 N^2). This is the exact
    trapezoid area of the sort-based curve when each bin holds one tie group, and its expected value
    under random tie-breaking.
    """
    tally = np.asarray(tally, dtype=np.int64)
    errors = tally[:, 0]
    counts = tally.sum(1)
    total, total_errors = int(counts.sum()), int(errors.sum())
    remaining = total_errors - np.concatenate(([0], np.cumsum(errors)[:-1]))
    strip = counts.astype(np.float64) * (2.0 * remaining - errors).astype(np.float64)
    return total, total_errors, float(strip.sum())


def _prrundefined(total: int, total_errors: int) -> str | None:
    if total == 0:
        return "no valid voxels"
    if total_errors == 0:
        return "no errors: every voxel is right, so rejection cannot improve anything"
    if total_errors == total:
        return "every voxel is wrong: the oracle and random rejection curves coincide"
    return None


def rejection_area(tally: np.ndarray) -> float:
    """Area under the model's rejection curve (kept errors / N versus rejected fraction), in [0, 1]."""
    total, _, strip = _prr_sums(tally)
    return strip / (2.0 * total * total) if total else NAN


def prediction_rejection_ratio(tally: np.ndarray) -> Score:
    """PRR = (A_random - A_model) / (A_random - A_oracle) (Malinin et al. 2019).

    With eps = E / N: A_random = eps / 2, A_oracle = eps^2 / 2, so PRR = (E N - S) / (E (N - E)).
    1 for a perfect ranking, 0 for a random (or constant) one, -1 for the worst.

    Args:
        tally: (K, 2) int [wrong, right] counts per confidence bin, increasing confidence.
    """
    total, total_errors, strip = _prr_sums(tally)
    reason = _prrundefined(total, total_errors)
    if reason:
        return undefined(reason)
    return float((total_errors * total - strip) / (total_errors * (total - total_errors))), None


def relis_prediction_rejection_ratio(tally: np.ndarray) -> Score:
    """The PRR naver/relis reports, for comparison only (a fraction, not percent).

    relis draws its oracle reaching zero after a fraction eps / 100 of the data (a percent/fraction
    slip), so A_oracle = eps^2 / 200 and its value is about PRR * (1 - eps). It also counts ignored
    pixels as errors, which is not reproduced here: only valid voxels enter.
    """
    total, total_errors, strip = _prr_sums(tally)
    reason = _prrundefined(total, total_errors)
    if reason:
        return undefined(reason)
    return float((total_errors * total - strip) / (total_errors * (total - total_errors / 100.0))), None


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
