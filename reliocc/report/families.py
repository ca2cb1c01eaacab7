"""Declared families of tests, Holm's adjustment within them, and non-inferiority margins for accuracy.

The report makes about a thousand comparisons. Before any number is seen, params.yaml (``report.families``,
``report.non_inferiority``) declares which of them test the paper's claims:

- **primary**: on clean val, ReliOcc against the baseline, the 4 reliability columns (PRR_sem, ECE_sem,
  PRR_geo, ECE_geo: two-sided tests of no difference) and the 2 accuracy columns (mIoU, IoU: tests of
  non-inferiority at the declared margin);
- **secondary**: at every corrupted condition, the tests ``report.families.secondary`` names: ``claim``
  (the same 6 tests as primary, at that condition) and ``robustness`` (the paper's robustness claim: the
  difference of drops (ReliOcc corrupted - clean) - (baseline corrupted - clean) of each of the 6 columns,
  per condition and averaged over the conditions);
- **exploratory**: every other comparison (tables' bold, other methods, resilience rates, ...), unadjusted.

Holm's step-down adjustment (at 1 - level, the level of every interval) is applied within primary and
within secondary: sorted p_(1) <= ... <= p_(m), adjusted p_(i) = max_{j <= i} min(1, (m - j + 1) p_(j));
a test is resolved after adjustment where its adjusted p is below 1 - level. An undefined p counts as 1.

Non-inferiority of an accuracy metric: candidate - reference > -margin (``absolute``, a fraction) or
candidate / reference - 1 > -margin (``relative``); "non-inferior" where the whole interval lies above
-margin, "inferior" where it lies below, otherwise "inconclusive". Its p-value is that of the two-sided
test of the margin itself, so Holm adjusts it like the others.
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field, replace

from reliocc.report.estimates import BETTER, NOT_RESOLVED, WORSE, Difference

PRIMARY = "primary"
SECONDARY = "secondary"
EXPLORATORY = "exploratory"
FAMILIES = (PRIMARY, SECONDARY, EXPLORATORY)
CLAIM = "claim"
ROBUSTNESS = "robustness"
SECONDARY_PARTS = (CLAIM, ROBUSTNESS)

NON_INFERIOR = "non-inferior"
INFERIOR = "inferior"
INCONCLUSIVE = "inconclusive"
DEGRADES_LESS = "degrades less"
DEGRADES_MORE = "degrades more"
ABSOLUTE = "absolute"
RELATIVE = "relative"
NON_INFERIORITY = "non-inferiority"
DIFFERENCE_OF_DROPS = "difference of drops"


@dataclass(frozen=True, slots=True, kw_only=True)
class Margin:
    """A non-inferiority margin: ``margin`` > 0, a fraction (``absolute``: 0.007 = 0.7 pp) or a share of the
    reference's value (``relative``: 0.05 = 5 %)."""

    margin: float
    scale: str = ABSOLUTE

    def __post_init__(self) -> None:
        if not self.margin > 0 or self.scale not in (ABSOLUTE, RELATIVE):
            raise ValueError(f"a margin needs margin > 0 and scale absolute or relative; got {self.margin}, {self.scale}")

    def text(self) -> str:
        """``-0.70 pp`` or ``-5.0 % of the reference``."""
        return f"-{100 * self.margin:.2f} pp" if self.scale == ABSOLUTE else f"-{100 * self.margin:.1f} % of the reference"

    def as_dict(self) -> dict:
        return {"margin": self.margin, "scale": self.scale}


@dataclass(frozen=True, slots=True, kw_only=True)
class FamilySettings:
    """``report.families`` and ``report.non_inferiority``: which corrupted-condition tests make the secondary
    family, and the accuracy margins (metric -> :class:`Margin`)."""

    secondary: tuple[str, ...] = SECONDARY_PARTS
    margins: Mapping[str, Margin] = field(default_factory=lambda: {"iou": Margin(margin=0.007),
                                                                     "miou": Margin(margin=0.05, scale=RELATIVE)})

    def facts(self) -> dict:
        return {"secondary": list(self.secondary), "margins": {k: m.as_dict() for k, m in sorted(self.margins.items())},
                "adjustment": "Holm within primary and within secondary, at 1 - level"}


def holm(p_values: Sequence[float]) -> list[float]:
    """Holm's step-down adjusted p-values, in the input order (an undefined p counts as 1)."""
    values = [p if isinstance(p, (int, float)) and math.isfinite(p) else 1.0 for p in p_values]
    order = sorted(range(len(values)), key=lambda i: (values[i], i))
    adjusted = [1.0] * len(values)
    running = 0.0
    for rank, i in enumerate(order):
        running = max(running, min(1.0, (len(values) - rank) * values[i]))
        adjusted[i] = running
    return adjusted


def non_inferiority_verdict(low: float, high: float, null: float) -> str:
    """NON_INFERIOR where the interval lies above ``null`` (-margin), INFERIOR below it, else INCONCLUSIVE."""
    if low > null:
        return NON_INFERIOR
    if high < null:
        return INFERIOR
    return INCONCLUSIVE


def drop_verdict(verdict: str) -> str:
    """A difference of drops judged better (for the metric's direction) degrades less; worse, more."""
    return {BETTER: DEGRADES_LESS, WORSE: DEGRADES_MORE}.get(verdict, verdict)


def _resolved(difference: Difference, p: float, alpha: float) -> str:
    """The verdict after adjustment: the raw one where the adjusted p is below ``alpha``, else unresolved."""
    if p < alpha:
        return difference.verdict
    return INCONCLUSIVE if difference.kind == NON_INFERIORITY else NOT_RESOLVED


TestKey = tuple[tuple[str, str], tuple[str, str], str, str]


def family_key(difference: Difference) -> TestKey:
    return (difference.candidate, difference.reference, difference.metric, difference.kind)


@dataclass(frozen=True, slots=True, kw_only=True)
class FamilyTest:
    """One declared test: its family, the difference (raw verdict), the adjusted p and verdict."""

    family: str
    difference: Difference
    adjusted_p: float
    adjusted_verdict: str

    def as_dict(self) -> dict:
        p = self.adjusted_p
        return {**self.difference.as_dict(), "family": self.family,
                "adjusted_p": p if math.isfinite(p) else None, "adjusted_verdict": self.adjusted_verdict}


class Families:
    """The declared tests of one report, adjusted within each family; looked up by their difference's key."""

    def __init__(self, tests: Mapping[str, Sequence[Difference]], alpha: float) -> None:
        self.alpha = alpha
        self._tests: dict[TestKey, FamilyTest] = {}
        self._order: dict[str, list[TestKey]] = {}
        for family, differences in tests.items():
            adjusted = holm([d.p for d in differences])
            for difference, p in zip(differences, adjusted):
                key = family_key(difference)
                self._tests[key] = FamilyTest(family=family, difference=difference, adjusted_p=p,
                                              adjusted_verdict=_resolved(difference, p, alpha))
                self._order.setdefault(family, []).append(key)

    def get(self, difference: Difference) -> FamilyTest | None:
        """The declared test of ``difference`` (None: exploratory)."""
        return self._tests.get(family_key(difference))

    def family_of(self, difference: Difference) -> str:
        found = self.get(difference)
        return found.family if found is not None else EXPLORATORY

    def annotate(self, difference: Difference) -> dict:
        """``difference.as_dict()`` with its family and, for a declared test, the adjusted p and verdict."""
        found = self.get(difference)
        if found is None:
            return {**difference.as_dict(), "family": EXPLORATORY}
        return found.as_dict()

    def members(self, family: str) -> list[FamilyTest]:
        return [self._tests[k] for k in self._order.get(family, [])]

    def as_dict(self) -> dict:
        out: dict = {"alpha": self.alpha, "adjustment": "Holm within each family (primary, secondary); exploratory "
                     "comparisons are not adjusted (the rest of `differences`)"}
        for family in (PRIMARY, SECONDARY):
            tests = self.members(family)
            raw = sum(t.difference.verdict not in (NOT_RESOLVED, INCONCLUSIVE, "missing") for t in tests)
            adjusted = sum(t.adjusted_verdict not in (NOT_RESOLVED, INCONCLUSIVE, "missing") for t in tests)
            out[family] = {"tests": len(tests), "resolved": raw, "resolved_after_adjustment": adjusted,
                           "members": [t.as_dict() for t in tests]}
        return out


def with_verdict(difference: Difference, verdict: str) -> Difference:
    return replace(difference, verdict=verdict)
