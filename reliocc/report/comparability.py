"""Whether two runs rank the same errors: each run's argmax against its base's, measured from the data.

PRR, AUROC, FPR95 and E-AURC (``catalog.ERROR_SET_METRICS``) rank a run's own wrong voxels against its right ones,
so two runs are compared on them over one error set only when their argmax is the same. What is measured, per
(model, condition), against the run whose predictions it re-scores or the baseline:

- an offline calibrator (a metrics file with ``run.calibrator``; its base ``run.base_model``, else the baseline)
  whose confusion differs from its base's under the same condition and training seed has **changed the argmax**
  (``CHANGED``): its error-set metrics are shown with :data:`catalog.NOT_COMPARABLE_MARK` and never bold, ranked or
  compared, since a calibrator can raise PRR by changing which voxels are wrong rather than by ranking them better
  (MetaC: the voxels it rejects become empty). The reason shown is the catalog's for a method listed in
  ``catalog.PRR_NOT_COMPARABLE`` (MetaC), else the measured accuracy change;
- a calibrator whose confusion is its base's (TempS, DeptS, ReliOcc offline without affine: a positive temperature
  keeps the argmax) **keeps it** (``KEPT``): compared;
- another network than the baseline (online methods, external models: ``OTHER_NETWORK`` when its confusion differs
  from the baseline's): compared as the paper's Table 2 does (each PRR is normalised by its own random and oracle
  rejection), marked :data:`catalog.OTHER_NETWORK_MARK`: its error set is its own;
- the baseline itself (``BASE``) and the trivial references (``REFERENCE``) carry no mark.

Evidence, strongest first: the per-scan confusion matrices of both runs' states (equal per scan, or not); without
usable states, the metrics files' IoU, mIoU, precision, recall and per-class IoU (bit-identical, or not). Equal
confusion is necessary for an equal argmax, not sufficient (two voxels could swap their errors): ``KEPT`` means
"consistent with the same argmax", ``CHANGED`` is proven. Where neither run has a file to compare
(``UNKNOWN``), a method of ``catalog.PRR_NOT_COMPARABLE`` is taken as changed (its design says so).
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass

from reliocc.report.catalog import (
    BASELINE,
    ERROR_SET_METRICS,
    NOT_COMPARABLE_MARK,
    OTHER_NETWORK_MARK,
    PRR_NOT_COMPARABLE,
    display_name,
)
from reliocc.report.inputs import ReportInputs, RunRecord

BASE = "base"
KEPT = "kept"
CHANGED = "changed"
OTHER_NETWORK = "other network"
REFERENCE = "reference"
UNKNOWN = "unknown"

STATES_EVIDENCE = "per-scan confusion of the states"
FILE_EVIDENCE = "IoU, mIoU, precision, recall and per-class IoU of the metrics files"
DESIGN_EVIDENCE = "the method's design (catalog.PRR_NOT_COMPARABLE): nothing to measure"
ACCURACY_KEYS = ("iou", "miou", "precision", "recall")

Digests = Callable[[tuple[str, str]], Mapping[int | None, str] | None]
"""(model, condition) -> training seed -> digest of its per-scan confusion (``Stats.confusion_digests``), None
without usable states."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ArgmaxStatus:
    """One run's argmax against its base's: ``status`` (BASE, KEPT, CHANGED, OTHER_NETWORK, REFERENCE, UNKNOWN),
    the run it was measured against, the evidence and, for a change, what differs."""

    model: str
    condition: str
    base: str | None
    status: str
    evidence: str = ""
    detail: str = ""

    @property
    def comparable(self) -> bool:
        """Whether its error-set metrics are compared with other runs' (False only for a changed calibrator)."""
        return self.status != CHANGED

    @property
    def mark(self) -> str:
        return {CHANGED: NOT_COMPARABLE_MARK, OTHER_NETWORK: OTHER_NETWORK_MARK}.get(self.status, "")

    @property
    def reason(self) -> str:
        """Why its error-set metrics are marked (empty when they are not)."""
        name = display_name(self.model).removeprefix("+ ")
        if self.status == CHANGED:
            why = PRR_NOT_COMPARABLE.get(self.model)
            if why:
                return why
            return (f"{name}'s argmax differs from {display_name(self.base or BASELINE).removeprefix('+ ')}'s, whose "
                    f"predictions it calibrates ({self.detail}): its PRR, AUROC, FPR95 and E-AURC rank another error "
                    "set and are not compared")
        if self.status == OTHER_NETWORK:
            return (f"{name} is another network than the baseline ({self.detail}): its PRR, AUROC, FPR95 and E-AURC "
                    "rank its own errors; compared as the paper does, over different error sets")
        return ""

    def as_dict(self) -> dict:
        out = {"base": self.base, "status": self.status, "evidence": self.evidence}
        if self.detail:
            out["detail"] = self.detail
        return out


def _accuracy_of(record: RunRecord) -> tuple:
    """The accuracy fingerprint of a metrics file: exact floats, equal exactly when computed from one confusion."""
    per_class = record.metrics.get("per_class_iou")
    return (*(record.value(k) for k in ACCURACY_KEYS),
            tuple(sorted(per_class.items())) if isinstance(per_class, dict) else None)


def _same_accuracy(a: tuple, b: tuple) -> bool:
    return all((x == y) or (isinstance(x, float) and isinstance(y, float) and math.isnan(x) and math.isnan(y))
               for x, y in zip(a, b))


def _pct(value: float) -> str:
    return f"{100 * value:.2f} %" if math.isfinite(value) else "\u2013"


def _base_of(inputs: ReportInputs, model: str, records: Mapping[int | None, RunRecord]) -> tuple[str | None, bool]:
    """(the run whose predictions ``model`` re-scores or is compared with, whether ``model`` is a calibrator)."""
    for record in records.values():
        if record.run.get("calibrator"):
            base = record.run.get("base_model")
            return (base if isinstance(base, str) and base else BASELINE), True
    if model in inputs.roles.offline:
        return BASELINE, True
    return BASELINE, False


class ArgmaxChecks:
    """The :class:`ArgmaxStatus` of every (model, condition) of ``inputs``, measured on first use."""

    def __init__(self, inputs: ReportInputs, digests: Digests | None = None) -> None:
        self.inputs = inputs
        self._digests = digests or (lambda run: None)
        self._status: dict[tuple[str, str], ArgmaxStatus] = {}

    def status(self, model: str, condition: str) -> ArgmaxStatus:
        run = (model, condition)
        if run not in self._status:
            self._status[run] = self._measure(model, condition)
        return self._status[run]

    def comparable(self, model: str, metric: str, condition: str) -> bool:
        """False for an error-set metric of a run whose argmax changed from its base's."""
        return metric not in ERROR_SET_METRICS or self.status(model, condition).comparable

    def mark(self, model: str, metric: str, condition: str) -> str:
        """The mark after ``metric`` of ``model`` under ``condition`` (empty for the other metrics)."""
        return self.status(model, condition).mark if metric in ERROR_SET_METRICS else ""

    def pair(self, a: tuple[str, str], b: tuple[str, str], metric: str) -> dict | None:
        """For a comparison of two models on an error-set metric: ``{"error_sets": "same" | "differ", "comparable"}``;
        None for another metric or the same model (e.g. corrupted against clean)."""
        if metric not in ERROR_SET_METRICS or a[0] == b[0]:
            return None
        first, second = self.status(*a), self.status(*b)
        same = {first.status, second.status} <= {BASE, KEPT}
        return {"error_sets": "same" if same else "differ", "comparable": first.comparable and second.comparable}

    def as_dict(self) -> dict:
        """model -> condition -> status of every run of ``inputs`` (what ``summary.json`` holds as ``argmax``)."""
        out: dict = {}
        for model, condition in sorted(self.inputs.runs):
            out.setdefault(model, {})[condition] = self.status(model, condition).as_dict()
        return out

    # ---------------------------------------------------------------- measuring
    def _measure(self, model: str, condition: str) -> ArgmaxStatus:
        inputs = self.inputs
        if model in inputs.roles.references:
            return ArgmaxStatus(model=model, condition=condition, base=None, status=REFERENCE)
        if model == BASELINE:
            return ArgmaxStatus(model=model, condition=condition, base=None, status=BASE)
        records = inputs.seed_runs.get((model, condition), {})
        base, calibrator = _base_of(inputs, model, records)
        base_records = inputs.seed_runs.get((base, condition), {})
        found = self._compare((model, condition), (base, condition), records, base_records)
        if found is None:
            if model in PRR_NOT_COMPARABLE:
                return ArgmaxStatus(model=model, condition=condition, base=base, status=CHANGED, evidence=DESIGN_EVIDENCE)
            return ArgmaxStatus(model=model, condition=condition, base=base, status=UNKNOWN)
        same, evidence, detail = found
        if same:
            return ArgmaxStatus(model=model, condition=condition, base=base, status=KEPT, evidence=evidence)
        return ArgmaxStatus(model=model, condition=condition, base=base, evidence=evidence, detail=detail,
                            status=CHANGED if calibrator else OTHER_NETWORK)

    def _compare(self, run: tuple[str, str], base: tuple[str, str], records: Mapping, base_records: Mapping):
        """(same confusion under every seed both have, evidence, what differs) or None when there is nothing to
        compare. Seeds are paired by number (a calibrator of seed k re-scores the baseline of seed k); without a
        common seed, a side with one file (a model without seed) stands for every seed of the other."""
        if not records or not base_records:
            return None
        common = sorted(set(records) & set(base_records), key=lambda k: -1 if k is None else k)
        if common:
            seeds = [(k, k) for k in common]
        elif len(base_records) == 1:
            seeds = [(k, next(iter(base_records))) for k in records]
        elif len(records) == 1:
            seeds = [(next(iter(records)), k) for k in base_records]
        else:
            return None
        digests, base_digests = self._digests(run), self._digests(base)
        by_states = all(digests is not None and base_digests is not None and a in digests and b in base_digests
                        for a, b in seeds)
        for a, b in seeds:
            same = (digests[a] == base_digests[b]) if by_states else _same_accuracy(_accuracy_of(records[a]),
                                                                                    _accuracy_of(base_records[b]))
            if not same:
                mine, theirs = records[a], base_records[b]
                seed = "" if a is None else f", seed {a}"
                detail = (f"IoU {_pct(mine.value('iou'))} vs {_pct(theirs.value('iou'))}, mIoU {_pct(mine.value('miou'))} "
                          f"vs {_pct(theirs.value('miou'))} under `{run[1]}`{seed}")
                return False, STATES_EVIDENCE if by_states else FILE_EVIDENCE, detail
        return True, STATES_EVIDENCE if by_states else FILE_EVIDENCE, ""
