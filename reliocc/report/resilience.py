"""Corruption summaries as RoboBEV defines them: resilience rates (RR, mRR) and corruption errors (CE, mCE).

RR(model, condition, metric) = metric(condition) / metric(clean), a fraction (1.0 = 100 %), as RoboBEV defines it
for NDS, here for every metric. It may exceed 1 (the model did better under the corruption). For a
lower-is-better metric (ECE) a rate above 1 means the model got worse. Per corruption type i with severities l,
RoboBEV's RR_i = sum_l metric_{i,l} / (L metric_clean), the mean of its rates; mRR = the mean of RR_i over the
types. With as many severities per type (weak and strong here) that is the plain mean over the corrupted
conditions. Undefined (NaN) rates are left out of the means.

CE_i(model) = sum_l (1 - metric)_{i,l}^model / sum_l (1 - metric)_{i,l}^baseline (RoboBEV with NDS, Robo3D with
mIoU), mCE = the mean of CE_i over the types: the baseline's mCE is exactly 1, a model with a smaller error under
every corruption has mCE < 1. Undefined when a type lacks a run of either model.

Pure functions of point values here (the report's intervals: ``reliocc.report.intervals.Stats.mean_rate`` and
``Stats.mean_corruption_error``, the same formulas on the left-out values).
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping, Sequence

from corruptions.errors import CorruptionError
from corruptions.naming import parse_condition


def corruption_of(condition: str) -> str:
    """The corruption type of a condition (``fog-strong`` -> ``fog``); the name itself when it does not parse."""
    try:
        return parse_condition(condition)[0]
    except CorruptionError:
        return condition


def by_corruption(conditions: Iterable[str]) -> dict[str, list[str]]:
    """Corruption type -> its conditions (severities), both in the order given."""
    groups: dict[str, list[str]] = {}
    for condition in conditions:
        groups.setdefault(corruption_of(condition), []).append(condition)
    return groups


def resilience_rate(corrupted: float, clean: float) -> float:
    """``corrupted / clean``; NaN when either is not finite or ``clean`` is 0."""
    if not (math.isfinite(corrupted) and math.isfinite(clean)) or clean == 0.0:
        return math.nan
    return corrupted / clean


def mean_resilience(rates: Iterable[float]) -> float:
    """Mean of the finite rates; NaN when there is none."""
    finite = [r for r in rates if math.isfinite(r)]
    return sum(finite) / len(finite) if finite else math.nan


def mean_resilience_by_corruption(rates: Mapping[str, float]) -> float:
    """RoboBEV's mRR from condition -> rate: the mean over corruption types of the mean of each type's finite
    rates (types without one left out); NaN when no rate is finite."""
    per_type = [mean_resilience(rates[c] for c in members) for members in by_corruption(rates).values()]
    return mean_resilience(per_type)


def resilience_table(
    values: Mapping[str, Mapping[str, float]], metrics: Iterable[str], clean: str = "clean"
) -> tuple[dict[str, dict[str, float]], dict[str, float]]:
    """Rates of one model from ``values[condition][metric]``.

    Returns:
        (``rates[condition][metric]`` for every condition other than ``clean``,
         ``mrr[metric]``: RoboBEV's mean over the corruption types of the mean over their severities).
    """
    metrics = list(metrics)
    base = values.get(clean, {})
    rates = {
        condition: {m: resilience_rate(per.get(m, math.nan), base.get(m, math.nan)) for m in metrics}
        for condition, per in values.items()
        if condition != clean
    }
    mrr = {m: mean_resilience_by_corruption({c: rates[c][m] for c in rates}) for m in metrics}
    return rates, mrr


def corruption_error(model: Sequence[float], baseline: Sequence[float], higher_is_better: bool = True) -> float:
    """CE of one corruption type from the metric of each severity of the model and of the baseline (same order):
    sum (1 - metric) of the model / that of the baseline (the metrics themselves for a lower-is-better metric);
    NaN when a value is missing or the baseline's error is 0."""
    if len(model) != len(baseline) or not model or not all(math.isfinite(v) for v in (*model, *baseline)):
        return math.nan
    error = (lambda v: 1.0 - v) if higher_is_better else (lambda v: v)
    denominator = sum(error(v) for v in baseline)
    return sum(error(v) for v in model) / denominator if denominator != 0 else math.nan


def mean_corruption_error(model: Mapping[str, float], baseline: Mapping[str, float], higher_is_better: bool = True) -> float:
    """mCE from condition -> metric of the model and of the baseline over the corrupted conditions: the mean over
    the baseline's corruption types of :func:`corruption_error`; NaN unless every type is defined."""
    groups = by_corruption(baseline)
    errors = [corruption_error([model.get(c, math.nan) for c in members], [baseline[c] for c in members],
                               higher_is_better) for members in groups.values()]
    return sum(errors) / len(errors) if errors and all(math.isfinite(e) for e in errors) else math.nan
