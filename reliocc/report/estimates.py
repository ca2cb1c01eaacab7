"""A reported number with its interval, a paired comparison with its verdict and p-value, how both are printed,
and the :class:`Quantity` behind them (point, per-seed values, seed-mean leave-one-street-out values).

Values are fractions (the metrics contract); text is percent (rates too: 1.0 prints as 100.00), except a metric
whose unit (``specs.MetricSpec.unit``) is ``nats`` (NLL) or ``score`` (the Brier score): printed as it is, with
three decimals (``0.412 ± 0.031``; a difference ``+0.012 [-0.003, +0.027]``).

- A value prints as ``x ± h`` where h is the larger distance from x to either end of its 95 %
  interval (the street-jackknife t interval is symmetric, so h is its half-width); the exact ends are
  in ``summary.json``. Without an interval (no states) it prints as ``x`` alone. With several training
  seeds ``x`` is their mean and the sample standard deviation over the seeds follows: ``x ± h (sd s)``.
- A difference prints as ``x [lo, hi]`` with its exact ends, since its verdict is whether they
  exclude 0 (a rate: 100 %).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

import numpy as np

from reliocc.report.catalog import MISSING_CELL
from reliocc.report.seeds import SeedSpread

BETTER = "better"
WORSE = "worse"
NOT_RESOLVED = "not resolved"


def _clean(value: float) -> float | None:
    return value if math.isfinite(value) else None


FRACTION = "fraction"
"""The unit of every metric printed in percent (``specs.UNITS``); the others print as they are."""


def _pct(value: float, signed: bool = False, unit: str = FRACTION) -> str:
    if not math.isfinite(value):
        return MISSING_CELL
    if unit != FRACTION:
        return f"{value:+.3f}" if signed else f"{value:.3f}"
    return f"{100.0 * value:+.2f}" if signed else f"{100.0 * value:.2f}"


def printed(value: float, unit: str = FRACTION) -> float | None:
    """``value`` at its printed precision (percent with two decimals, or three decimals of a value in nats or a
    score); None when not finite. Two values print the same exactly when these are equal."""
    if not math.isfinite(value):
        return None
    return round(100.0 * value, 2) if unit == FRACTION else round(value, 3)


@dataclass(frozen=True, slots=True, kw_only=True)
class Estimate:
    """A number (the metrics files' value, or the mean over seeds), its interval (NaN bounds: none), its spread
    over training seeds (None with one seed) and its unit (``fraction``: printed in percent)."""

    value: float
    low: float = math.nan
    high: float = math.nan
    spread: SeedSpread | None = None
    unit: str = FRACTION

    @property
    def has_interval(self) -> bool:
        return math.isfinite(self.low) and math.isfinite(self.high)

    @property
    def half_width(self) -> float:
        """max(high - value, value - low): ``value ± half_width`` covers the interval; NaN without one."""
        if not (self.has_interval and math.isfinite(self.value)):
            return math.nan
        return max(self.high - self.value, self.value - self.low, 0.0)

    def text(self) -> str:
        """``44.72 ± 1.20``, ``44.72 ± 1.20 (sd 0.31)`` with seeds, ``44.72`` without an interval (``0.412 ± 0.031``
        in nats or as a score)."""
        if not math.isfinite(self.value):
            return MISSING_CELL
        text = _pct(self.value, unit=self.unit)
        if self.has_interval:
            text += f" \u00b1 {_pct(self.half_width, unit=self.unit)}"
        if self.spread is not None and math.isfinite(self.spread.sd):
            text += f" (sd {_pct(self.spread.sd, unit=self.unit)})"
        return text

    def as_dict(self) -> dict:
        out: dict = {"value": _clean(self.value), "low": _clean(self.low), "high": _clean(self.high)}
        if self.spread is not None:
            out["seeds"] = self.spread.as_dict()
        return out


@dataclass(frozen=True, slots=True, kw_only=True)
class Difference:
    """A paired comparison of one metric between two runs (model, condition), or any quantity built from runs
    (``kind``: "difference" candidate - reference, "ratio" candidate / reference, "relative" candidate /
    reference - 1, "difference of drops", "lead kept", ...): the point, its street-jackknife t interval (with
    several seeds the seed variance included), the two-sided p-value against ``null`` and the verdict.

    ``seeds``: per-seed values behind the seed variance (0 or 1: none); ``one_seed``: models of the comparison
    trained with one seed only (their seed variation is not in the interval)."""

    candidate: tuple[str, str]
    reference: tuple[str, str]
    metric: str
    kind: str
    value: float
    low: float
    high: float
    verdict: str
    p: float = math.nan
    null: float = 0.0
    seeds: int = 0
    one_seed: tuple[str, ...] = ()
    unit: str = FRACTION

    @property
    def has_interval(self) -> bool:
        return math.isfinite(self.low) and math.isfinite(self.high)

    def text(self) -> str:
        """``+5.00 [+3.10, +6.90]`` (pp; a ratio: ``96.00 [94.10, 97.90]`` %; nats: ``+0.012 [-0.003, +0.027]``);
        ``+5.00`` without an interval."""
        signed = self.kind != "ratio"
        unit = FRACTION if self.kind == "ratio" else self.unit
        text = _pct(self.value, signed, unit)
        if self.has_interval:
            text += f" [{_pct(self.low, signed, unit)}, {_pct(self.high, signed, unit)}]"
        return text

    def as_dict(self) -> dict:
        out = {"candidate": {"model": self.candidate[0], "condition": self.candidate[1]},
               "reference": {"model": self.reference[0], "condition": self.reference[1]},
               "metric": self.metric, "kind": self.kind, "value": _clean(self.value), "low": _clean(self.low),
               "high": _clean(self.high), "p": _clean(self.p), "verdict": self.verdict}
        if self.null != (1.0 if self.kind == "ratio" else 0.0):
            out["null"] = self.null
        if self.seeds > 1:
            out["seeds"] = {"n": self.seeds}
        if self.one_seed:
            out["one_seed"] = list(self.one_seed)
        return out


def subtract(a, b):
    return a - b


def add(a, b):
    return a + b


def divide(a, b):
    """a / b, NaN where b is 0 (arrays or floats)."""
    if isinstance(a, np.ndarray):
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.where(b != 0, a / b, np.nan)
    return a / b if b != 0 else math.nan


def _broadcast_keys(a: dict, b: dict) -> list:
    """Seed keys of a combination: a side with one value (one seed, or a reference without seed) stands for every
    seed of the other; otherwise the seeds both have (paired by seed number)."""
    if len(a) <= 1 and len(b) <= 1:
        return sorted(b or a, key=lambda k: -1 if k is None else k)
    if len(a) <= 1:
        return sorted(b)
    if len(b) <= 1:
        return sorted(a)
    return sorted(set(a) & set(b))


def _value(values: dict, key):
    if key in values:
        return values[key]
    return next(iter(values.values())) if len(values) == 1 else math.nan


@dataclass(frozen=True, slots=True)
class Quantity:
    """A number with what its uncertainty needs: the point (with seeds, the seed mean), the per-seed values
    (seed None: a reference without seed), the (G,) seed-mean leave-one-street-out values with the scan set
    they rest on (None without states), and the models in it trained with one seed only."""

    point: float
    seeds: dict
    scan_set: tuple | None = None
    replicates: np.ndarray | None = None
    one_seed: frozenset = frozenset()

    def combine(self, other: Quantity, op) -> Quantity:
        """``op(self, other)`` of points, of the per-seed values (paired by seed number; a one-valued side stands
        for every seed of the other) and of the leave-one-street-out values (paired: the same street left out
        of both, only on the same scan set)."""
        a, b = self.seeds, other.seeds
        keys = _broadcast_keys(a, b)
        seeds = {k: op(_value(a, k), _value(b, k)) for k in keys}
        point = op(self.point, other.point) if math.isfinite(self.point) and math.isfinite(other.point) else math.nan
        paired = self.replicates is not None and other.replicates is not None and self.scan_set == other.scan_set
        return Quantity(point, seeds, self.scan_set if paired else None,
                        op(self.replicates, other.replicates) if paired else None, self.one_seed | other.one_seed)

    def map(self, op) -> Quantity:
        """``op`` applied to the point, every per-seed value and every left-out value (e.g. ``1 - x``)."""
        return Quantity(op(self.point) if math.isfinite(self.point) else math.nan,
                        {k: op(v) for k, v in self.seeds.items()}, self.scan_set,
                        None if self.replicates is None else op(self.replicates), self.one_seed)

    @staticmethod
    def total(quantities: Sequence[Quantity]) -> Quantity:
        """The sum of ``quantities`` (paired as :meth:`combine`); NaN when there is none."""
        if not quantities:
            return Quantity(math.nan, {})
        out = quantities[0]
        for q in quantities[1:]:
            out = out.combine(q, add)
        return out

    @staticmethod
    def mean(quantities: Sequence[Quantity], complete: int) -> Quantity:
        """The mean of ``quantities``; left-out values only when all ``complete`` of them are there, paired."""
        if not quantities:
            return Quantity(math.nan, {})
        keys = list(quantities[0].seeds)
        for q in quantities[1:]:
            keys = _broadcast_keys(dict.fromkeys(keys), q.seeds)
        seeds = {k: float(np.mean([_value(q.seeds, k) for q in quantities])) for k in keys}
        first = quantities[0]
        paired = len(quantities) == complete and all(q.replicates is not None and q.scan_set == first.scan_set
                                                     for q in quantities)
        replicates = np.mean([q.replicates for q in quantities], axis=0) if paired else None
        return Quantity(float(np.mean([q.point for q in quantities])), seeds, first.scan_set if paired else None,
                        replicates, frozenset().union(*(q.one_seed for q in quantities)))
