"""Resampling intervals of every metric from per-scan tallies (pure numpy; see ``docs/statistics.md``).

Every metric is a function of integer tallies that add exactly, so a resample is a count vector over
the scans: its tallies are the count-weighted sum of the per-scan tallies, and its metric is computed
from them by ``formulas.evaluate``, the function ``results.summarise`` applies to one row (so the two
agree bit for bit). No inference is re-run.

Two designs, both on whole streets (sequences), the independent units of the val split:

- **the street jackknife with a t interval** (what the report uses; its coverage is checked by
  simulation in ``reliocc.metrics.coverage``): leave each street out in turn, estimate the variance of
  the statistic from the G leave-one-street-out values, add the variance of the mean over training
  seeds when there are several, and take point ± t_{df} se with Satterthwaite's df (G - 1 with one
  seed). Deterministic: no random draw at all.
- the two-stage percentile bootstrap (streets with replacement, then scans within them, from the named
  stream ``numpy_rng(seed, "bootstrap", *stream)``): kept for comparison; with 6 streets its 95 %
  interval covers about 88 % (``benchmarks/bench_coverage.py``).

Paired differences and ratios apply the same rows (left-out street or count vector) to two sets of
states of the same scans.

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
from reliocc.metrics.student_t import t_quantile, two_sided_p
from reliocc.seeds import numpy_rng

METRICS = tuple(spec.key for spec in METRIC_SPECS if spec.needs is None)
"""Metric names of every set of states (``specs.METRIC_SPECS`` order)."""
SIGMA_METRICS = tuple(spec.key for spec in METRIC_SPECS if spec.needs == "uncertainty")
"""Computed only when every scan was given an uncertainty (as ``summarise`` reports them)."""
RANGE_METRICS = tuple(spec.key for spec in METRIC_SPECS if spec.needs == "range")
"""Computed only when every voxel was given its range (``ScanStates.has_range``)."""

LEVEL = 0.95
JACKKNIFE_T = "jackknife-t"
PERCENTILE = "percentile"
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
    """A confidence interval of one statistic.

    ``method`` "percentile": ``low``/``high`` are the (1 - level)/2 and (1 + level)/2 percentiles
    (numpy's linear rule) of the bootstrap replicates. ``method`` "jackknife-t": point ± half with
    half^2 = t_{G-1}^2 V_street + t_{k-1}^2 V_seed (``cluster_t_interval``; the variances and their df
    kept). NaN bounds when any replicate (or left-out value) is undefined (``undefined`` counts them);
    ``point`` is the statistic on the unresampled states.
    """

    point: float
    low: float
    high: float
    level: float = LEVEL
    replicates: int = 0
    undefined: int = 0
    street_var: float = math.nan
    seed_var: float = 0.0
    street_df: int = 0
    seed_df: int = 0
    method: str = "percentile"

    def excludes(self, value: float) -> bool:
        """True when the interval is defined and ``value`` lies strictly outside it."""
        return bool(value < self.low or value > self.high)

    @property
    def se(self) -> float:
        """Standard error sqrt(V_street + V_seed) of a jackknife-t interval (NaN for a percentile one)."""
        return math.sqrt(self.street_var + self.seed_var) if self.method == JACKKNIFE_T else math.nan

    def p_value(self, null: float = 0.0) -> float:
        """Two-sided p-value of ``point = null`` matching the interval: the smallest 1 - level at which the
        interval reaches ``null`` (so p < 1 - level exactly where it excludes ``null``); NaN for a percentile
        interval or an undefined one. Nothing varying (se 0) gives 1 at ``null`` and 0 elsewhere."""
        if self.method != JACKKNIFE_T or not (math.isfinite(self.se) and math.isfinite(self.point)):
            return math.nan
        return combined_t_p(abs(self.point - null), self.street_var, self.street_df, self.seed_var, self.seed_df)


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


# -------------------------------------------------------------------------------- the street jackknife
def street_groups(scans: Sequence[str], streets: Sequence[str]) -> tuple[tuple[str, ...], np.ndarray]:
    """(the G street names, sorted; (S,) int64 index of each scan's street among them)."""
    scans, streets = list(scans), list(streets)
    if not scans or len(scans) != len(streets) or len(set(scans)) != len(scans):
        raise ConfigError(f"expected as many unique scan ids as streets, at least one; got {len(scans)} scans "
                          f"({len(set(scans))} unique) and {len(streets)} streets")
    names = tuple(sorted(set(streets)))
    position = {name: i for i, name in enumerate(names)}
    return names, np.array([position[s] for s in streets], dtype=np.int64)


def street_jackknife_counts(scans: Sequence[str], streets: Sequence[str]) -> np.ndarray:
    """(G, S) int64 rows, one per street in sorted order: every scan counted once except that street's (0).

    ``replicate_metrics(states, rows)`` then gives each metric with one street left out; the rows depend
    only on the set of (scan, street) pairs (columns follow the input order), and draw nothing.
    """
    names, index = street_groups(scans, streets)
    return (index[None, :] != np.arange(len(names))[:, None]).astype(np.int64)


def jackknife_variance(leave_one_out: np.ndarray) -> np.ndarray:
    """(..., G) leave-one-street-out values -> (...) jackknife variance (G - 1)/G sum_g (x_g - mean)^2;
    NaN where a value is not finite or G < 2. For the mean of equal-sized streets it is s^2 / G of the
    street means (the t interval on street means)."""
    values = np.asarray(leave_one_out, dtype=np.float64)
    count = values.shape[-1]
    if count < 2:
        return np.full(values.shape[:-1], np.nan)
    with np.errstate(invalid="ignore"):
        centred = values - values.mean(-1, keepdims=True)
        out = (count - 1) / count * (centred * centred).sum(-1)
    return np.where(np.isfinite(values).all(-1), out, np.nan)


def combined_half_width(street_var, street_df: int, seed_var, seed_df: int, level: float = LEVEL):
    """sqrt(t_{street_df}^2 street_var + t_{seed_df}^2 seed_var), t the two-sided ``level`` quantiles (Banerjee's
    conservative combination of two independent variance estimates: for normal estimates the interval covers at
    least ``level`` whatever their ratio; no seed part when ``seed_df`` is 0). Arrays or floats."""
    half = t_quantile(float(level), int(street_df)) ** 2 * np.asarray(street_var, dtype=np.float64)
    if seed_df >= 1:
        half = half + t_quantile(float(level), int(seed_df)) ** 2 * np.asarray(seed_var, dtype=np.float64)
    return np.sqrt(half)


def combined_t_p(distance: float, street_var: float, street_df: int, seed_var: float = 0.0, seed_df: int = 0) -> float:
    """The p-value of a point at ``distance`` from the null under :func:`combined_half_width`: the 1 - level at which
    the half-width equals ``distance`` (found by bisection on the level, 1 when distance is 0, 0 when nothing varies
    but the point is off the null); NaN for undefined variances or street_df < 1."""
    if not (math.isfinite(distance) and math.isfinite(street_var) and math.isfinite(seed_var)) or street_df < 1:
        return math.nan
    if distance == 0.0:
        return 1.0
    if street_var + (seed_var if seed_df >= 1 else 0.0) <= 0.0:
        return 0.0
    if seed_df < 1 or seed_var <= 0.0:
        return two_sided_p(distance / math.sqrt(street_var), street_df)
    if street_var <= 0.0:
        return two_sided_p(distance / math.sqrt(seed_var), seed_df)
    def gap(p: float) -> float:  # half-width at level 1 - p minus the distance: decreasing in p
        return float(combined_half_width(street_var, street_df, seed_var, seed_df, 1.0 - p)) - distance

    # Illinois regula falsi on log p (the half-width grows as p falls), bracketed in [1e-14, 1 - 1e-12]; a point
    # beyond the 1 - 1e-14 interval gets p = 0 (level 1 - 1e-14 is the last one float64 tells apart from 1)
    low, high = math.log(1e-14), math.log(1.0 - 1e-12)
    g_low, g_high = gap(math.exp(low)), gap(math.exp(high))
    if g_low <= 0:
        return 0.0
    if g_high >= 0:
        return 1.0
    side = 0
    for _ in range(100):
        x = (low * g_high - high * g_low) / (g_high - g_low)
        g = gap(math.exp(x))
        if g > 0:
            low, g_low = x, g
            if side == 1:
                g_high /= 2
            side = 1
        else:
            high, g_high = x, g
            if side == -1:
                g_low /= 2
            side = -1
        if high - low < 1e-12 or abs(g) <= 1e-13 * distance:
            break
    return math.exp(x)


def cluster_t_bounds(
    point: np.ndarray, leave_one_out: np.ndarray, seed_values: np.ndarray | None = None, *, level: float = LEVEL
) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """Vectorised :func:`cluster_t_interval`: (low, high, street variance, seed variance) of points (...), left-out
    values (..., G) and per-seed values (..., k) or None."""
    if not isinstance(level, (int, float)) or not 0.0 < level < 1.0:
        raise ConfigError(f"level must lie strictly between 0 and 1; got {level!r}")
    point = np.asarray(point, dtype=np.float64)
    loo = np.asarray(leave_one_out, dtype=np.float64)
    streets = loo.shape[-1]
    street_var = jackknife_variance(loo)
    seed_var, seed_df = np.zeros_like(street_var), 0
    if seed_values is not None and np.shape(seed_values)[-1] >= 2:
        seeds = np.asarray(seed_values, dtype=np.float64)
        seed_df = seeds.shape[-1] - 1
        with np.errstate(invalid="ignore"):
            seed_var = np.where(np.isfinite(seeds).all(-1), seeds.var(-1, ddof=1) / seeds.shape[-1], np.nan)
    if streets < 2:
        nan = np.full(point.shape, np.nan)
        return nan, nan.copy(), nan.copy(), seed_var
    half = combined_half_width(street_var, streets - 1, seed_var, seed_df, level)
    bad = ~np.isfinite(half) | ~np.isfinite(point)
    low = np.where(bad, np.nan, point - np.where(bad, 0.0, half))
    high = np.where(bad, np.nan, point + np.where(bad, 0.0, half))
    return low, high, street_var, seed_var


def cluster_t_interval(
    point: float, leave_one_out: np.ndarray, *, seed_values: Sequence[float] | None = None, level: float = LEVEL
) -> Interval:
    """The street-jackknife t interval point ± sqrt(t_{G-1}^2 V_street + t_{k-1}^2 V_seed).

    V_street: the jackknife variance of the (G,) leave-one-street-out values of the (seed-mean) statistic;
    with k >= 2 ``seed_values`` (the statistic of each training seed on all scans) V_seed = their sample
    variance / k, combined by Banerjee's conservative rule (:func:`combined_half_width`); one seed: the
    plain t interval with G - 1 df. NaN bounds when a value is undefined or G < 2 (one street cannot
    estimate a between-street variance).
    """
    loo = np.asarray(leave_one_out, dtype=np.float64).ravel()
    if not loo.size:
        raise ConfigError("an interval needs at least one left-out value")
    seeds = None if seed_values is None else np.asarray(seed_values, dtype=np.float64).ravel()
    low, high, street_var, seed_var = cluster_t_bounds(np.float64(point), loo, seeds, level=level)
    bad = int((~np.isfinite(loo)).sum()) + (0 if seeds is None else int((~np.isfinite(seeds)).sum()))
    seed_df = seeds.size - 1 if seeds is not None and seeds.size >= 2 else 0
    return Interval(float(point), float(low), float(high), float(level), int(loo.size), bad, float(street_var),
                    float(seed_var), max(loo.size - 1, 0), seed_df, JACKKNIFE_T)


def street_jackknife(states: ScanStates, *, names: Collection[str] | None = None) -> tuple[dict[str, float], dict[str, np.ndarray]]:
    """(metric -> value on all scans, metric -> (G,) values with each street left out, sorted street order)."""
    rows = np.vstack([street_jackknife_counts(states.scans, states.streets), np.ones((1, states.num_scans), np.int64)])
    values = replicate_metrics(states, rows, names=names)
    return {k: float(v[-1]) for k, v in values.items()}, {k: v[:-1] for k, v in values.items()}


def jackknife_intervals(
    states: ScanStates, *, names: Collection[str] | None = None, level: float = LEVEL
) -> dict[str, Interval]:
    """Metric name -> street-jackknife t interval of one set of states (one seed)."""
    points, left_out = street_jackknife(states, names=names)
    return {name: cluster_t_interval(points[name], left_out[name], level=level) for name in left_out}


def jackknife_difference(
    candidate: ScanStates, reference: ScanStates, metric: str, *, level: float = LEVEL
) -> Interval:
    """Paired street-jackknife t interval of candidate - reference: the same street left out of both."""
    reference = _paired(candidate, reference, metric)
    pa, a = street_jackknife(candidate, names=[metric])
    pb, b = street_jackknife(reference, names=[metric])
    return cluster_t_interval(pa[metric] - pb[metric], a[metric] - b[metric], level=level)
