"""Resilience rates: how much of its clean score a model keeps under each corruption.

RR(model, condition, metric) = metric(condition) / metric(clean), a fraction (1.0 = 100 %), as
RoboBEV defines it for NDS, here for every metric. It may exceed 1 (the model did better under the
corruption). For a lower-is-better metric (ECE) a rate above 1 means the model got worse.
mRR is the plain mean of RR over the corrupted conditions where RR is defined.
Undefined (NaN) when either value is missing or not finite, or when the clean value is 0.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping


def resilience_rate(corrupted: float, clean: float) -> float:
    """``corrupted / clean``; NaN when either is not finite or ``clean`` is 0."""
    if not (math.isfinite(corrupted) and math.isfinite(clean)) or clean == 0.0:
        return math.nan
    return corrupted / clean


def mean_resilience(rates: Iterable[float]) -> float:
    """Mean of the finite rates; NaN when there is none."""
    finite = [r for r in rates if math.isfinite(r)]
    return sum(finite) / len(finite) if finite else math.nan


def resilience_table(
    values: Mapping[str, Mapping[str, float]], metrics: Iterable[str], clean: str = "clean"
) -> tuple[dict[str, dict[str, float]], dict[str, float]]:
    """Rates of one model from ``values[condition][metric]``.

    Returns:
        (``rates[condition][metric]`` for every condition other than ``clean``,
         ``mrr[metric]`` the mean over those conditions).
    """
    metrics = list(metrics)
    base = values.get(clean, {})
    rates = {
        condition: {m: resilience_rate(per.get(m, math.nan), base.get(m, math.nan)) for m in metrics}
        for condition, per in values.items()
        if condition != clean
    }
    mrr = {m: mean_resilience(rates[c][m] for c in rates) for m in metrics}
    return rates, mrr
