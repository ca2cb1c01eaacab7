"""Table cells: percent with two decimals, ``x ± h`` intervals (``reliocc.report.estimates``), and bold
on the resolved best only.

Bold rule: in a column, the row with the best printed value is bold only when it is unique and
judged better than every other compared row (its paired interval against each excludes 0; with
several seeds the seed-level t-interval too). A column whose best is tied or not resolved has no
bold; without states nothing is resolved, so nothing is bold. Trivial references are never compared.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from reliocc.report.catalog import METRICS, MISSING_CELL
from reliocc.report.estimates import FRACTION, Estimate, Quantity, printed
from reliocc.report.intervals import Stats


def format_percent(value: float) -> str:
    """A fraction as percent with two decimals (``0.4472`` -> ``44.72``); en dash when not finite."""
    return f"{100.0 * value:.2f}" if math.isfinite(value) else MISSING_CELL


def best_flags(values: Sequence[float], higher_is_better: bool, unit: str = FRACTION) -> list[bool]:
    """Which values are best at the printed precision (``estimates.printed``: percent with two decimals, three
    decimals in nats or as a score); all False when fewer than two are finite."""
    shown = [printed(v, unit) for v in values]
    finite = [p for p in shown if p is not None]
    if len(finite) < 2:
        return [False] * len(values)
    best = max(finite) if higher_is_better else min(finite)
    return [p == best for p in shown]


def metric_unit(metric: str) -> str:
    """How ``metric``'s values print (``specs.MetricSpec.unit``; ``fraction`` for a class IoU)."""
    return METRICS[metric].unit if metric in METRICS else FRACTION


def resolved_best(stats: Stats, quantities: Sequence[Quantity], metric: str, higher_is_better: bool,
                  unit: str | None = None) -> list[bool]:
    """Bold flags of a column of ``quantities`` of ``metric``: only the unique best, and only where it is
    judged better than every other row with a value (``Stats.better``). ``unit``: how the quantities print
    (default the metric's; a rate is a fraction whatever its metric)."""
    flags = best_flags([q.point for q in quantities], higher_is_better, metric_unit(metric) if unit is None else unit)
    if sum(flags) != 1:
        return [False] * len(quantities)
    best = quantities[flags.index(True)]
    others = [q for q, f in zip(quantities, flags) if not f and math.isfinite(q.point)]
    resolved = all(stats.better(best, other, metric, higher_is_better) for other in others)
    return [f and resolved for f in flags]


def cell(estimate: Estimate, bold: bool = False) -> str:
    """``44.72 ± 1.20`` (``estimates.Estimate.text``), in bold when ``bold``; an en dash when undefined."""
    text = estimate.text()
    return f"**{text}**" if bold and math.isfinite(estimate.value) else text
