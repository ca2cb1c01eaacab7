"""How the reading words numbers and comparisons: percent, percentage points, intervals, verdicts."""

from __future__ import annotations

import math

from reliocc.report.catalog import METRICS, display_name
from reliocc.report.verdicts import Comparison, Judge, compare  # noqa: F401  (compare: re-exported)

DASH = "\u2013"


def short(model: str) -> str:
    """Display name for prose (``Baseline``, ``ReliOcc (offline)``)."""
    return display_name(model).removeprefix("+ ")


def num(value: float) -> str:
    """A fraction as percent, two decimals (``0.047`` -> ``4.70``); en dash when not finite."""
    return f"{100 * value:.2f}" if math.isfinite(value) else DASH


def pct(value: float) -> str:
    return f"{100 * value:.2f} %" if math.isfinite(value) else DASH


def signed(value: float) -> str:
    """A difference of fractions in percentage points with its sign (``+0.21``); en dash when not finite."""
    return f"{100 * value:+.2f}" if math.isfinite(value) else DASH


def change_text(comparison: Comparison, judge: Judge) -> str:
    """The change in pp with its paired interval, ``+6.00 [+4.10, +7.90]`` (``+6.00`` without one)."""
    found = judge.difference(comparison)
    return found.text() if found is not None else signed(comparison.change)


def pp(comparison: Comparison, judge: Judge) -> str:
    """``+6.00 pp [+4.10, +7.90]``; en dash when missing."""
    if not comparison.defined:
        return DASH
    found = judge.difference(comparison)
    interval = f" [{signed(found.low)}, {signed(found.high)}]" if found is not None and found.has_interval else ""
    return f"{signed(comparison.change)} pp{interval}"


def phrase(comparison: Comparison, judge: Judge, tail: str | None = None) -> str:
    """``PRR_sem 44.72 → 50.72 % (+6.00 pp [+4.10, +7.90], better)``: the change, its paired interval and
    ``tail`` (default: the judge's verdict)."""
    label = METRICS[comparison.metric].label
    if not comparison.defined:
        return f"{label} not available"
    tail = judge.verdict(comparison) if tail is None else tail
    return (f"{label} {100 * comparison.reference_value:.2f} \u2192 {100 * comparison.candidate_value:.2f} % "
            f"({pp(comparison, judge)}{f', {tail}' if tail else ''})")
