"""Verdicts: whether one run is better than another on a metric, in one place with one interface.

Every judgement of the report (the reading's "better"/"worse", "accuracy held", "stereo falls")
goes through a :class:`Judge`, so the rule can be swapped without touching the reading: today
:class:`MarginJudge` (fixed margins in percentage points from ``report.accuracy_tolerance_pp`` and
``report.reliability_margin_pp``); later a judge from paired bootstrap intervals ("better"/"worse"
only where the interval of the difference excludes 0, else "not resolved").

A :class:`Comparison` names both runs as (model, condition), so a judge may look up more than the two
point values (per-sample statistics, intervals). Values are fractions as in the metrics files.
Verdict words: :data:`BETTER`, :data:`WORSE`, :data:`MISSING`, or the judge's own word for "no resolved
change" (:attr:`Judge.unresolved`); the reading treats every word but better/worse/missing alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

from reliocc.report.catalog import METRICS, STEREO_COLUMNS

BETTER = "better"
WORSE = "worse"
MISSING = "missing"
UNCHANGED = "unchanged"


@dataclass(frozen=True, slots=True, kw_only=True)
class Comparison:
    """One metric of a candidate run against a reference run; runs as (model, condition), values fractions."""

    metric: str
    reference: tuple[str, str]
    candidate: tuple[str, str]
    reference_value: float
    candidate_value: float

    @property
    def change(self) -> float:
        """candidate - reference (NaN when either is missing)."""
        return self.candidate_value - self.reference_value

    @property
    def defined(self) -> bool:
        return math.isfinite(self.reference_value) and math.isfinite(self.candidate_value)

    @property
    def gain(self) -> float:
        """The change signed so that > 0 is an improvement (``-change`` for a lower-is-better metric)."""
        return self.change if METRICS[self.metric].higher_is_better else -self.change

    def reversed(self) -> Comparison:
        """The same comparison with the runs swapped."""
        return Comparison(metric=self.metric, reference=self.candidate, candidate=self.reference,
                          reference_value=self.candidate_value, candidate_value=self.reference_value)


class Judge(Protocol):
    """The rule behind every verdict of the report."""

    unresolved: str
    """Verdict word for a change the rule does not resolve ("unchanged", "not resolved")."""

    def verdict(self, comparison: Comparison) -> str:
        """BETTER, WORSE, MISSING or :attr:`unresolved` for the candidate against the reference."""
        ...

    def accuracy_held(self, comparison: Comparison) -> bool | None:
        """Whether the candidate's accuracy (mIoU or IoU) is not below the reference's by more than allowed;
        None when missing."""
        ...

    def stereo_verdict(self, key: str, reference: float, candidate: float) -> str:
        """BETTER, WORSE, MISSING or :attr:`unresolved` for a stereo diagnostic (a key of ``STEREO_COLUMNS``) of a
        condition (``candidate``) against clean (``reference``)."""
        ...

    def describe(self) -> str:
        """One sentence for the README: how the verdicts are decided."""
        ...

    def facts(self) -> dict:
        """The rule and its settings, for ``summary.json``."""
        ...


@dataclass(frozen=True, slots=True, kw_only=True)
class MarginJudge:
    """Fixed margins: a change smaller than ``margin`` is unchanged; accuracy is held when it falls by at most
    ``tolerance``; a stereo diagnostic changes when it moves by at least ``stereo_share`` of its clean value.
    All fractions (``margin=0.001`` is 0.1 pp)."""

    tolerance: float
    margin: float
    stereo_share: float = 0.1
    unresolved: str = UNCHANGED

    def verdict(self, comparison: Comparison) -> str:
        if not comparison.defined:
            return MISSING
        if abs(comparison.gain) < self.margin:
            return self.unresolved
        return BETTER if comparison.gain > 0 else WORSE

    def accuracy_held(self, comparison: Comparison) -> bool | None:
        if not comparison.defined:
            return None
        return comparison.change >= -self.tolerance

    def stereo_verdict(self, key: str, reference: float, candidate: float) -> str:
        if not (math.isfinite(reference) and math.isfinite(candidate)) or reference == 0:
            return MISSING
        relative = (candidate - reference) / abs(reference)
        relative = relative if STEREO_COLUMNS[key].higher_is_better else -relative
        if abs(relative) < self.stereo_share:
            return self.unresolved
        return BETTER if relative > 0 else WORSE

    def describe(self) -> str:
        return (
            f"a change counts when it is at least {100 * self.margin:.2f} pp (smaller: {self.unresolved}); accuracy "
            f"(mIoU, IoU) is held when it falls by at most {100 * self.tolerance:.2f} pp; a stereo diagnostic "
            f"changes when it moves by at least {100 * self.stereo_share:.0f} % of its clean value"
        )

    def facts(self) -> dict:
        return {"rule": "margin", "accuracy_tolerance": self.tolerance, "reliability_margin": self.margin,
                "stereo_share": self.stereo_share}


def accuracy_moved(judge: Judge, comparison: Comparison) -> bool | None:
    """Whether accuracy moved beyond what ``judge`` allows in either direction; None when missing."""
    down, up = judge.accuracy_held(comparison), judge.accuracy_held(comparison.reversed())
    return None if down is None else not (down and up)
