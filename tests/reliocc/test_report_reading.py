"""The honest reading says plainly whether the paper's claim held, from the numbers alone, with every verdict
taken from one swappable judge (here test judges; the bootstrap judge on real states is in test_report_intervals)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path

import pytest

from reliocc.metrics.bootstrap import Interval, verdict
from reliocc.report.catalog import METRICS
from reliocc.report.estimates import NOT_RESOLVED, Difference
from reliocc.report.inputs import ReportInputs, RunRecord
from reliocc.report.intervals import Stats
from reliocc.report.reading import FALLS_BACK, HOLDS, NOT_ABOVE, TOWARD, check_claim, honest_reading, prior_status
from reliocc.report.verdicts import (
    BETTER,
    MISSING,
    UNCHANGED,
    WORSE,
    BootstrapJudge,
    Comparison,
    accuracy_moved,
)
from tests.reliocc.report_specimen import SPECIMEN_ROLES

BASE = {"miou": 0.20, "iou": 0.40, "prr_sem": 0.40, "ece_sem": 0.06, "prr_geo": 0.35, "ece_geo": 0.05}


@dataclass(slots=True, kw_only=True)
class WidthJudge(BootstrapJudge):
    """A test judge: the bootstrap judge, except that every difference gets the interval change ±
    ``half_width`` (a stand-in for the bootstrap's), judged with ``metrics.bootstrap.verdict``."""

    stats: Stats = field(default_factory=lambda: Stats(ReportInputs()))
    half_width: float = 0.005

    def difference(self, comparison: Comparison) -> Difference | None:
        if not comparison.defined:
            return None
        change, higher = comparison.change, METRICS[comparison.metric].higher_is_better
        low, high = change - self.half_width, change + self.half_width
        return Difference(candidate=comparison.candidate, reference=comparison.reference, metric=comparison.metric,
                          kind="difference", value=change, low=low, high=high, seeds=1, t_low=math.nan,
                          t_high=math.nan, verdict=verdict(Interval(change, low, high), higher))

    def describe(self) -> str:
        return f"every interval is the change \u00b1 {100 * self.half_width:.1f} pp (test judge)"

    def facts(self) -> dict:
        return {"rule": "width", "half_width": self.half_width}


JUDGE = WidthJudge()


def inputs_of(runs: dict[tuple[str, str], dict], stereo: dict[str, tuple[float, float, float]] | None = None) -> ReportInputs:
    """Runs from metric dicts; ``stereo``: condition -> (within_5pct, coverage, median_relative_error)."""
    inputs = ReportInputs(roles=SPECIMEN_ROLES)
    for (model, condition), metrics in runs.items():
        inputs.runs[(model, condition)] = RunRecord(
            model=model, condition=condition, metrics=dict(metrics), run={}, path=Path("x.json")
        )
    for condition, (within, coverage, error) in (stereo or {}).items():
        inputs.stereo[condition] = {"condition": condition, "total": {
            "within_5pct": within, "coverage": coverage, "median_relative_error": error, "pixels": 100}}
    return inputs


def better(**changes: float) -> dict:
    out = dict(BASE, prr_sem=0.45, ece_sem=0.03, prr_geo=0.42, ece_geo=0.03)
    out.update(changes)
    return out


def comparison(metric: str, reference: float, candidate: float) -> Comparison:
    return Comparison(metric=metric, reference=("baseline", "clean"), candidate=("reliocc", "clean"),
                      reference_value=reference, candidate_value=candidate)


def test_width_judge_verdicts_follow_direction_and_interval() -> None:
    assert JUDGE.verdict(comparison("prr_sem", 0.4, 0.5)) == BETTER
    assert JUDGE.verdict(comparison("ece_sem", 0.04, 0.05)) == WORSE
    assert JUDGE.verdict(comparison("ece_sem", 0.04, 0.0405)) == NOT_RESOLVED
    assert JUDGE.verdict(comparison("ece_sem", math.nan, 0.05)) == MISSING
    assert JUDGE.accuracy_held(comparison("miou", 0.20, 0.197)) is True
    assert JUDGE.accuracy_held(comparison("miou", 0.20, 0.189)) is False
    assert JUDGE.accuracy_held(comparison("miou", 0.20, math.nan)) is None
    assert accuracy_moved(JUDGE, comparison("iou", 0.40, 0.415)) is True  # a resolved rise moves it too
    assert accuracy_moved(JUDGE, comparison("iou", 0.40, 0.403)) is False


def test_stereo_diagnostics_get_a_plain_description() -> None:
    judge = BootstrapJudge(stats=Stats(ReportInputs()))
    assert judge.stereo_verdict("within_5pct", 0.30, 0.28) == UNCHANGED  # 7 % of its clean value
    assert judge.stereo_verdict("within_5pct", 0.30, 0.02) == WORSE
    assert judge.stereo_verdict("median_relative_error", 0.05, 0.08) == WORSE  # lower is better
    assert judge.stereo_verdict("coverage", math.nan, 0.5) == MISSING
    assert judge.facts()["rule"] == "paired bootstrap" and "10 % of its clean value" in judge.describe()


def test_claim_holds_when_every_reliability_metric_improves() -> None:
    inputs = inputs_of({("baseline", "clean"): BASE, ("reliocc", "clean"): better(miou=0.197)})
    check = check_claim(inputs, "clean", judge=JUDGE)
    assert check.verdict == "holds" and check.accuracy_held
    text, facts = honest_reading(inputs, judge=JUDGE)
    assert "Clean data: the claim holds." in text
    assert "PRR_sem 40.00 → 45.00 % (+5.00 pp [+4.50, +5.50], better)" in text
    assert "mIoU 20.00 → 19.70 % (-0.30 pp [-0.80, +0.20], not resolved)" in text
    assert facts["conditions"]["clean"]["verdict"] == "holds" and facts["judge"] == JUDGE.facts()


def test_claim_fails_plainly_when_reliability_gets_worse() -> None:
    worse = dict(BASE, prr_sem=0.30, ece_sem=0.09, prr_geo=0.30, ece_geo=0.08)
    inputs = inputs_of({("baseline", "clean"): BASE, ("reliocc", "clean"): worse})
    text, facts = honest_reading(inputs, judge=JUDGE)
    assert "the claim does NOT hold" in text and facts["conditions"]["clean"]["verdict"] == "fails"
    assert "ECE_sem 6.00 → 9.00 % (+3.00 pp [+2.50, +3.50], worse)" in text


def test_accuracy_loss_beyond_tolerance_fails_the_claim() -> None:
    inputs = inputs_of({("baseline", "clean"): BASE, ("reliocc", "clean"): better(iou=0.38)})
    check = check_claim(inputs, "clean", judge=JUDGE)
    assert not check.accuracy_held and check.verdict == "fails"
    assert "IoU 40.00 → 38.00 % (-2.00 pp [-2.50, -1.50], worse): NOT held" in honest_reading(inputs, judge=JUDGE)[0]


def test_partial_improvement_and_corruption_table() -> None:
    runs = {("baseline", "clean"): BASE, ("reliocc", "clean"): better(ece_geo=0.07)}
    runs[("baseline", "fog-strong")] = BASE
    runs[("reliocc", "fog-strong")] = better()
    runs[("baseline", "rain-weak")] = BASE  # reliocc missing there: not judged
    text, facts = honest_reading(inputs_of(runs), judge=JUDGE)
    assert facts["conditions"]["clean"]["verdict"] == "partly"
    assert facts["conditions"]["fog-strong"]["verdict"] == "holds"
    assert facts["conditions"]["rain-weak"]["verdict"] == "missing"
    assert "of 1 corrupted conditions with both models, the claim holds in 1" in text
    assert ("| fog-strong | holds | +5.00 [+4.50, +5.50] | -3.00 [-3.50, -2.50] | +7.00 [+6.50, +7.50] | "
            "-2.00 [-2.50, -1.50] | +0.00 [-0.50, +0.50] | +0.00 [-0.50, +0.50] |") in text


def test_missing_models_cannot_be_judged() -> None:
    text, facts = honest_reading(inputs_of({("baseline", "clean"): BASE}), judge=JUDGE)
    assert "cannot be judged" in text and facts["conditions"]["clean"]["verdict"] == "missing"


@dataclass(frozen=True)
class Unresolved:
    """A stand-in for the coming bootstrap judge: nothing is resolved, accuracy always held."""

    unresolved: str = "not resolved"

    def verdict(self, comparison: Comparison) -> str:
        return self.unresolved if comparison.defined else MISSING

    def difference(self, comparison: Comparison) -> None:
        return None

    def accuracy_held(self, comparison: Comparison) -> bool | None:
        return True if comparison.defined else None

    def stereo_verdict(self, key: str, reference: float, candidate: float) -> str:
        return self.unresolved

    def describe(self) -> str:
        return "no interval excludes 0 (test judge)"

    def facts(self) -> dict:
        return {"rule": "test"}


def test_every_verdict_comes_from_the_judge() -> None:
    runs = {("baseline", "clean"): BASE, ("reliocc", "clean"): better(iou=0.30),
            ("baseline", "fog-strong"): dict(BASE, miou=0.10), ("reliocc", "fog-strong"): better(),
            ("temps", "clean"): dict(BASE, ece_sem=0.01), ("prior", "clean"): dict(BASE, miou=0.05, iou=0.2)}
    text, facts = honest_reading(inputs_of(runs), judge=Unresolved())
    assert set(facts["conditions"]["clean"]["verdicts"].values()) == {"not resolved"}
    assert facts["conditions"]["clean"]["verdict"] == "fails"  # nothing better
    assert "better)" not in text and "worse)" not in text
    assert "no interval excludes 0 (test judge)" in text
    assert facts["offline"]["raised_ece_sem"] == [] and "ECE_sem change not resolved with: TempS" in text
    assert facts["corruption"]["conditions"]["fog-strong"]["reading"] == "accuracy held, stereo holds"
    assert "Sanity check FAILED" in text  # the baseline is not judged better than the prior


def test_offline_best_sanity_check_and_the_papers_table() -> None:
    runs = {
        ("baseline", "clean"): BASE,
        ("temps", "clean"): dict(BASE, ece_sem=0.02, prr_sem=0.41, ece_geo=0.03),
        ("metac", "clean"): dict(BASE, ece_sem=0.07, miou=0.15, prr_sem=0.39, ece_geo=0.04),
        ("depts", "clean"): dict(BASE, ece_sem=0.025, prr_sem=0.40, ece_geo=0.01),
        ("reliocc_cal", "clean"): dict(BASE, ece_sem=0.03, prr_sem=0.47, ece_geo=0.02),
        ("empty", "clean"): dict(BASE, miou=0.0, iou=0.0),
        ("prior", "clean"): dict(BASE, miou=0.25, iou=0.1),
    }
    text, facts = honest_reading(inputs_of(runs), judge=JUDGE)
    offline = facts["offline"]
    assert offline["best"]["ece_sem"] == "temps" and offline["best"]["prr_sem"] == "reliocc_cal"
    assert offline["raised_ece_sem"] == ["metac"] and offline["accuracy_changed"] == ["metac"]
    assert "ranks 3 of 4 by ECE_sem and 1 of 4 by PRR_sem" in text
    assert "Sanity check FAILED" in text and "mIoU 20.00 vs 25.00 %" in text
    # the paper's best of the same four calibrators: ECE_geo DeptS in both frameworks, ECE_sem ReliOcc
    assert offline["paper"]["ece_geo"] == {"here": "depts", "paper": {"VoxFormer": "depts", "SGN": "depts"}}
    assert "ECE_geo: here DeptS, the paper DeptS (VoxFormer and SGN): agrees" in text
    assert "ECE_sem: here TempS, the paper ReliOcc (offline) (VoxFormer and SGN): differs" in text
    assert "as the paper reports" not in text


def effects_runs() -> tuple[dict, dict]:
    runs = {("baseline", "clean"): BASE, ("reliocc", "clean"): better(),
            ("baseline", "frame_drop-strong"): dict(BASE, miou=0.17, iou=0.30),
            ("baseline", "fog-strong"): dict(BASE, miou=0.198, iou=0.399),
            ("baseline", "rain-strong"): dict(BASE, miou=0.18, iou=0.39),
            ("prior", "clean"): dict(BASE, miou=0.10, iou=0.25)}
    stereo = {"clean": (0.35, 0.70, 0.05), "frame_drop-strong": (0.02, 0.05, 0.07),
              "fog-strong": (0.34, 0.69, 0.052), "rain-strong": (0.345, 0.69, 0.05)}
    return runs, stereo


def test_the_worst_corruption_and_whether_depth_or_appearance_is_lost() -> None:
    runs, stereo = effects_runs()
    text, facts = honest_reading(inputs_of(runs, stereo), judge=JUDGE)
    block = facts["corruption"]
    assert block["worst"] == {"miou": "frame_drop-strong", "iou": "frame_drop-strong"}
    assert block["conditions"]["frame_drop-strong"]["reading"].startswith("depth lost")
    assert block["conditions"]["rain-strong"]["reading"].startswith("appearance lost")  # stereo holds, mIoU -2 pp
    assert ("the largest mIoU drop is under `frame_drop-strong`: mIoU 20.00 → 17.00 % (-3.00 pp [-3.50, -2.50], "
            "worse, NOT held)") in text
    assert "stereo at 2.00 % within 5 % (clean 35.00 %) and 5.00 % coverage (clean 70.00 %)" in text
    assert ("| rain-strong | -2.00 [-2.50, -1.50] | -1.00 [-1.50, -0.50] | 34.50 | 69.00 | appearance lost (stereo "
            "holds, accuracy falls) |") in text


def test_a_strong_corruption_that_leaves_miou_held_is_explained_by_stereo() -> None:
    runs, stereo = effects_runs()
    text, facts = honest_reading(inputs_of(runs, stereo), judge=JUDGE)
    assert ("`fog-strong` moves mIoU by only -0.20 pp [-0.70, +0.30] (not resolved): it leaves stereo at 34.00 % "
            "within 5 % (clean 35.00 %) and 69.00 % coverage (clean 70.00 %).") in text
    assert "`rain-strong` moves" not in text  # -2 pp is not held
    del stereo["fog-strong"]
    text, _ = honest_reading(inputs_of(runs, stereo), judge=JUDGE)
    assert ("`fog-strong` moves mIoU by only -0.20 pp [-0.70, +0.30] (not resolved); it has no stereo diagnostics "
            "to say why.") in text


def test_black_frames_fall_back_to_the_prior() -> None:
    runs = {("baseline", "clean"): BASE, ("mcd", "clean"): dict(BASE, iou=0.20),
            ("baseline", "frame_drop-strong"): dict(BASE, miou=0.11, iou=0.26),
            ("baseline", "rain-weak"): dict(BASE, miou=0.18, iou=0.3995),
            ("mcd", "frame_drop-strong"): dict(BASE, iou=0.15),
            ("prior", "clean"): dict(BASE, miou=0.10, iou=0.25)}  # the prior's clean run stands for every condition
    inputs = inputs_of(runs)
    status, kept = prior_status(inputs, "baseline", "frame_drop-strong", "miou", JUDGE)
    assert status == FALLS_BACK and kept == pytest.approx(0.1)
    assert prior_status(inputs, "baseline", "rain-weak", "miou", JUDGE) == (TOWARD, pytest.approx(0.8))
    assert prior_status(inputs, "baseline", "rain-weak", "iou", JUDGE)[0] == HOLDS
    assert prior_status(inputs, "mcd", "frame_drop-strong", "iou", JUDGE)[0] == FALLS_BACK  # below, and further
    assert prior_status(inputs, "mcd", "frame_drop-strong", "miou", JUDGE)[0] == HOLDS
    assert prior_status(inputs, "mcd", "rain-weak", "iou", JUDGE)[0] == MISSING
    text, facts = honest_reading(inputs, judge=JUDGE)
    assert facts["prior"]["frame_drop-strong"]["baseline"]["miou"]["status"] == FALLS_BACK
    assert ("| frame_drop-strong | `baseline` (mIoU 11.00 %, IoU 26.00 %); `mcd` (IoU 15.00 %) | 0 of 2 | 10 % / 7 % | "
            "100 % / – |") in text  # mcd's IoU has no clean lead to keep
    assert "Not above the prior even on clean: `mcd` (IoU)." in text
    assert "| rain-weak | – | 1 of 1 | 80 % / 100 % | – |" in text  # mcd has no rain-weak run
    inputs.runs.pop(("baseline", "clean"))
    assert prior_status(inputs, "baseline", "rain-weak", "miou", JUDGE)[0] == MISSING
    assert NOT_ABOVE == prior_status(inputs_of({**runs, ("mcd", "rain-weak"): dict(BASE, iou=0.20)}),
                                     "mcd", "rain-weak", "iou", JUDGE)[0]


def test_resilience_ranges_are_scoped_to_their_metric() -> None:
    runs = {("baseline", "clean"): BASE, ("reliocc", "clean"): BASE,
            ("baseline", "fog-weak"): dict(BASE, iou=0.384, prr_geo=0.28),
            ("reliocc", "fog-weak"): dict(BASE, iou=0.404, prr_geo=0.35)}
    text, facts = honest_reading(inputs_of(runs), judge=JUDGE)
    assert facts["resilience_ranges"]["iou"] == pytest.approx([0.96, 1.01])
    assert facts["resilience_ranges"]["prr_geo"] == pytest.approx([0.8, 1.0])
    assert "IoU 96.0–101.0 %" in text and "PRR_geo 80.0–100.0 %" in text and "mIoU 100.0–100.0 %" in text
    assert "for every model" not in text
