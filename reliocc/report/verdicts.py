"""Verdicts: whether one run is better than another on a metric, in one place with one interface.

Every judgement of the report (the reading's "better"/"worse", "non-inferior", "degrades less", "falls back")
goes through a :class:`Judge`, so the rule can be swapped without touching the reading:
:class:`BootstrapJudge` decides from paired street-jackknife t intervals ("better"/"worse" only where the
interval of the difference excludes 0, else "not resolved"; accuracy by non-inferiority at the declared
margins; no fixed thresholds), and holds the declared families with their Holm-adjusted verdicts
(``reliocc.report.families``).

A :class:`Comparison` names both runs as (model, condition), so a judge may look up more than the two
point values (per-scan states, intervals). Values are fractions as in the metrics files.
Verdict words: :data:`BETTER`, :data:`WORSE`, :data:`MISSING`, or the judge's own word for "no resolved
change" (:attr:`Judge.unresolved`); the reading treats every word but better/worse/missing alike.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Protocol

from reliocc.report.catalog import (
    ACCURACY_METRICS,
    BASELINE,
    CLEAN,
    METRICS,
    PRIOR,
    PROPOSED,
    RELIABILITY_COLUMNS,
    STEREO_COLUMNS,
    condition_order,
)
from reliocc.report.estimates import BETTER, NOT_RESOLVED, WORSE, Difference, Quantity, divide, subtract
from reliocc.report.families import (
    CLAIM,
    DIFFERENCE_OF_DROPS,
    INFERIOR,
    NON_INFERIOR,
    NON_INFERIORITY,
    PRIMARY,
    RELATIVE,
    ROBUSTNESS,
    SECONDARY,
    Families,
    FamilySettings,
    FamilyTest,
    drop_verdict,
    family_key,
    non_inferiority_verdict,
    with_verdict,
)
from reliocc.report.inputs import ReportInputs
from reliocc.report.intervals import Stats

CLAIM_METRICS = (*RELIABILITY_COLUMNS, *ACCURACY_METRICS)
"""The 6 columns of the paper's claim: 4 reliability (two-sided tests), 2 accuracy (non-inferiority)."""
FALL_BACK_KEPT = 0.5
"""A model "falls back" to the prior when the upper end of the interval of its kept lead is below this share."""

MISSING = "missing"
UNCHANGED = "unchanged"
"""A stereo diagnostic that moved by less than the judge's share of its clean value (a description, no test)."""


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


def compare(
    inputs: ReportInputs, metric: str, reference: tuple[str, str], candidate: tuple[str, str]
) -> Comparison:
    """``metric`` of run ``candidate`` against run ``reference`` (each (model, condition); NaN where missing).
    A reference predictor's clean run stands in for a condition it has no file for."""

    def value(run: tuple[str, str]) -> float:
        model, condition = run
        record = inputs.reference_run(model, condition) if model in inputs.roles.references else inputs.record(run)
        return record.value(metric) if record is not None else math.nan

    return Comparison(metric=metric, reference=reference, candidate=candidate,
                      reference_value=value(reference), candidate_value=value(candidate))


class Judge(Protocol):
    """The rule behind every verdict of the report."""

    stats: Stats
    families: FamilySettings
    unresolved: str
    """Verdict word for a change the rule does not resolve ("unchanged", "not resolved")."""

    def families_of_tests(self) -> Families:
        """The declared families with their Holm-adjusted verdicts."""
        ...

    def drop(self, model: str, condition: str, metric: str) -> Quantity:
        """``metric``(condition) - ``metric``(clean) of ``model``, paired."""
        ...

    def drops_difference(self, condition: str, metric: str, candidate: str = PROPOSED,
                         reference: str = BASELINE) -> Difference | None:
        """The difference of drops at ``condition`` (verdict "degrades less" / "degrades more" / not resolved)."""
        ...

    def mean_drops_difference(self, conditions: Sequence[str], metric: str, candidate: str = PROPOSED,
                              reference: str = BASELINE) -> Difference | None:
        """The difference of drops averaged over ``conditions``."""
        ...

    def verdict(self, comparison: Comparison) -> str:
        """BETTER, WORSE, MISSING or :attr:`unresolved` for the candidate against the reference."""
        ...

    def difference(self, comparison: Comparison) -> Difference | None:
        """The difference behind the verdict, with its interval (None when missing)."""
        ...

    def non_inferiority(self, comparison: Comparison) -> Difference | None:
        """The candidate's accuracy against the reference's at the declared margin (verdict NON_INFERIOR, INFERIOR
        or INCONCLUSIVE); None when missing or the metric has no margin."""
        ...

    def accuracy_held(self, comparison: Comparison) -> bool | None:
        """True where non-inferior, False where inferior (or, without a margin, resolved worse), None otherwise."""
        ...

    def judged(self, quantity: Quantity, metric: str, *, null: float = 0.0, candidate: tuple[str, str] = ("", ""),
               reference: tuple[str, str] = ("", ""), kind: str = "difference") -> Difference:
        """Any quantity built from runs (a difference of drops, a share of a lead) with its interval and verdict."""
        ...

    def adjusted(self, difference: Difference) -> FamilyTest | None:
        """The declared test of ``difference`` (family, adjusted p and verdict); None: exploratory."""
        ...

    def keep(self, found: Difference) -> Difference:
        """Record a judged quantity for ``summary.json`` (the first of its key is kept and returned)."""
        ...

    def kept_lead(self, model: str, condition: str, metric: str) -> Difference | None:
        """(run - prior) / (clean - prior) with its interval, judged against ``FALL_BACK_KEPT``."""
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


def relative_change(a, b):
    """a / b - 1 (NaN where b is 0)."""
    return divide(a, b) - 1.0


@dataclass(slots=True, kw_only=True)
class BootstrapJudge:
    """Verdicts from paired street-jackknife t intervals (``reliocc.report.intervals.Stats``; the name is kept from
    the bootstrap it replaced): "better" / "worse" only where the interval of the difference excludes 0 (with
    several training seeds the seed variance is in the interval), otherwise "not resolved"; accuracy by
    non-inferiority at ``families.margins``. Every difference judged is kept (:meth:`differences`) for
    ``summary.json``, annotated with its family; the declared families (:meth:`families_of_tests`) are built on
    first use from :meth:`judged`, so a judge that overrides it (a test judge) adjusts its own verdicts.

    Stereo diagnostics have no per-scan states, so they get a plain description, not a test: one
    changes when it moves by at least ``stereo_share`` of its clean value."""

    stats: Stats
    stereo_share: float = 0.1
    families: FamilySettings = field(default_factory=FamilySettings)
    unresolved: str = NOT_RESOLVED
    _asked: dict = field(default_factory=dict)
    _declared: Families | None = None

    @property
    def inputs(self) -> ReportInputs:
        return self.stats.inputs

    def judged(self, quantity: Quantity, metric: str, *, null: float = 0.0, candidate: tuple[str, str] = ("", ""),
               reference: tuple[str, str] = ("", ""), kind: str = "difference") -> Difference:
        return self.stats.judge(quantity, metric, null=null, candidate=candidate, reference=reference, kind=kind)

    def keep(self, found: Difference) -> Difference:
        """Record ``found`` for ``summary.json`` (the first of its key is kept and returned)."""
        self._asked.setdefault(family_key(found), found)
        return self._asked[family_key(found)]

    def _pair(self, candidate: tuple[str, str], reference: tuple[str, str], metric: str, op) -> Quantity:
        return self.stats.quantity(candidate, metric).combine(self.stats.quantity(reference, metric), op)

    def difference(self, comparison: Comparison) -> Difference | None:
        if not comparison.defined:
            return None
        key = (comparison.candidate, comparison.reference, comparison.metric, "difference")
        if key not in self._asked:
            quantity = self._pair(comparison.candidate, comparison.reference, comparison.metric, subtract)
            self._asked[key] = self.judged(quantity, comparison.metric, candidate=comparison.candidate,
                                           reference=comparison.reference)
        return self._asked[key]

    def record(self, candidate: tuple[str, str], reference: tuple[str, str], metric: str) -> None:
        """Judge and keep candidate - reference of ``metric`` where both values exist (a table's or figure's
        difference, so that ``summary.json`` has it too)."""
        a, b = self.stats.quantity(candidate, metric).point, self.stats.quantity(reference, metric).point
        self.difference(Comparison(metric=metric, reference=reference, candidate=candidate, reference_value=b,
                                   candidate_value=a))

    def verdict(self, comparison: Comparison) -> str:
        found = self.difference(comparison)
        return MISSING if found is None else found.verdict

    def non_inferiority(self, comparison: Comparison) -> Difference | None:
        margin = self.families.margins.get(comparison.metric)
        if margin is None or not comparison.defined:
            return None
        key = (comparison.candidate, comparison.reference, comparison.metric, NON_INFERIORITY)
        if key not in self._asked:
            op = relative_change if margin.scale == RELATIVE else subtract
            quantity = self._pair(comparison.candidate, comparison.reference, comparison.metric, op)
            found = self.judged(quantity, comparison.metric, null=-margin.margin, candidate=comparison.candidate,
                                reference=comparison.reference, kind=NON_INFERIORITY)
            self._asked[key] = with_verdict(found, non_inferiority_verdict(found.low, found.high, -margin.margin))
        return self._asked[key]

    def accuracy_held(self, comparison: Comparison) -> bool | None:
        found = self.non_inferiority(comparison)
        if found is None:
            verdict = self.verdict(comparison)
            return None if verdict == MISSING else verdict != WORSE
        return {NON_INFERIOR: True, INFERIOR: False}.get(found.verdict)

    # ---------------------------------------------------------------- the robustness claim and the prior
    def drop(self, model: str, condition: str, metric: str) -> Quantity:
        """``metric``(condition) - ``metric``(clean) of ``model``, paired."""
        return self._pair((model, condition), (model, CLEAN), metric, subtract)

    def drops_difference(self, condition: str, metric: str, candidate: str = PROPOSED,
                         reference: str = BASELINE) -> Difference | None:
        """(candidate's drop) - (reference's drop) at ``condition``, with verdict DEGRADES_LESS / DEGRADES_MORE /
        not resolved; None when a run is missing."""
        quantity = self.drop(candidate, condition, metric).combine(self.drop(reference, condition, metric), subtract)
        if not math.isfinite(quantity.point):
            return None
        found = self.judged(quantity, metric, candidate=(candidate, condition), reference=(reference, condition),
                            kind=DIFFERENCE_OF_DROPS)
        return self.keep(with_verdict(found, drop_verdict(found.verdict)))

    def mean_drops_difference(self, conditions: Sequence[str], metric: str, candidate: str = PROPOSED,
                              reference: str = BASELINE) -> Difference | None:
        """The difference of drops averaged over ``conditions`` (every one needed), as :meth:`drops_difference`."""
        parts = [self.drop(candidate, c, metric).combine(self.drop(reference, c, metric), subtract) for c in conditions]
        if not parts or not all(math.isfinite(q.point) for q in parts):
            return None
        found = self.judged(Quantity.mean(parts, complete=len(parts)), metric, candidate=(candidate, MEAN_CONDITION),
                            reference=(reference, MEAN_CONDITION), kind=DIFFERENCE_OF_DROPS)
        return self.keep(with_verdict(found, drop_verdict(found.verdict)))

    def kept_lead(self, model: str, condition: str, metric: str, prior: str = PRIOR) -> Difference | None:
        """(run - prior) / (clean - prior): the share of its clean lead over the prior that ``model`` keeps under
        ``condition``, with its interval (the same left-out streets for the three runs), judged against
        ``FALL_BACK_KEPT``; None when a run is missing."""
        run, clean, ref = (model, condition), (model, CLEAN), (prior, condition)
        quantity = self._pair(run, ref, metric, subtract).combine(self._pair(clean, ref, metric, subtract), divide)
        if not math.isfinite(quantity.point):
            return None
        return self.keep(self.judged(quantity, metric, null=FALL_BACK_KEPT, candidate=run, reference=ref,
                                      kind="lead kept"))

    # ---------------------------------------------------------------- families
    def families_of_tests(self) -> Families:
        """The declared families of ``families`` for the runs found, built once (``reliocc.report.families``)."""
        if self._declared is None:
            self._declared = Families(declared_tests(self), 1.0 - self.stats.settings.level)
        return self._declared

    def adjusted(self, difference: Difference) -> FamilyTest | None:
        return self.families_of_tests().get(difference)

    def stereo_verdict(self, key: str, reference: float, candidate: float) -> str:
        if not (math.isfinite(reference) and math.isfinite(candidate)) or reference == 0:
            return MISSING
        relative = (candidate - reference) / abs(reference)
        relative = relative if STEREO_COLUMNS[key].higher_is_better else -relative
        if abs(relative) < self.stereo_share:
            return UNCHANGED
        return BETTER if relative > 0 else WORSE

    def basis(self) -> str:
        """``6 val streets and 36 scans`` (each set of scans the intervals rest on)."""
        return self.stats.basis()

    def describe(self) -> str:
        level = self.stats.settings.level
        text = (f"\"better\" or \"worse\" only where the paired {100 * level:.0f} % interval of the difference "
                f"excludes 0 (for a rate: 100 %), otherwise \"{self.unresolved}\"; an interval is the street jackknife "
                f"t (each val street left out in turn, t with G - 1 df; {self.stats.basis()}), with the same streets "
                "left out of both sides")
        plan, models = self.inputs.plan, [m for m in self.inputs.roles.order(self.inputs.models)
                                          if m not in self.inputs.roles.references]
        if any(len(plan.of(m)) > 1 for m in models):
            text += ("; with several training seeds a number is the mean over them and its interval adds the variance "
                     "between seeds (Banerjee's combination, t with k - 1 df)")
        margins = "; ".join(f"{METRICS[k].label} {m.text()}" for k, m in sorted(self.families.margins.items()))
        return (text + f"; accuracy by non-inferiority at the declared margins ({margins}): non-inferior where the "
                "whole interval lies above the margin, inferior below it, else inconclusive; the primary and "
                "secondary families are Holm-adjusted; a stereo diagnostic changes when it moves by at least "
                f"{100 * self.stereo_share:.0f} % of its clean value (a description: stereo has no per-scan states)")

    def facts(self) -> dict:
        return {"rule": "paired street-jackknife t", "level": self.stats.settings.level,
                "training_seeds": {m: list(self.inputs.plan.of(m)) for m in self.inputs.roles.order(self.inputs.models)
                                   if m not in self.inputs.roles.references},
                "stereo_share": self.stereo_share, **self.families.facts()}

    def differences(self) -> list[dict]:
        """Every difference judged so far, in a stable order, with its family (and adjusted verdict where declared)."""
        families = self.families_of_tests()
        return [families.annotate(d) for _, d in sorted(self._asked.items())]


MEAN_CONDITION = "mean"
"""The condition name of a quantity averaged over the corrupted conditions (the robustness claim's mean)."""


def corrupted_conditions(inputs: ReportInputs, models: Sequence[str] = (BASELINE, PROPOSED)) -> list[str]:
    """The corrupted conditions where every model of ``models`` has a run and a clean run."""
    if not all((m, CLEAN) in inputs.runs for m in models):
        return []
    return [c for c in condition_order(inputs.conditions) if c != CLEAN and all((m, c) in inputs.runs for m in models)]


def claim_tests(judge: Judge, condition: str, candidate: str = PROPOSED, reference: str = BASELINE) -> list[Difference]:
    """The paper's claim at ``condition``: the reliability columns (two-sided) and accuracy (non-inferiority)."""
    pair = ((reference, condition), (candidate, condition))
    found = [judge.difference(compare(judge.stats.inputs, m, *pair)) for m in RELIABILITY_COLUMNS]
    found += [judge.non_inferiority(compare(judge.stats.inputs, m, *pair)) for m in ACCURACY_METRICS]
    return [d for d in found if d is not None]


def declared_tests(judge: BootstrapJudge) -> dict[str, list[Difference]]:
    """The tests of the primary and secondary families for the runs found (``reliocc.report.families``)."""
    inputs = judge.stats.inputs
    primary = claim_tests(judge, CLEAN) if all((m, CLEAN) in inputs.runs for m in (BASELINE, PROPOSED)) else []
    secondary: list[Difference] = []
    conditions = corrupted_conditions(inputs)
    if CLAIM in judge.families.secondary:
        for condition in conditions:
            secondary += claim_tests(judge, condition)
    if ROBUSTNESS in judge.families.secondary and conditions:
        for metric in CLAIM_METRICS:
            found = [judge.drops_difference(c, metric) for c in conditions]
            found.append(judge.mean_drops_difference(conditions, metric))
            secondary += [d for d in found if d is not None]
    return {PRIMARY: primary, SECONDARY: secondary}


def accuracy_moved(judge: Judge, comparison: Comparison) -> bool | None:
    """Whether accuracy moved, resolved in either direction (judged better or worse); None when missing."""
    verdict = judge.verdict(comparison)
    return None if verdict == MISSING else verdict in (BETTER, WORSE)
