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
from functools import lru_cache

import numpy as np

from reliocc.errors import ConfigError
from reliocc.metrics.definitions import FINE_BIN_OCTAVES, CLASSWISE_BITS, FIXED_POINT_BITS, LIKELIHOOD_BITS, RANGE_NAMES, RANGE_SLOTS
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
    counts = errors + tally[..., 1]  # (a sum over the size-2 axis is several times slower in numpy)
    total, total_errors = counts.sum(-1), errors.sum(-1)
    if total.max(initial=0) > math.isqrt(np.iinfo(np.int64).max):
        raise ConfigError("PRR tallies hold too many voxels for exact int64 products")
    remaining = total_errors[:, None] - (np.cumsum(errors, -1) - errors)
    strip = (counts.astype(np.float64) * (2.0 * remaining - errors)).sum(-1)
    return total, total_errors, strip


def _rejection_defined(total: np.ndarray, total_errors: np.ndarray) -> np.ndarray:
    return (total_errors > 0) & (total_errors < total)


def prr(tally: np.ndarray, sums: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """PRR = (A_random - A_model) / (A_random - A_oracle) = (E N - S) / (E (N - E)) (Malinin et al. 2019);
    ``sums``: ``rejection_sums(tally)`` when already computed."""
    total, total_errors, strip = rejection_sums(tally) if sums is None else sums
    with np.errstate(divide="ignore", invalid="ignore"):
        value = ((total_errors * total).astype(np.float64) - strip) / (total_errors * (total - total_errors)).astype(np.float64)
    return np.where(_rejection_defined(total, total_errors), value, np.nan)


def prr_relis(tally: np.ndarray, sums: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None) -> np.ndarray:
    """The PRR naver/relis reports (oracle area eps^2 / 200, about PRR (1 - eps)); for comparison only."""
    total, total_errors, strip = rejection_sums(tally) if sums is None else sums
    with np.errstate(divide="ignore", invalid="ignore"):
        value = ((total_errors * total).astype(np.float64) - strip) / (total_errors * (total - total_errors / 100.0))
    return np.where(_rejection_defined(total, total_errors), value, np.nan)


def rejection_area(tally: np.ndarray) -> np.ndarray:
    """Area under the model's rejection curve (kept errors / N versus rejected fraction), in [0, 1]."""
    total, _, strip = rejection_sums(tally)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(total > 0, strip / (2.0 * total * total), np.nan)


# -------------------------------------------------------------------- NLL and Brier score
def mean_score(sums: np.ndarray, voxels: np.ndarray) -> np.ndarray:
    """(R,) int64 sums of per-voxel scores in units of 2^-24 (``definitions.LIKELIHOOD_BITS``) and (R,)
    voxel counts -> (R,) mean score (NLL in nats, Brier score), NaN without voxels."""
    return ratio(sums.astype(np.float64) / float(1 << LIKELIHOOD_BITS), voxels)


# ------------------------------------------------------------------ failure detection: AUROC, FPR95
def auroc(tally: np.ndarray) -> np.ndarray:
    """Failure-detection AUROC: P(conf(right) > conf(wrong)) + P(equal) / 2 from (R, K, 2) [wrong, right]
    by increasing confidence; voxels of one bin count as tied (scikit-learn's ``roc_auc_score`` of
    ``right`` scored by confidence, when each bin holds one confidence value)."""
    errors, right = tally[..., 0], tally[..., 1]
    errors_below = np.cumsum(errors, -1) - errors
    pairs = (right * (2 * errors_below + errors)).sum(-1)  # 2 x (concordant + ties / 2), exact int64
    total_right, total_errors = right.sum(-1), errors.sum(-1)
    return ratio(pairs, 2 * total_right * total_errors)


def fpr_at_tpr(tally: np.ndarray, tpr: float = 0.95) -> np.ndarray:
    """FPR95: the fraction of wrong voxels accepted when the confidence threshold accepts ``tpr`` of the
    right ones, on the ROC curve from (R, K, 2) [wrong, right] (linear inside a bin: random order)."""
    errors, right = np.ascontiguousarray(tally[..., ::-1, 0]), np.ascontiguousarray(tally[..., ::-1, 1])  # top bin first
    total_right, total_errors = right.sum(-1), errors.sum(-1)
    accepted_right = np.cumsum(right, -1)
    accepted_errors = np.cumsum(errors, -1)
    target = tpr * total_right.astype(np.float64)
    reached = accepted_right >= target[:, None]
    last = tally.shape[-2] - 1
    first = np.where(reached.any(-1), reached.argmax(-1), last)  # the bin where TPR reaches the target
    rows = np.arange(tally.shape[0])
    right_in, errors_in = right[rows, first], errors[rows, first]
    right_before = accepted_right[rows, first] - right_in
    errors_before = accepted_errors[rows, first] - errors_in
    with np.errstate(divide="ignore", invalid="ignore"):
        part = np.where(right_in > 0, (target - right_before) / right_in, 1.0)
        value = (errors_before + part * errors_in) / total_errors.astype(np.float64)
    return np.where((total_right > 0) & (total_errors > 0), value, np.nan)


# --------------------------------------------------------------- selective risk: AURC and E-AURC
_HARMONIC_TABLE = np.concatenate(([0.0], np.cumsum(1.0 / np.arange(1, 64))))  # H(0..63)


def _harmonic_tail(m: np.ndarray) -> np.ndarray:
    """The terms of the asymptotic series of H(m) after ln m + gamma + 1 / (2 m) (error < 1e-18 for m >= 64)."""
    inverse_square = 1.0 / (m * m)
    return inverse_square * (-1 / 12 + inverse_square * (1 / 120 + inverse_square * (-1 / 252 + inverse_square / 240)))


def harmonic_difference(start: np.ndarray, count: np.ndarray) -> np.ndarray:
    """H(start + count) - H(start) = sum_{j=1..count} 1 / (start + j), elementwise, for integers >= 0.

    For start >= 64 the asymptotic series of H (to the 1/m^8 term), its leading difference taken as
    log1p(count / start) and a rational term, so no cancellation: relative error < 1e-15. The few
    elements with start < 64 are summed from a table of H(0..63) (and the series above it).
    """
    a = np.asarray(start, dtype=np.float64)
    n = np.asarray(count, dtype=np.float64)
    safe = np.maximum(a, 64.0)
    b = safe + n
    out = np.log1p(n / safe) - n / (2 * safe * b) + (_harmonic_tail(b) - _harmonic_tail(safe))
    small = np.flatnonzero(a.ravel() < 64)
    if small.size:
        lo, hi = a.ravel()[small], a.ravel()[small] + n.ravel()[small]
        out.ravel()[small] = _harmonic(hi) - _HARMONIC_TABLE[lo.astype(np.int64)]
    return out


def _harmonic(m: np.ndarray) -> np.ndarray:
    """H(m) for integers m >= 0 (float64): the table below 64, the asymptotic series above."""
    safe = np.maximum(m, 64.0)
    series = np.log(safe) + np.euler_gamma + 1 / (2 * safe) + _harmonic_tail(safe)
    return np.where(m < 64, _HARMONIC_TABLE[np.minimum(m, 63).astype(np.int64)], series)


def aurc(tally: np.ndarray) -> np.ndarray:
    """AURC: the mean over k = 1..N of the risk (errors among the k most confident voxels) / k
    (Geifman et al. 2018), expected under random order inside each bin of (R, K, 2) [wrong, right].

    Accepting j of a bin's n voxels (e errors) after A voxels with F errors has expected risk
    (F + j e / n) / (A + j); the bin's j = 1..n sum to e + (F - A e / n) (H(A + n) - H(A)).
    Empty bins add nothing and are skipped.
    """
    errors = np.ascontiguousarray(tally[..., ::-1, 0])  # most confident first
    counts = errors + tally[..., ::-1, 1]
    before = np.cumsum(counts, -1) - counts
    errors_before = np.cumsum(errors, -1) - errors
    filled = counts > 0
    e, n = errors[filled], counts[filled]
    strip = np.zeros(counts.shape)
    strip[filled] = e + (errors_before[filled] - before[filled] * (e / n)) * harmonic_difference(before[filled], n)
    return ratio(strip.sum(-1), counts.sum(-1))


def oracle_tally(tally: np.ndarray) -> np.ndarray:
    """(R, K, 2) -> (R, 2, 2): every error below every right voxel (the oracle ranking of the same voxels)."""
    errors, right = tally[..., 0].sum(-1), tally[..., 1].sum(-1)
    zeros = np.zeros_like(errors)
    return np.stack((np.stack((errors, zeros), -1), np.stack((zeros, right), -1)), -2)


def eaurc(tally: np.ndarray, model_aurc: np.ndarray | None = None) -> np.ndarray:
    """E-AURC = AURC - AURC of the oracle ranking, E / N - (1 - E / N) (H(N) - H(N - E)) (N voxels,
    E errors), which tends to Geifman's r + (1 - r) ln(1 - r) for large N. ``model_aurc``: the
    AURC of ``tally`` when already computed."""
    return (aurc(tally) if model_aurc is None else model_aurc) - aurc(oracle_tally(tally))


# ----------------------------------------------------------------------------- adaptive ECE
def _fine_position(confidence: np.ndarray) -> np.ndarray:
    """g(c) of ``binning.confidence_fine_index`` in float64 (numpy: this module does not import torch)."""
    with np.errstate(divide="ignore"):
        octaves = np.minimum(-np.log2(1.0 - confidence), FINE_BIN_OCTAVES)
    return confidence / 2 + octaves / (2 * FINE_BIN_OCTAVES)


@lru_cache(maxsize=8)
def fine_bin_centres(num_bins: int) -> np.ndarray:
    """(num_bins,) float64 middle of each fine bin's confidence interval [g^-1(k / K), g^-1((k + 1) / K)),
    the mean confidence of a bin whose voxels spread evenly in c (adaptive ECE). g is increasing, so
    its inverse at the edges is found by bisection to float64 precision. Read-only."""
    edges = np.arange(num_bins + 1, dtype=np.float64) / num_bins
    lo, hi = np.zeros_like(edges), np.ones_like(edges)
    for _ in range(64):
        middle = (lo + hi) / 2
        below = _fine_position(middle) < edges
        lo, hi = np.where(below, middle, lo), np.where(below, hi, middle)
    confidence = (lo + hi) / 2
    centres = (confidence[:-1] + confidence[1:]) / 2
    centres.setflags(write=False)
    return centres


def ece_adaptive(tally: np.ndarray, centres: np.ndarray, bins: int) -> np.ndarray:
    """Adaptive (equal-mass) ECE from the fine confidence histogram.

    (R, K, 2) [wrong, right] by increasing confidence and (K,) mean confidence of each fine bin
    (``fine_bin_centres``: the middle of its confidence interval). Each fine bin goes whole to
    the equal-mass bin holding its middle voxel, j = floor(bins (before + n_b / 2) / N); ECE =
    sum_j |right_j - sum_b n_b centre_b| / N. The centres are within half a bin width (2e-4 / 2 at
    10^4 bins, less near c = 1) of each voxel's confidence.
    """
    counts = tally[..., 0] + tally[..., 1]
    total = counts.sum(-1)
    before = np.cumsum(counts, -1) - counts
    target = (bins * (2 * before + counts)) // np.maximum(2 * total, 1)[:, None]
    target = np.minimum(target, bins - 1) + bins * np.arange(tally.shape[0])[:, None]
    size = bins * tally.shape[0]
    right = np.bincount(target.ravel(), weights=tally[..., 1].ravel().astype(np.float64), minlength=size)
    confidence = np.bincount(target.ravel(), weights=(counts * centres).ravel(), minlength=size)
    gap = np.abs(right - confidence).reshape(tally.shape[0], bins)
    return ratio(gap.sum(-1), total)


# ---------------------------------------------------------------------------- class-wise ECE
def ece_classwise(tally: np.ndarray, sums: np.ndarray) -> np.ndarray:
    """Class-wise ECE (Kull et al. 2019), the mean over the classes present in the ground truth of
    sum_m |labelled_cm - sum p_cm| / N, from (R, C, M, 2) [class, bin, (label != c, label == c)] counts
    and (R, C, M) sums of round(p_c 2^23) (``reliocc.metrics.classwise``)."""
    labelled = tally[..., 1]
    gap = np.abs(labelled.astype(np.float64) - sums / float(1 << CLASSWISE_BITS)).sum(-1)  # (R, C)
    total = tally[:, 0].sum((-2, -1))  # every voxel once per class
    present = labelled.sum(-1) > 0
    per_class = gap / np.maximum(total, 1)[:, None].astype(np.float64)
    return np.where(total > 0, ratio((per_class * present).sum(-1), present.sum(-1)), np.nan)


# -------------------------------------------------------------------------------- the sum-states
class SumStates:
    """The tallies of R rows, fetched lazily by name and cached, with their reported views.

    Args:
        fetch: tally name (a ``statistics.Tallies`` field) -> (R, ...) int64 array.
    """

    def __init__(self, fetch: Callable[[str], np.ndarray]) -> None:
        self._fetch = fetch
        self._cache: dict[tuple, np.ndarray] = {}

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

    def memo(self, key: tuple, compute: Callable[[], object]) -> object:
        """``compute()`` once per key (a value several formulas share, e.g. the AURC for E-AURC)."""
        if ("memo", key) not in self._cache:
            self._cache[("memo", key)] = compute()
        return self._cache[("memo", key)]

    def groups(self, name: str, view: str) -> np.ndarray:
        """The ``sem`` (both) or ``sem_occupied`` (second) view of an (R, 2, ...) tally over the ground-truth
        groups (empty, occupied), contiguous."""
        if (name, "groups:" + view) not in self._cache:
            tally = self.raw(name)
            if view == "sem":
                value = tally[:, 0] + tally[:, 1]
            elif view == "sem_occupied":
                value = np.ascontiguousarray(tally[:, 1])
            else:
                raise ConfigError(f"{name} has no {view!r} view; expected sem or sem_occupied")
            self._cache[(name, "groups:" + view)] = value
        return self._cache[(name, "groups:" + view)]

    def voxels(self, view: str) -> np.ndarray:
        """(R,) valid voxels of a view."""
        return self.view("ece_tally", view).sum((1, 2, 3))

    def ece_inputs(self, view: str, slot: int | None = None) -> tuple[np.ndarray, np.ndarray]:
        """(R, M, 2) ECE counts and (R, M) confidence sums of a view, over every range slot or one."""
        tally, words = self.view("ece_tally", view), self.view("ece_confidence", view)
        if slot is None:
            return tally.sum(1), confidence_sums(words.sum(1))
        return np.ascontiguousarray(tally[:, slot]), confidence_sums(words[:, slot])


def ranking_tally(spec: MetricSpec) -> str:
    """The histogram a ranking metric reads: ranked by confidence or by the learned uncertainty."""
    return "prr_sigma_tally" if spec.ranking == "sigma" else "prr_tally"


Formula = Callable[[SumStates, MetricSpec], np.ndarray]


def _ranked(s: SumStates, spec: MetricSpec) -> np.ndarray:
    return s.view(ranking_tally(spec), spec.tally_view)


def _rejection(s: SumStates, spec: MetricSpec) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    return s.memo(("rejection", spec.ranking, spec.tally_view), lambda: rejection_sums(_ranked(s, spec)))


def _aurc(s: SumStates, spec: MetricSpec) -> np.ndarray:
    return s.memo(("aurc", spec.ranking, spec.tally_view), lambda: aurc(_ranked(s, spec)))


def _range_slot(spec: MetricSpec) -> int:
    return RANGE_NAMES.index(spec.formula.rsplit(":", 1)[1])


FORMULAS: dict[str, Formula] = {
    "iou": lambda s, spec: iou(s.raw("confusion")),
    "precision": lambda s, spec: precision(s.raw("confusion")),
    "recall": lambda s, spec: recall(s.raw("confusion")),
    "miou": lambda s, spec: miou(s.raw("confusion")),
    "miou_present": lambda s, spec: miou_present(s.raw("confusion")),
    "ece": lambda s, spec: ece(*s.ece_inputs(spec.tally_view)),
    "prr": lambda s, spec: prr(_ranked(s, spec), _rejection(s, spec)),
    "prr_relis": lambda s, spec: prr_relis(_ranked(s, spec), _rejection(s, spec)),
    "nll": lambda s, spec: mean_score(s.view("nll_sum", spec.tally_view), s.voxels(spec.tally_view)),
    "brier": lambda s, spec: mean_score(s.view("brier_sum", spec.tally_view), s.voxels(spec.tally_view)),
    "ece_adaptive": lambda s, spec: ece_adaptive(s.view("prr_tally", spec.tally_view),
                                                 fine_bin_centres(s.raw("prr_tally").shape[-2]), s.raw("ece_tally").shape[-2]),
    "ece_classwise": lambda s, spec: ece_classwise(s.groups("classwise_tally", spec.tally_view),
                                                   s.groups("classwise_confidence", spec.tally_view)),
    "auroc": lambda s, spec: auroc(_ranked(s, spec)),
    "fpr95": lambda s, spec: fpr_at_tpr(_ranked(s, spec), 0.95),
    "aurc": lambda s, spec: _aurc(s, spec),
    "eaurc": lambda s, spec: eaurc(_ranked(s, spec), _aurc(s, spec)),
    **{f"ece_by_range:{name}": (lambda s, spec: ece(*s.ece_inputs(spec.tally_view, _range_slot(spec))))
       for name in RANGE_NAMES},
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


def _failure_reason(tally: np.ndarray) -> str:
    total, total_errors = int(tally.sum()), int(tally[..., 0].sum())
    if total == 0:
        return "no valid voxels"
    if total_errors == 0:
        return "no errors: there is no failure to detect"
    return "every voxel is wrong: there is no correct voxel to tell failures from"


def _range_reason(states: SumStates, spec: MetricSpec) -> str:
    tally = states.view("ece_tally", spec.tally_view)[0]
    unranged, total = int(tally[RANGE_SLOTS - 1].sum()), int(tally.sum())
    if total == 0:
        return "no valid voxels"
    if unranged:
        return (f"no voxel range was given for {unranged} of {total} valid voxels "
                "(OccupancyMetrics.update(..., voxel_range=...))")
    lo, hi = spec.formula.rsplit(":", 1)[1].split("_")
    return f"no valid voxel at {lo}-{hi} m" if hi != "inf" else f"no valid voxel beyond {lo} m"


def why_undefined(states: SumStates, spec: MetricSpec) -> str:
    """Why ``spec`` is NaN on the single row of ``states`` (one line for ``undefined``)."""
    if spec.formula in ("iou", "precision", "recall", "miou", "miou_present"):
        return _confusion_reason(spec, states.raw("confusion")[0])
    if spec.formula in ("prr", "prr_relis"):
        return rejection_reason(_ranked(states, spec)[0])
    if spec.formula in ("auroc", "fpr95"):
        return _failure_reason(_ranked(states, spec)[0])
    if spec.formula.startswith("ece_by_range:"):
        return _range_reason(states, spec)
    if spec.formula == "ece":
        return "no valid voxels"
    if spec.formula == "ece_classwise" and int(states.voxels(spec.tally_view)[0]):
        return "no class occurs in the ground truth of this view"
    return "no valid voxels" if spec.voxels == "all" else "no valid ground-truth-occupied voxels"
