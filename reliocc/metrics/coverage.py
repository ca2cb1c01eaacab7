"""Coverage of the interval methods by simulation, at a given val design (pure numpy; ``docs/statistics.md``).

A design is G streets of n scans, k training seeds and the intra-street correlation (ICC) of a scan's
quality. Each simulated val split draws, on the logit scale of a scan's quality,

    eta[s, i, j] = mu + a_i + e_ij + b_s + f_sij,   a_i ~ N(0, ICC sd^2),  e_ij ~ N(0, (1 - ICC) sd^2 (1 - w)),
                                                    f_sij ~ N(0, (1 - ICC) sd^2 w),  b_s ~ N(0, sd_seed^2)

(street a, scan e shared by every seed, seed b, and the part f of a scan's error that differs between
seeds, w = ``SEED_SCAN_SHARE``), and one statistic of the scans:

- ``mean``: the mean of eta over the scans (the review's y_ij = a_i + e_ij when k = 1);
- ``ratio``: a pooled ratio as every metric here is one (IoU = sum TP / sum (TP + FP + FN)):
  sum_ij N_ij p_ij / sum_ij N_ij with p = expit(eta) and voxel counts N_ij ~ U(0.5, 1.5);
- ``difference``: the paired difference of two such ratios (models A and B on the same scans, their
  street and scan effects correlated ``PAIR_CORRELATION``, their seeds independent), as the verdicts use.

With several seeds the statistic is the mean over seeds. Its target is the population value: 0 for
``mean``, E expit(mu + Z) (Z of the total variance, Gauss-Hermite quadrature) for a ratio. A method's
interval covers when it contains the target; coverage is the share of simulated splits it covers.

Methods: ``jackknife-t`` (``bootstrap.cluster_t_bounds``, what the report uses: the street jackknife, with
several seeds Banerjee's combination sqrt(t_{G-1}^2 V_street + t_{k-1}^2 V_seed)), ``satterthwaite`` (the
same variances, one t quantile with Welch-Satterthwaite df: the usual alternative, shown for comparison)
and ``percentile`` (the two-stage percentile bootstrap, ``bootstrap.bootstrap_counts``, on the seed mean:
the previous design, which ignores seed variation). Every draw comes from ``numpy_rng(seed, "coverage", ...)``.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from reliocc.errors import ConfigError
from reliocc.metrics.bootstrap import LEVEL, bootstrap_counts, cluster_t_bounds, jackknife_variance, street_groups
from reliocc.metrics.student_t import t_quantile
from reliocc.seeds import numpy_rng

STATISTICS = ("mean", "ratio", "difference")
METHODS = ("jackknife-t", "satterthwaite", "percentile")
CHOSEN = "jackknife-t"
LOGIT_MEAN = 0.7
"""mu: a scan quality around expit(0.7) = 0.67, the baseline's clean IoU."""
LOGIT_SD = 0.5
"""sd of a scan's logit quality (street + scan)."""
SEED_SCAN_SHARE = 0.2
"""Share w of the scan-level variance that differs between training seeds."""
PAIR_CORRELATION = 0.8
"""Correlation of the street and scan effects of the two models of a difference."""
EFFECT = 0.1
"""Logit difference between the two models of a difference."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Design:
    """One simulated design: ``streets`` G, ``scans`` n per street, ``seeds`` k, ``icc`` of a scan's quality,
    ``seed_sd``: sd of the seed effect in units of the street-sampling standard error of a one-seed mean
    (the review measured seed sd about the interval half-width, i.e. ~2), and the ``statistic``."""

    streets: int
    scans: int
    seeds: int = 1
    icc: float = 0.7
    seed_sd: float = 2.0
    statistic: str = "ratio"

    def __post_init__(self) -> None:
        if self.streets < 2 or self.scans < 1 or self.seeds < 1:
            raise ConfigError(f"a design needs >= 2 streets, >= 1 scan and >= 1 seed; got {self.streets}, {self.scans}, "
                              f"{self.seeds}")
        if not 0.0 <= self.icc < 1.0 or self.seed_sd < 0:
            raise ConfigError(f"icc must lie in [0, 1) and seed_sd >= 0; got {self.icc}, {self.seed_sd}")
        if self.statistic not in STATISTICS:
            raise ConfigError(f"unknown statistic {self.statistic!r}; expected one of {', '.join(STATISTICS)}")

    @property
    def street_se(self) -> float:
        """Street-sampling standard error of the one-seed mean of eta."""
        var = LOGIT_SD**2 * (self.icc + (1.0 - self.icc) / self.scans)
        return math.sqrt(var / self.streets)

    @property
    def seed_sd_logit(self) -> float:
        return self.seed_sd * self.street_se if self.seeds > 1 else 0.0


@dataclass(frozen=True, slots=True, kw_only=True)
class Coverage:
    """Share of simulated splits whose interval covers the target, and the mean interval width."""

    method: str
    coverage: float
    width: float
    simulations: int


def _expit(x: np.ndarray) -> np.ndarray:
    return 0.5 * (1.0 + np.tanh(0.5 * x))


def population_ratio(mu: float, sd: float) -> float:
    """E expit(mu + sd Z), Z ~ N(0, 1), by 80-point Gauss-Hermite quadrature."""
    nodes, weights = np.polynomial.hermite_e.hermegauss(80)
    return float((weights * _expit(mu + sd * nodes)).sum() / weights.sum())


def _logits(rng: np.random.Generator, design: Design, sims: int, shift: float, shared: tuple | None):
    """(sims, k, G*n) logits of one model and its (street, scan) draws; ``shared``: the other model's draws,
    to which these are correlated PAIR_CORRELATION."""
    g, n, k = design.streets, design.scans, design.seeds
    street_sd = LOGIT_SD * math.sqrt(design.icc)
    scan_sd = LOGIT_SD * math.sqrt((1.0 - design.icc) * (1.0 - SEED_SCAN_SHARE))
    own_sd = LOGIT_SD * math.sqrt((1.0 - design.icc) * SEED_SCAN_SHARE)
    street = rng.standard_normal((sims, g))
    scan = rng.standard_normal((sims, g, n))
    if shared is not None:
        r = PAIR_CORRELATION
        street = r * shared[0] + math.sqrt(1 - r * r) * street
        scan = r * shared[1] + math.sqrt(1 - r * r) * scan
    seed = rng.standard_normal((sims, k, 1)) * design.seed_sd_logit
    own = rng.standard_normal((sims, k, g * n)) * own_sd
    base = (street_sd * street[:, :, None] + scan_sd * scan).reshape(sims, 1, g * n)
    return LOGIT_MEAN + shift + base + seed + own, (street, scan)


def _target(design: Design, shift: float) -> float:
    total = math.sqrt(LOGIT_SD**2 + design.seed_sd_logit**2)
    return population_ratio(LOGIT_MEAN + shift, total)


def _sums(rng: np.random.Generator, design: Design, sims: int) -> tuple[list[tuple[np.ndarray, np.ndarray]], float]:
    """Per model of the statistic: (numerator, denominator) per (sim, seed, scan), and the target value."""
    g, n = design.streets, design.scans
    if design.statistic == "mean":
        eta, _ = _logits(rng, design, sims, 0.0, None)
        return [(eta - LOGIT_MEAN, np.ones_like(eta))], 0.0
    voxels = rng.uniform(0.5, 1.5, (sims, 1, g * n))
    eta, draws = _logits(rng, design, sims, EFFECT if design.statistic == "difference" else 0.0, None)
    parts = [(voxels * _expit(eta), np.broadcast_to(voxels, eta.shape))]
    target = _target(design, EFFECT if design.statistic == "difference" else 0.0)
    if design.statistic == "difference":
        other, _ = _logits(rng, design, sims, 0.0, draws)
        parts.append((voxels * _expit(other), np.broadcast_to(voxels, other.shape)))
        target -= _target(design, 0.0)
    return parts, target


def _statistic(parts: list[tuple[np.ndarray, np.ndarray]], weights: np.ndarray) -> np.ndarray:
    """(sims, k, rows) statistic of each seed under each row of (rows, scans) weights."""
    values = []
    for numerator, denominator in parts:
        values.append((numerator @ weights.T) / (denominator @ weights.T))
    return values[0] - values[1] if len(values) == 2 else values[0]


def satterthwaite_bounds(point: np.ndarray, leave_one_out: np.ndarray, seed_values: np.ndarray | None,
                         level: float = LEVEL) -> tuple[np.ndarray, np.ndarray]:
    """point ± t_df sqrt(V_street + V_seed), df = Welch-Satterthwaite's (rounded down): the comparison method."""
    street = jackknife_variance(leave_one_out)
    g = leave_one_out.shape[-1]
    if seed_values is None:
        half = t_quantile(level, g - 1) * np.sqrt(street)
    else:
        k = seed_values.shape[-1]
        seed = seed_values.var(-1, ddof=1) / k
        with np.errstate(divide="ignore", invalid="ignore"):
            df = (street + seed) ** 2 / (street**2 / (g - 1) + seed**2 / (k - 1))
        df = np.maximum(np.floor(np.where(np.isfinite(df), df, g - 1)), 1).astype(np.int64)
        quantile = np.array([t_quantile(level, int(d)) for d in range(1, int(df.max()) + 1)])[df - 1]
        half = quantile * np.sqrt(street + seed)
    return point - half, point + half


def simulate_coverage(
    design: Design, *, simulations: int = 2000, seed: int = 0, methods: Sequence[str] = METHODS,
    replicates: int = 400, level: float = LEVEL, chunk: int = 500,
) -> dict[str, Coverage]:
    """Coverage of each method of ``methods`` at ``design`` over ``simulations`` simulated val splits.

    ``replicates``: bootstrap rows of the percentile method (one count matrix reused by every split: each split's
    data are independent, so its coverage is still that of a fresh bootstrap, up to Monte Carlo error).
    """
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise ConfigError(f"unknown method {unknown[0]!r}; expected one of {', '.join(METHODS)}")
    rng = numpy_rng(seed, "coverage", design.statistic, design.streets, design.scans, design.seeds,
                    int(round(1000 * design.icc)), int(round(1000 * design.seed_sd)))
    g, n = design.streets, design.scans
    scans = [f"{i:03d}/{j:06d}" for i in range(g) for j in range(n)]
    streets = [s.split("/")[0] for s in scans]
    _, index = street_groups(scans, streets)
    jackknife = (index[None, :] != np.arange(g)[:, None]).astype(np.float64)
    rows = np.vstack([jackknife, np.ones((1, g * n))])
    counts = bootstrap_counts(scans, streets, replicates, seed, stream=("coverage",)).astype(np.float64)
    hits = {m: 0 for m in methods}
    widths = {m: 0.0 for m in methods}
    done = 0
    while done < simulations:
        size = min(chunk, simulations - done)
        parts, target = _sums(rng, design, size)
        values = _statistic(parts, rows)  # (sims, k, G + 1)
        point = values[:, :, -1].mean(1)
        for method in methods:
            seeds = values[:, :, -1] if design.seeds > 1 else None
            if method == "jackknife-t":
                low, high, _, _ = cluster_t_bounds(point, values[:, :, :-1].mean(1), seeds, level=level)
            elif method == "satterthwaite":
                low, high = satterthwaite_bounds(point, values[:, :, :-1].mean(1), seeds, level)
            else:
                boot = _statistic(parts, counts).mean(1)  # (sims, R) seed mean under each bootstrap row
                low, high = np.percentile(boot, [50 * (1 - level), 50 * (1 + level)], axis=1)
            hits[method] += int(((low <= target) & (target <= high)).sum())
            widths[method] += float((high - low).sum())
        done += size
    return {m: Coverage(method=m, coverage=hits[m] / simulations, width=widths[m] / simulations,
                        simulations=simulations) for m in methods}


def one_way_icc(values: np.ndarray, groups: Sequence[str]) -> float:
    """The one-way ANOVA intra-class correlation (MSB - MSW) / (MSB + (n0 - 1) MSW) of per-scan ``values`` in
    street ``groups`` (n0 the adjusted mean group size); NaN with fewer than two groups or one scan each,
    clipped to [0, 1)."""
    values = np.asarray(values, dtype=np.float64)
    names = sorted(set(groups))
    members = [values[[i for i, g in enumerate(groups) if g == name]] for name in names]
    sizes = np.array([len(m) for m in members], dtype=np.float64)
    total, count = float(sizes.sum()), len(members)
    if count < 2 or total <= count or not np.isfinite(values).all():
        return math.nan
    grand = values.mean()
    msb = float(sum(len(m) * (m.mean() - grand) ** 2 for m in members)) / (count - 1)
    msw = float(sum(((m - m.mean()) ** 2).sum() for m in members)) / (total - count)
    n0 = (total - float((sizes**2).sum()) / total) / (count - 1)
    denominator = msb + (n0 - 1.0) * msw
    if denominator <= 0:
        return math.nan
    return float(min(max((msb - msw) / denominator, 0.0), 0.999))
