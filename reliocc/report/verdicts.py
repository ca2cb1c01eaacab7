"""Verdicts: whether one run is better than another on a metric, in one place with one interface.

Every judgement of the report (the reading's "better"/"worse", "accuracy held", "stereo falls")
goes through a :class:`Judge`, so the rule can be swapped without touching the reading:
:class:`BootstrapJudge` decides from paired bootstrap intervals ("better"/"worse" only where the
interval of the difference excludes 0, else "not resolved"; no fixed thresholds).

A :class:`Comparison` names both runs as (model, condition), so a judge may look up more than the two
point values (per-sample statistics, intervals). Values are fractions as in the metrics files.
Verdict words: :data:`BETTER`, :data:`WORSE`, :data:`MISSING`, or the judge's own word for "no resolved
change" (:attr:`Judge.unresolved`); the reading treats every word but better/worse/missing alike.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Protocol

from reliocc.report.catalog import METRICS, STEREO_COLUMNS
from reliocc.report.estimates import BETTER, NOT_RESOLVED, WORSE, Difference
from reliocc.report.intervals import Stats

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


class Judge(Protocol):
    """The rule behind every verdict of the report."""

    unresolved: str
    """Verdict word for a change the rule does not resolve ("unchanged", "not resolved")."""

    def verdict(self, comparison: Comparison) -> str:
        """BETTER, WORSE, MISSING or :attr:`unresolved` for the candidate against the reference."""
        ...

    def difference(self, comparison: Comparison) -> Difference | None:
        """The difference behind the verdict, with its interval (None when missing)."""
        ...

    def accuracy_held(self, comparison: Comparison) -> bool | None:
        """Whether the candidate's accuracy (mIoU or IoU) is not resolved below the reference's; None when missing."""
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


@dataclass(slots=True, kw_only=True)
class BootstrapJudge:
    """Verdicts from paired bootstrap intervals (``reliocc.report.intervals.Stats``): "better" / "worse" only
    where the interval of the difference excludes 0 (with several training seeds, and the seed-level
    t-interval of the per-seed differences too), otherwise "not resolved"; accuracy is held unless its
    drop is resolved ("worse"). Every difference judged is kept (:meth:`differences`) for ``summary.json``.

    Stereo diagnostics have no per-scan states, so they get a plain description, not a test: one
    changes when it moves by at least ``stereo_share`` of its clean value."""

    stats: Stats
    stereo_share: float = 0.1
    unresolved: str = NOT_RESOLVED
    _asked: dict = field(default_factory=dict)

    def difference(self, comparison: Comparison) -> Difference | None:
        if not comparison.defined:
            return None
        key = (comparison.candidate, comparison.reference, comparison.metric)
        if key not in self._asked:
            self._asked[key] = self.stats.difference(*key)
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

    def accuracy_held(self, comparison: Comparison) -> bool | None:
        verdict = self.verdict(comparison)
        return None if verdict == MISSING else verdict != WORSE

    def stereo_verdict(self, key: str, reference: float, candidate: float) -> str:
        if not (math.isfinite(reference) and math.isfinite(candidate)) or reference == 0:
            return MISSING
        relative = (candidate - reference) / abs(reference)
        relative = relative if STEREO_COLUMNS[key].higher_is_better else -relative
        if abs(relative) < self.stereo_share:
            return UNCHANGED
        return BETTER if relative > 0 else WORSE

    def basis(self) -> str:
        """``3 val streets and 36 scans`` (each set of scans the intervals rest on)."""
        sets = self.stats.scan_sets()
        if not sets:
            return "no per-scan states (no intervals)"
        return " / ".join(f"{s['streets']} val street{'s' if s['streets'] != 1 else ''} and {s['scans']} scans"
                          for s in sets)

    def describe(self) -> str:
        settings, seeds = self.stats.settings, self.stats.inputs.seeds
        text = (f"\"better\" or \"worse\" only where the paired {100 * settings.level:.0f} % bootstrap interval of "
                f"the difference excludes 0 (for a rate: 100 %), otherwise \"{self.unresolved}\"; the bootstrap "
                f"resamples whole val streets, then scans within them ({settings.replicates} replicates, seed "
                f"{settings.seed}; {self.stats.basis()}), with the same resampled scans for both sides")
        if len(seeds) > 1:
            text += (f"; with {len(seeds)} training seeds the number is the mean over seeds, and a verdict also "
                     f"needs the seed-level t-interval of the per-seed differences to exclude 0")
        return (text + "; accuracy (mIoU, IoU) is held unless its drop is resolved (worse); a stereo diagnostic "
                f"changes when it moves by at least {100 * self.stereo_share:.0f} % of its clean value (a "
                "description: stereo has no per-scan states)")

    def facts(self) -> dict:
        settings = self.stats.settings
        return {"rule": "paired bootstrap", "replicates": settings.replicates, "seed": settings.seed,
                "level": settings.level, "training_seeds": list(self.stats.inputs.seeds), "stereo_share": self.stereo_share}

    def differences(self) -> list[dict]:
        """Every difference judged so far, in a stable order."""
        return [d.as_dict() for _, d in sorted(self._asked.items())]


def accuracy_moved(judge: Judge, comparison: Comparison) -> bool | None:
    """Whether accuracy moved, resolved in either direction (judged better or worse); None when missing."""
    verdict = judge.verdict(comparison)
    return None if verdict == MISSING else verdict in (BETTER, WORSE)
