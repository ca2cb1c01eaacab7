"""``reports/headline/<condition>/<head>.json``: the few scalars ``dvc metrics show`` and ``dvc metrics diff`` print.

One small flat file per evaluated head and condition, so that DVC's table has one row per (condition,
head) and one column per number: the paper's six columns in percent (2 decimals) and, beside each,
its interval as text (``"65.10 .. 66.90"``; empty without states). Everything else (per-class
IoUs, curves, differences, the reading) stays in ``summary.json``, a plain output.
"""

from __future__ import annotations

import math
from typing import Any

from reliocc.report.catalog import PAPER_COLUMNS

INTERVAL_SUFFIX = "_95ci"


def _percent(value: Any) -> float | None:
    return round(100.0 * float(value), 2) if isinstance(value, (int, float)) and math.isfinite(value) else None


def headline(entry: dict[str, Any]) -> dict[str, Any]:
    """The flat headline of one head under one condition from its ``summary.json`` metrics entry."""
    out: dict[str, Any] = {}
    for key in PAPER_COLUMNS:
        interval = entry.get(key) or {}
        out[key] = _percent(interval.get("value"))
        low, high = _percent(interval.get("low")), _percent(interval.get("high"))
        out[key + INTERVAL_SUFFIX] = f"{low:.2f} .. {high:.2f}" if low is not None and high is not None else ""
    return out


def headline_files(summary: dict[str, Any]) -> dict[str, dict[str, Any]]:
    """``{"<condition>/<head>.json": headline}`` for every head and condition of a summary."""
    return {f"{condition}/{model}.json": headline(entry)
            for model, conditions in sorted(summary["metrics"].items())
            for condition, entry in sorted(conditions.items())}
