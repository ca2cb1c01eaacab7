"""Every metric once: a batched pure function of summed tallies (numpy), leading axis R.

R = 1 gives the point estimate (``results.summarise``, i.e. ``OccupancyMetrics.compute()``), R > 1
the bootstrap replicates (``bootstrap.replicate_metrics``), so both are the same float operations and
agree bit for bit. Tallies follow ``statistics.Tallies`` with the leading axis added: a (C, C)
confusion becomes (R, C, C), a (3, K, 2) histogram (R, 3, K, 2). Every function returns (R,) float64,
NaN where the metric is undefined; ``why_undefined`` says why (for R = 1).

``FORMULAS`` maps a spec's ``formula`` (``reliocc.metrics.specs``) to its function on ``SumStates``.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Iterable, Mapping

import numpy as np

from reliocc.errors import ConfigError
from reliocc.metrics.definitions import FIXED_POINT_BITS
from reliocc.metrics.specs import MetricSpec


def ratio(numerator: np.ndarray, denominator: np.ndarray) -> np.ndarray:
    """numerator / denominator as float64, NaN where the denominator is 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        value = np.asarray(numerator).astype(np.float64) / np.asarray(denominator).astype(np.float64)
    return np.where(np.asarray(denominator) > 0, value, np.nan)


# ------------------------------------------------------------------------------------------ IoU
def _occupancy_counts(cm: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(R, C, C) [gt, pred] -> (R,) TP, FP, FN of occupancy (class != 0)."""
    return cm[:, 1:, 1:].sum((1, 2)), cm[:, 0, 1:].sum(1), cm[:, 1:, 0].sum(1)


def iou(cm: np.ndarray) -> np.ndarray:
    """Completion IoU TP / (TP + FP + FN) of occupancy."""
    tp, fp, fn = _occupancy_counts(cm)
    return ratio(tp, tp + fp + fn)


def precision(cm: np.ndarray) -> np.ndarray:
    """Occupancy precision TP / (TP + FP)."""
    tp, fp, _ = _occupancy_counts(cm)
    return ratio(tp, tp + fp)


def recall(cm: np.ndarray) -> np.ndarray:
    """Occupancy recall TP / (TP + FN)."""
    tp, _, fn = _occupancy_counts(cm)
    return ratio(tp, tp + fn)


def class_iou(cm: np.ndarray) -> np.ndarray:
    """(R, C, C) -> (R, C) IoU TP_c / (TP_c + FP_c + FN_c); a class absent from ground truth and
    prediction scores 0 (the SemanticKITTI convention)."""
    cm = np.asarray(cm, dtype=np.float64)
    tp = np.diagonal(cm, axis1=1, axis2=2)
    denominator = cm.sum(2) + cm.sum(1) - tp
    return np.divide(tp, denominator, out=np.zeros_like(tp), where=denominator > 0)


def miou(cm: np.ndarray) -> np.ndarray:
    """SemanticKITTI mIoU: the mean of ``class_iou`` over the semantic classes 1..C-1 (NaN without valid voxels)."""
    iou_c = np.ascontiguousarray(class_iou(cm)[:, 1:])
    return np.where(cm.sum((1, 2)) > 0, iou_c.mean(1), np.nan)


def miou_present(cm: np.ndarray) -> np.ndarray:
    """The mean of ``class_iou`` over the semantic classes present in each row's ground truth.

    Rows are grouped by their set of present classes so that each mean is over a compact array (the
    same float sum whatever R is).
    """
    iou_c = np.ascontiguousarray(class_iou(cm)[:, 1:])
    present = cm.sum(2)[:, 1:] > 0
    out = np.full(cm.shape[0], np.nan)
    patterns, which = np.unique(present, axis=0, return_inverse=True)
    for k, pattern in enumerate(patterns):
        rows = np.flatnonzero(which.ravel() == k)
        if pattern.any():
            out[rows] = iou_c[np.ix_(rows, np.flatnonzero(pattern))].mean(1)
    return np.where(cm.sum((1, 2)) > 0, out, np.nan)


# ------------------------------------------------------------------------------------------ ECE
def confidence_sums(words: np.ndarray) -> np.ndarray:
    """(..., 2) int64 fixed-point words (units 2^-26 and 2^-52) -> (...) float64 sums of confidences."""
    unit = float(1 << FIXED_POINT_BITS)
    return words[..., 0] / unit + words[..., 1] / (unit * unit)


def ece(tally: np.ndarray, confidence: np.ndarray) -> np.ndarray:
    """ECE = sum_m |right_m - sum conf_m| / N from (R, M, 2) [wrong, right] counts and (R, M) confidence sums."""
    gap = np.abs(tally[..., 1].astype(np.float64) - confidence)
    total = tally.sum((-2, -1))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(total > 0, gap.sum(-1) / total, np.nan)


# ------------------------------------------------------------------------------------------ PRR
def rejection_sums(tally: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(R, K, 2) [wrong, right] by increasing confidence -> (N, E, S), S = 2 N^2 A_model.

    Rejecting bin b (n_b voxels, e_b errors, R_b errors still kept before it) in random order lowers
    the kept errors linearly, so its strip of the rejection curve has area n_b (2 R_b - e_b) / (2 N^2):
    the exact trapezoid area when a bin holds one tie group, its expectation under random tie-breaking.
    """
    errors = tally[..., 0]
    counts = tally.sum(-1)
    total, total_errors = counts.sum(-1), errors.sum(-1)
    if total.max(initial=0) > math.isqrt(np.iinfo(np.int64).max):
        raise ConfigError("PRR tallies hold too many voxels for exact int64 products")
    remaining = total_errors[:, None] - (np.cumsum(errors, -1) - errors)
    strip = (counts.astype(np.float64) * (2.0 * remaining - errors)).sum(-1)
    return total, total_errors, strip


def _rejection_defined(total: np.ndarray, total_errors: np.ndarray) -> np.ndarray:
    return (total_errors > 0) & (total_errors < total)


def prr(tally: np.ndarray) -> np.ndarray:
    """PRR = (A_random - A_model) / (A_random - A_oracle) = (E N - S) / (E (N - E)) (Malinin et al. 2019)."""
    total, total_errors, strip = rejection_sums(tally)
    with np.errstate(divide="ignore", invalid="ignore"):
        value = ((total_errors * total).astype(np.float64) - strip) / (total_errors * (total - total_errors)).astype(np.float64)
    return np.where(_rejection_defined(total, total_errors), value, np.nan)


def prr_relis(tally: np.ndarray) -> np.ndarray:
    """The PRR naver/relis reports (oracle area eps^2 / 200, about PRR (1 - eps)); for comparison only."""
    total, total_errors, strip = rejection_sums(tally)
    with np.errstate(divide="ignore", invalid="ignore"):
        value = ((total_errors * total).astype(np.float64) - strip) / (total_errors * (total - total_errors / 100.0))
    return np.where(_rejection_defined(total, total_errors), value, np.nan)


def rejection_area(tally: np.ndarray) -> np.ndarray:
    """Area under the model's rejection curve (kept errors / N versus rejected fraction), in [0, 1]."""
    total, _, strip = rejection_sums(tally)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(total > 0, strip / (2.0 * total * total), np.nan)


# -------------------------------------------------------------------------------- the sum-states
class SumStates:
    """The tallies of R rows, fetched lazily by name and cached, with their reported views.

    Args:
        fetch: tally name (a ``statistics.Tallies`` field) -> (R, ...) int64 array.
    """

    def __init__(self, fetch: Callable[[str], np.ndarray]) -> None:
        self._fetch = fetch
        self._cache: dict[tuple[str, str], np.ndarray] = {}

    @classmethod
    def single(cls, tensors: Mapping[str, np.ndarray]) -> SumStates:
        """One row (R = 1) from a ``Tallies.tensors()``-like dict of arrays."""
        return cls(lambda name: np.asarray(tensors[name])[None])

    def raw(self, name: str) -> np.ndarray:
        if (name, "") not in self._cache:
            self._cache[(name, "")] = self._fetch(name)
        return self._cache[(name, "")]

    def view(self, name: str, view: str) -> np.ndarray:
        """The reported ``geo``, ``sem`` (= sem_free + sem_occupied) or ``sem_occupied`` view of an
        (R, 3, ...) tally over the internal views (``definitions.VIEWS``), contiguous."""
        if (name, view) not in self._cache:
            tally = self.raw(name)
            if view == "geo":
                value = np.ascontiguousarray(tally[:, 0])
            elif view == "sem":
                value = tally[:, 1] + tally[:, 2]
            elif view == "sem_occupied":
                value = np.ascontiguousarray(tally[:, 2])
            else:
                raise ConfigError(f"unknown view {view!r}; expected geo, sem or sem_occupied")
            self._cache[(name, view)] = value
        return self._cache[(name, view)]


def ranking_tally(spec: MetricSpec) -> str:
    """The histogram a ranking metric reads: ranked by confidence or by the learned uncertainty."""
    return "prr_sigma_tally" if spec.ranking == "sigma" else "prr_tally"


Formula = Callable[[SumStates, MetricSpec], np.ndarray]

FORMULAS: dict[str, Formula] = {
    "iou": lambda s, spec: iou(s.raw("confusion")),
    "precision": lambda s, spec: precision(s.raw("confusion")),
    "recall": lambda s, spec: recall(s.raw("confusion")),
    "miou": lambda s, spec: miou(s.raw("confusion")),
    "miou_present": lambda s, spec: miou_present(s.raw("confusion")),
    "ece": lambda s, spec: ece(s.view("ece_tally", spec.tally_view),
                               confidence_sums(s.view("ece_confidence", spec.tally_view))),
    "prr": lambda s, spec: prr(s.view(ranking_tally(spec), spec.tally_view)),
    "prr_relis": lambda s, spec: prr_relis(s.view(ranking_tally(spec), spec.tally_view)),
}


def evaluate(states: SumStates, specs: Iterable[MetricSpec]) -> dict[str, np.ndarray]:
    """Metric key -> (R,) float64 values of every spec, NaN where undefined."""
    out = {}
    for spec in specs:
        try:
            formula = FORMULAS[spec.formula]
        except KeyError:
            raise ConfigError(f"metric {spec.key!r} names unknown formula {spec.formula!r}") from None
        out[spec.key] = formula(states, spec)
    return out


# ---------------------------------------------------------------------------- why undefined (R = 1)
def rejection_reason(tally: np.ndarray) -> str:
    """Why the rejection metrics of a (K, 2) tally are undefined (or "undefined")."""
    total, total_errors = int(tally.sum()), int(tally[..., 0].sum())
    if total == 0:
        return "no valid voxels"
    if total_errors == 0:
        return "no errors: every voxel is right, so rejection cannot improve anything"
    if total_errors == total:
        return "every voxel is wrong: the oracle and random rejection curves coincide"
    return "undefined"


def _confusion_reason(spec: MetricSpec, cm: np.ndarray) -> str:
    if cm.sum() == 0 and spec.formula in ("miou", "miou_present"):
        return "no valid voxels"
    return {
        "iou": "no voxel is occupied in the ground truth or the prediction",
        "precision": "no voxel is predicted occupied",
        "recall": "no voxel is occupied in the ground truth",
        "miou_present": "no semantic class occurs in the ground truth",
    }.get(spec.formula, "undefined")


def why_undefined(states: SumStates, spec: MetricSpec) -> str:
    """Why ``spec`` is NaN on the single row of ``states`` (one line for ``undefined``)."""
    if spec.formula in ("iou", "precision", "recall", "miou", "miou_present"):
        return _confusion_reason(spec, states.raw("confusion")[0])
    if spec.formula in ("prr", "prr_relis"):
        return rejection_reason(states.view(ranking_tally(spec), spec.tally_view)[0])
    if spec.formula == "ece":
        return "no valid voxels"
    return "undefined"
