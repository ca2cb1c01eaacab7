"""Two-stage bootstrap intervals of every metric from per-scan tallies (pure numpy; see ``docs/statistics.md``).

Every metric is a function of integer tallies that add exactly, so a bootstrap replicate is a count
vector over the scans: its tallies are the count-weighted sum of the per-scan tallies, and its metric
is computed from them by ``formulas.evaluate``, the function ``results.summarise`` applies to one row
(so the two agree bit for bit). No inference is re-run. Resampling draws whole streets (sequences) with
replacement, then scans with replacement within each drawn street, from the named stream
``numpy_rng(seed, "bootstrap", *stream)``. Intervals are percentile intervals; paired differences and
ratios apply the same count rows to two sets of states of the same scans.

Shapes: S scans, C classes, M ECE bins, K PRR bins, R replicates, 3 views (``definitions.VIEWS``).
Every metric of ``specs.METRIC_SPECS`` is resampled (IoU, mIoU, ECE, PRR, NLL, Brier, adaptive and
class-wise ECE, AUROC, FPR95, AURC, E-AURC, ECE by range).
"""

from __future__ import annotations

import math
from collections.abc import Collection, Sequence
from dataclasses import dataclass

import numpy as np

from reliocc.errors import ConfigError
from reliocc.metrics import formulas
from reliocc.metrics.scan_states import ScanStates, check_counts
from reliocc.metrics.specs import METRIC_SPECS, SPECS
from reliocc.seeds import numpy_rng

METRICS = tuple(spec.key for spec in METRIC_SPECS if spec.needs is None)
"""Metric names of every set of states (``specs.METRIC_SPECS`` order)."""
SIGMA_METRICS = tuple(spec.key for spec in METRIC_SPECS if spec.needs == "uncertainty")
"""Computed only when every scan was given an uncertainty (as ``summarise`` reports them)."""
RANGE_METRICS = tuple(spec.key for spec in METRIC_SPECS if spec.needs == "range")
"""Computed only when every voxel was given its range (``ScanStates.has_range``)."""

LEVEL = 0.95
CHUNK_REPLICATES = 128
"""Replicates evaluated at once: about 13 MB of tallies per chunk with C = 20, M = 15, K = 1000."""


def is_higher_better(metric: str) -> bool:
    """Direction of a metric name of ``METRICS`` / ``SIGMA_METRICS`` (``specs.METRIC_SPECS``)."""
    if metric not in METRICS + SIGMA_METRICS + RANGE_METRICS:
        raise ConfigError(f"unknown metric {metric!r}; expected one of {', '.join(METRICS + SIGMA_METRICS + RANGE_METRICS)}")
    return SPECS[metric].higher_is_better


# -------------------------------------------------------------------------------- resampling
def bootstrap_counts(
    scans: Sequence[str],
    streets: Sequence[str],
    replicates: int,
    seed: int,
    *,
    stream: Sequence[str | int] = (),
) -> np.ndarray:
    """(R, S) int64 two-stage bootstrap counts: per replicate, draw the L streets with replacement, then
    for each draw as many scans as the street holds, with replacement within it.

    Streets and scans are put in sorted (street, scan) order before drawing, so the counts of a scan
    depend on the set of (scan, street) pairs, ``seed`` and ``stream``, not on the input order; columns
    follow the input order. A street drawn m times receives Multinomial(m n_l, uniform) scan counts
    (the sum of m independent within-street resamples). Rows sum to S only on average (exactly when
    all streets hold as many scans). Generator: ``numpy_rng(seed, "bootstrap", *stream)``.
    """
    scans, streets = list(scans), list(streets)
    stream = (stream,) if isinstance(stream, (str, int)) else tuple(stream)
    if isinstance(replicates, bool) or not isinstance(replicates, (int, np.integer)) or replicates < 1:
        raise ConfigError(f"replicates must be a positive integer; got {replicates!r}")
    if not scans or len(scans) != len(streets) or len(set(scans)) != len(scans):
        raise ConfigError(f"expected as many unique scan ids as streets, at least one; got {len(scans)} scans "
                          f"({len(set(scans))} unique) and {len(streets)} streets")
    order = sorted(range(len(scans)), key=lambda i: (streets[i], scans[i]))
    names = sorted(set(streets))
    groups = [[i for i in order if streets[i] == name] for name in names]
    rng = numpy_rng(seed, "bootstrap", *stream)
    count = int(replicates)
    drawn = rng.integers(0, len(names), size=(count, len(names)))
    offsets = np.arange(count)[:, None] * len(names)
    times = np.bincount((drawn + offsets).ravel(), minlength=count * len(names)).reshape(count, len(names))
    counts = np.zeros((count, len(scans)), dtype=np.int64)
    for street, members in enumerate(groups):
        size = len(members)
        counts[:, members] = rng.multinomial(times[:, street] * size, np.full(size, 1.0 / size))
    return counts


def _weighted(counts: np.ndarray, values: np.ndarray) -> np.ndarray:
    """Exact (R, ...) int64 sums counts @ values over the scan axis of (S, ...) int64 values.

    float64 products are exact while every partial sum stays below 2^53, so values are split into
    limbs of B bits with 2^B * max row sum <= 2^53 and each limb goes through BLAS.
    """
    flat = values.reshape(values.shape[0], -1)
    weights = counts.astype(np.float64)
    bits = 53 - int(counts.sum(1).max(initial=0)).bit_length()
    if bits < 8:
        raise ConfigError("counts are too large for exact sums (row sums must stay below 2^45)")
    mask = (1 << bits) - 1
    out = (weights @ (flat & mask).astype(np.float64)).astype(np.int64)
    rest, shift = flat >> bits, bits
    while rest.any():  # only the fixed-point confidence words usually need a second limb
        out += (weights @ (rest & mask).astype(np.float64)).astype(np.int64) << shift
        rest, shift = rest >> bits, shift + bits
    return out.reshape(counts.shape[0], *values.shape[1:])


def metric_names(states: ScanStates) -> tuple[str, ...]:
    """Metric names ``states`` supports: ``METRICS``, plus ``SIGMA_METRICS`` with an uncertainty and
    ``RANGE_METRICS`` with every voxel's range."""
    return METRICS + (SIGMA_METRICS if states.has_uncertainty else ()) + (RANGE_METRICS if states.has_range else ())


def _check_names(states: ScanStates, names: Collection[str] | None) -> tuple[str, ...]:
    available = metric_names(states)
    if names is None:
        return available
    if isinstance(names, str):
        names = [names]
    unknown = [n for n in names if n not in available]
    if unknown:
        raise ConfigError(f"metric {unknown[0]!r} is not available for these states; expected one of {', '.join(available)}")
    return tuple(n for n in available if n in names)


def replicate_metrics(
    states: ScanStates,
    counts: np.ndarray,
    *,
    names: Collection[str] | None = None,
    chunk: int = CHUNK_REPLICATES,
) -> dict[str, np.ndarray]:
    """Metric name -> (R,) float64 value of each replicate (row of counts (R, S)); NaN where undefined.

    Equal, bit for bit, to ``results.summarise`` on ``states.summed(counts[r])``. ``names`` restricts
    the metrics computed (default: ``metric_names(states)``); ``chunk`` bounds the memory.
    """
    counts = check_counts(states, counts)
    names = _check_names(states, names)
    specs = [SPECS[name] for name in names]
    out = {name: np.empty(counts.shape[0]) for name in names}
    step = max(1, int(chunk))
    for start in range(0, counts.shape[0], step):
        rows = counts[start:start + step]
        part = formulas.evaluate(formulas.SumStates(lambda key, rows=rows: _weighted(rows, getattr(states, key))), specs)
        for name in names:
            out[name][start:start + rows.shape[0]] = part[name]
    return out


def point_metrics(states: ScanStates, *, names: Collection[str] | None = None) -> dict[str, float]:
    """Metric name -> value on the unresampled states (every count 1)."""
    values = replicate_metrics(states, np.ones((1, states.num_scans), np.int64), names=names)
    return {name: float(v[0]) for name, v in values.items()}


# -------------------------------------------------------------------------------- intervals
@dataclass(frozen=True)
class Interval:
    """A percentile bootstrap interval.

    ``low``/``high`` are the (1 - level)/2 and (1 + level)/2 percentiles (numpy's linear rule) of the
    replicates, NaN when any replicate is undefined (``undefined`` counts them); ``point`` is the
    statistic on the unresampled states.
    """

    point: float
    low: float
    high: float
    level: float = LEVEL
    replicates: int = 0
    undefined: int = 0

    def excludes(self, value: float) -> bool:
        """True when the interval is defined and ``value`` lies strictly outside it."""
        return bool(value < self.low or value > self.high)


def percentile_interval(point: float, values: np.ndarray, level: float = LEVEL) -> Interval:
    """The percentile interval of (R,) replicate ``values`` (NaN bounds if any value is NaN or inf)."""
    if not isinstance(level, (int, float)) or not 0.0 < level < 1.0:
        raise ConfigError(f"level must lie strictly between 0 and 1; got {level!r}")
    values = np.asarray(values, dtype=np.float64).ravel()
    if not values.size:
        raise ConfigError("an interval needs at least one replicate")
    bad = int((~np.isfinite(values)).sum())
    if bad:
        low = high = math.nan
    else:
        low, high = (float(x) for x in np.percentile(values, [50.0 * (1.0 - level), 50.0 * (1.0 + level)]))
    return Interval(float(point), low, high, float(level), int(values.size), bad)


def intervals(
    states: ScanStates, counts: np.ndarray, *, names: Collection[str] | None = None, level: float = LEVEL
) -> dict[str, Interval]:
    """Metric name -> percentile interval of ``replicate_metrics(states, counts)``."""
    values = replicate_metrics(states, counts, names=names)
    points = point_metrics(states, names=list(values))
    return {name: percentile_interval(points[name], values[name], level) for name in values}


def _paired(candidate: ScanStates, reference: ScanStates, metric: str) -> ScanStates:
    """``reference`` reordered to the scans of ``candidate``, after checking they are the same scans."""
    if set(candidate.scans) != set(reference.scans):
        only = sorted(set(candidate.scans) ^ set(reference.scans))
        raise ConfigError(f"paired comparison needs the same scan ids in both states; {len(only)} differ, e.g. {only[0]!r}")
    position = {scan: i for i, scan in enumerate(reference.scans)}
    aligned = reference if reference.scans == candidate.scans else reference.take(np.array([position[s] for s in candidate.scans]))
    if aligned.streets != candidate.streets:
        raise ConfigError("paired comparison needs each scan in the same street in both states")
    for what in ("num_classes", "ece_bins", "prr_bins"):
        if getattr(candidate, what) != getattr(aligned, what):
            raise ConfigError(f"paired comparison needs equal {what}; got {getattr(candidate, what)} and {getattr(aligned, what)}")
    _check_names(candidate, [metric])
    _check_names(aligned, [metric])
    return aligned


def _paired_values(candidate: ScanStates, reference: ScanStates, counts: np.ndarray, metric: str):
    reference = _paired(candidate, reference, metric)
    a = replicate_metrics(candidate, counts, names=[metric])[metric]
    b = replicate_metrics(reference, counts, names=[metric])[metric]
    pa, pb = point_metrics(candidate, names=[metric])[metric], point_metrics(reference, names=[metric])[metric]
    return a, b, pa, pb


def paired_difference(
    candidate: ScanStates, reference: ScanStates, counts: np.ndarray, metric: str, *, level: float = LEVEL
) -> Interval:
    """Interval of candidate - reference, both resampled with the same count rows (columns in the
    candidate's scan order; the reference is aligned by scan id). Identical states give exactly [0, 0]."""
    a, b, pa, pb = _paired_values(candidate, reference, counts, metric)
    return percentile_interval(pa - pb, a - b, level)


def paired_ratio(
    candidate: ScanStates, reference: ScanStates, counts: np.ndarray, metric: str, *, level: float = LEVEL
) -> Interval:
    """Interval of candidate / reference with the same count rows, e.g. the resilience rate corrupted /
    clean of one model; a replicate with reference 0 is undefined (NaN)."""
    a, b, pa, pb = _paired_values(candidate, reference, counts, metric)
    with np.errstate(divide="ignore", invalid="ignore"):
        ratio = np.where(b != 0, a / b, np.nan)
    return percentile_interval(pa / pb if pb != 0 else math.nan, ratio, level)


def verdict(interval: Interval, higher_is_better: bool, *, null: float = 0.0) -> str:
    """"better" / "worse" where the paired interval excludes ``null`` (0 for differences, 1 for
    ratios) on the good / bad side, else "not resolved" (also when the interval is NaN)."""
    if interval.low > null:
        return "better" if higher_is_better else "worse"
    if interval.high < null:
        return "worse" if higher_is_better else "better"
    return "not resolved"
