"""Training seeds: where each seed's files live, one record per (model, condition) from several seeds,
the spread over seeds and the seed-level t-interval of a mean.

Layout (``docs/report.md``, "Training seeds"): a network's or calibrator's seed k writes
``<root>/<condition>/seed<k>/<model>.<ext>`` (metrics, states, samples) and ``<root>/seed<k>/<model>.csv``
(training and fitting curves); the trivial references have no seed and stay at
``<root>/<condition>/<model>.<ext>``. A file of the flat (single-seed) layout that belongs to a seeded
model stands for the first expected seed, unless that model has seeded files there too (they win).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reliocc.seeds import parse_seed_folder

UNSEEDED = None
"""The seed key of a file without a seed (a trivial reference): the same file stands for every seed."""


def seed_of(name: str) -> int | None:
    """``seed12`` -> 12; any other folder name -> None."""
    return parse_seed_folder(name)


def condition_files(root: Path, suffix: str) -> list[tuple[str, str, int | None, Path]]:
    """(model, condition, seed or None, path) of ``<root>/<condition>/<model><suffix>`` and
    ``<root>/<condition>/seed<k>/<model><suffix>``, sorted by path."""
    found = [(p.stem, p.parent.name, None, p) for p in root.glob(f"*/*{suffix}") if p.is_file()]
    for path in root.glob(f"*/seed*/*{suffix}"):
        seed = seed_of(path.parent.name)
        if seed is not None and path.is_file():
            found.append((path.stem, path.parent.parent.name, seed, path))
    return sorted(found, key=lambda item: str(item[3]))


def log_files(root: Path, suffix: str = ".csv") -> list[tuple[str, int | None, Path]]:
    """(model, seed or None, path) of ``<root>/<model><suffix>`` and ``<root>/seed<k>/<model><suffix>``."""
    found: list[tuple[str, int | None, Path]] = [(p.stem, None, p) for p in root.glob(f"*{suffix}") if p.is_file()]
    for path in root.glob(f"seed*/*{suffix}"):
        seed = seed_of(path.parent.name)
        if seed is not None and path.is_file():
            found.append((path.stem, seed, path))
    return sorted(found, key=lambda item: str(item[2]))


def assign_seeds(found: Mapping[int | None, object], seeds: Sequence[int], unseeded: bool) -> dict:
    """Seed -> file of one (model, condition): seeded files as found; a flat file is :data:`UNSEEDED` for a
    reference (``unseeded``) and the first expected seed for any other model, unless seeded files exist."""
    seeded = {k: v for k, v in found.items() if k is not None}
    if seeded and not unseeded:
        return dict(sorted(seeded.items()))
    if None in found:
        return {None: found[None]} if unseeded else {(seeds[0] if seeds else 0): found[None]}
    return dict(sorted(seeded.items()))


def first_seed(by_seed: Mapping[int | None, object]) -> object | None:
    """The file of the lowest seed (or the unseeded one): what the maps and training curves use."""
    if not by_seed:
        return None
    return by_seed[min(by_seed, key=lambda k: -1 if k is None else k)]


# -------------------------------------------------------------------------------- spread and t-interval
@dataclass(frozen=True, slots=True, kw_only=True)
class SeedSpread:
    """One number over n training seeds: their mean, sample standard deviation, min and max (NaN when a
    seed's value is undefined; sd NaN for n = 1)."""

    values: dict[int, float]

    @property
    def count(self) -> int:
        return len(self.values)

    def _array(self) -> np.ndarray:
        return np.array([self.values[k] for k in sorted(self.values)], dtype=np.float64)

    @property
    def mean(self) -> float:
        return float(self._array().mean()) if self.values else math.nan

    @property
    def sd(self) -> float:
        return float(self._array().std(ddof=1)) if self.count > 1 else math.nan

    @property
    def low(self) -> float:
        return float(self._array().min()) if self.values else math.nan

    @property
    def high(self) -> float:
        return float(self._array().max()) if self.values else math.nan

    def as_dict(self) -> dict:
        def clean(x: float) -> float | None:
            return x if math.isfinite(x) else None

        return {"n": self.count, "mean": clean(self.mean), "sd": clean(self.sd), "min": clean(self.low),
                "max": clean(self.high), "values": {str(k): clean(v) for k, v in sorted(self.values.items())}}


def _two_sided_t_probability(t: float, df: int) -> float:
    """P(|T| <= t) for Student's t with integer ``df`` >= 1 (Abramowitz & Stegun 26.7.3 and 26.7.4)."""
    theta = math.atan(t / math.sqrt(df))
    c2 = math.cos(theta) ** 2
    if df % 2:  # odd: 2/pi (theta + sin cos (1 + 2/3 c^2 + 2*4/(3*5) c^4 + ...)), up to c^(df-3)
        term, total = 1.0, 1.0 if df > 1 else 0.0
        for k in range(1, (df - 1) // 2):
            term *= c2 * (2 * k) / (2 * k + 1)
            total += term
        return 2.0 / math.pi * (theta + math.sin(theta) * math.cos(theta) * total)
    term, total = 1.0, 1.0  # even: sin (1 + 1/2 c^2 + 1*3/(2*4) c^4 + ...), up to c^(df-2)
    for k in range(1, df // 2):
        term *= c2 * (2 * k - 1) / (2 * k)
        total += term
    return math.sin(theta) * total


def t_quantile(level: float, df: int) -> float:
    """The two-sided ``level`` quantile of Student's t (``t_quantile(0.95, 2)`` = t_{0.975, 2} = 4.303)."""
    if df < 1 or not 0.0 < level < 1.0:
        raise ValueError(f"t quantile needs df >= 1 and 0 < level < 1; got {df}, {level}")
    low, high = 0.0, 1.0
    while _two_sided_t_probability(high, df) < level:
        high *= 2.0
    for _ in range(200):
        mid = (low + high) / 2
        if _two_sided_t_probability(mid, df) < level:
            low = mid
        else:
            high = mid
    return (low + high) / 2


def t_interval(values: Sequence[float], level: float) -> tuple[float, float]:
    """mean ± t_{(1+level)/2, n-1} sd / sqrt(n) of per-seed values; NaN for n < 2 or an undefined value."""
    array = np.asarray(values, dtype=np.float64)
    if array.size < 2 or not np.isfinite(array).all():
        return math.nan, math.nan
    half = t_quantile(level, array.size - 1) * float(array.std(ddof=1)) / math.sqrt(array.size)
    mean = float(array.mean())
    return mean - half, mean + half


# -------------------------------------------------------------------------------- one record from several seeds
def _mean(values: Sequence[object]) -> float:
    """Mean of numbers; NaN when any is missing or undefined (a seed without the value)."""
    floats = [float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan for v in values]
    return float(np.mean(floats)) if floats and all(math.isfinite(f) for f in floats) else math.nan


def mean_record(records: Mapping[int | None, object], scalar_keys: Sequence[str]):
    """One run record (``inputs.RunRecord``) standing for ``records`` {seed: record} of one (model, condition):
    the record itself for one seed; else the scalars and per-class IoUs averaged over the seeds, every other
    entry (curves, bins, counts) the first seed's, and ``run["seeds"]`` the seeds averaged."""
    first = first_seed(records)
    if len(records) == 1:
        return first
    ordered = [records[k] for k in sorted(records, key=lambda k: -1 if k is None else k)]
    metrics = dict(first.metrics)
    for key in scalar_keys:
        if any(key in r.metrics for r in ordered):
            metrics[key] = _mean([r.metrics.get(key) for r in ordered])
    names = sorted({n for r in ordered for n in r.metrics.get("per_class_iou", {})})
    metrics["per_class_iou"] = {n: _mean([r.metrics.get("per_class_iou", {}).get(n) for r in ordered]) for n in names}
    present = list(dict.fromkeys(c for r in ordered for c in (r.metrics.get("present_classes") or [])))
    if present:
        metrics["present_classes"] = present
    run = dict(first.run, seeds=[k for k in sorted(records) if k is not None])
    return type(first)(model=first.model, condition=first.condition, metrics=metrics, run=run, path=first.path)
