"""The honest reading says plainly whether the paper's claim held, from the numbers alone, with every verdict
taken from one swappable judge (here a test judge whose every interval is the point ± a half-width; the
street-jackknife judge on real states is in test_report_intervals and test_report_claims)."""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import pytest

from reliocc.metrics.bootstrap import Interval, verdict
from reliocc.report.catalog import METRICS
from reliocc.report.estimates import NOT_RESOLVED, Difference, Quantity
from reliocc.report.inputs import ReportInputs, RunRecord
from reliocc.report.intervals import Stats
from reliocc.report.reading import (
    FALLS_BACK,
    HOLDS,
    KEEPS_UNDER_HALF,
    NOT_ABOVE,
    TOWARD,
    check_claim,
    honest_reading,
    prior_status,
)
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
    """A test judge: the street-jackknife judge, except that every quantity gets the interval point ±
    ``half_width`` (a stand-in for the real one), judged with ``metrics.bootstrap.verdict``; p is 1e-4 where the
    interval excludes the null, else 0.5 (so Holm keeps what is resolved in families of up to 500 tests)."""

    half_width: float = 0.005

    def judged(self, quantity: Quantity, metric: str, *, null: float = 0.0, candidate=("", ""), reference=("", ""),
               kind: str = "difference") -> Difference:
        value = quantity.point
        low, high = value - self.half_width, value + self.half_width
        found = verdict(Interval(value, low, high), METRICS[metric].higher_is_better, null=null)
        return Difference(candidate=candidate, reference=reference, metric=metric, kind=kind, value=value,
                          low=low, high=high, verdict=found, p=0.5 if found == NOT_RESOLVED else 1e-4, null=null)

    def describe(self) -> str:
        return f"every interval is the change \u00b1 {100 * self.half_width:.1f} pp (test judge)"

    def facts(self) -> dict:
        return {"rule": "width", "half_width": self.half_width}


class Unresolved(WidthJudge):
    """A test judge that resolves nothing: every interval undefined."""

    def judged(self, quantity: Quantity, metric: str, *, null: float = 0.0, candidate=("", ""), reference=("", ""),
               kind: str = "difference") -> Difference:
        return Difference(candidate=candidate, reference=reference, metric=metric, kind=kind, value=quantity.point,
                          low=math.nan, high=math.nan, verdict=NOT_RESOLVED, null=null)

    def stereo_verdict(self, key: str, reference: float, candidate: float) -> str:
        return self.unresolved

    def describe(self) -> str:
        return "no interval excludes 0 (test judge)"


def judge_of(inputs: ReportInputs, kind=WidthJudge, **settings) -> WidthJudge:
    return kind(stats=Stats(inputs), **settings)


def read(inputs: ReportInputs, **settings) -> tuple[str, dict]:
    return honest_reading(inputs, judge=judge_of(inputs, **settings))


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


def pair(metric: str, reference: float, candidate: float) -> tuple[WidthJudge, Comparison]:
    """A judge over baseline and ReliOcc on clean with these values of ``metric``, and their comparison."""
    inputs = inputs_of({("baseline", "clean"): {metric: reference}, ("reliocc", "clean"): {metric: candidate}})
    return judge_of(inputs), Comparison(metric=metric, reference=("baseline", "clean"), candidate=("reliocc", "clean"),
                                        reference_value=reference, candidate_value=candidate)


def test_width_judge_verdicts_follow_direction_and_interval() -> None:
    assert (lambda j, c: j.verdict(c))(*pair("prr_sem", 0.4, 0.5)) == BETTER
    assert (lambda j, c: j.verdict(c))(*pair("ece_sem", 0.04, 0.05)) == WORSE
    assert (lambda j, c: j.verdict(c))(*pair("ece_sem", 0.04, 0.0405)) == NOT_RESOLVED
    assert (lambda j, c: j.verdict(c))(*pair("ece_sem", math.nan, 0.05)) == MISSING
    assert (lambda j, c: j.accuracy_held(c))(*pair("iou", 0.40, 0.399)) is True  # -0.1 +- 0.5 pp, above -0.7
    assert (lambda j, c: j.accuracy_held(c))(*pair("iou", 0.40, 0.385)) is False  # -1.5 +- 0.5: below -0.7
    assert (lambda j, c: j.accuracy_held(c))(*pair("iou", 0.40, 0.394)) is None  # -0.6 +- 0.5: inconclusive
    assert (lambda j, c: j.accuracy_held(c))(*pair("iou", 0.40, math.nan)) is None
    assert accuracy_moved(*pair("iou", 0.40, 0.415)) is True  # a resolved rise moves it too
    assert accuracy_moved(*pair("iou", 0.40, 0.403)) is False


def test_non_inferiority_has_three_verdicts_on_both_scales() -> None:
    for candidate, expected in ((0.399, "non-inferior"), (0.394, "inconclusive"), (0.385, "inferior")):
        judge, c = pair("iou", 0.40, candidate)  # absolute margin 0.7 pp
        found = judge.non_inferiority(c)
        assert (found.kind, found.null, found.verdict) == ("non-inferiority", -0.007, expected)
        assert found.value == pytest.approx(candidate - 0.40)
    # relative margin 5 %: mIoU 0.20 -> candidate, relative change candidate / 0.20 - 1 +- 0.005
    for candidate, expected in ((0.196, "non-inferior"), (0.1895, "inconclusive"), (0.185, "inferior")):
        judge, c = pair("miou", 0.20, candidate)
        found = judge.non_inferiority(c)
        assert found.value == pytest.approx(candidate / 0.20 - 1) and found.null == -0.05 and found.verdict == expected
    judge, c = pair("prr_sem", 0.4, 0.5)
    assert judge.non_inferiority(c) is None  # no margin declared for PRR


def test_stereo_diagnostics_get_a_plain_description() -> None:
    judge = BootstrapJudge(stats=Stats(ReportInputs()))
    assert judge.stereo_verdict("within_5pct", 0.30, 0.28) == UNCHANGED  # 7 % of its clean value
    assert judge.stereo_verdict("within_5pct", 0.30, 0.02) == WORSE
    assert judge.stereo_verdict("median_relative_error", 0.05, 0.08) == WORSE  # lower is better
    assert judge.stereo_verdict("coverage", math.nan, 0.5) == MISSING
    assert judge.facts()["rule"] == "paired street-jackknife t" and "10 % of its clean value" in judge.describe()


def test_claim_holds_when_every_reliability_metric_improves_and_accuracy_is_non_inferior() -> None:
    inputs = inputs_of({("baseline", "clean"): BASE, ("reliocc", "clean"): better(miou=0.197)})
    judge = judge_of(inputs)
    check = check_claim(inputs, "clean", judge=judge)
    assert check.verdict == "holds" and check.accuracy_held and check.family == "primary"
    text, facts = honest_reading(inputs, judge=judge)
    assert "Clean data (primary family, Holm over its 6 tests): the claim holds." in text
    assert "PRR_sem 40.00 → 45.00 % (+5.00 pp [+4.50, +5.50], better)" in text
    assert ("mIoU 20.00 → 19.70 % (-0.30 pp [-0.80, +0.20]; -1.50 % [-2.00, -1.00] relative, margin -5.0 %: "
            "non-inferior)") in text
    assert facts["conditions"]["clean"]["verdict"] == "holds" and facts["judge"] == judge.facts()


def test_holm_can_unresolve_the_claim() -> None:
    """With p = 0.02 for every resolved test, Holm over the 6 primary tests (0.02 x 6 > 0.05) resolves none."""

    class Weak(WidthJudge):
        def judged(self, quantity, metric, **kw):
            found = WidthJudge.judged(self, quantity, metric, **kw)
            return Difference(**{**{f: getattr(found, f) for f in Difference.__dataclass_fields__},
                                 "p": 0.02 if found.verdict != NOT_RESOLVED else 0.5})

    inputs = inputs_of({("baseline", "clean"): BASE, ("reliocc", "clean"): better(miou=0.197)})
    judge = Weak(stats=Stats(inputs))
    check = check_claim(inputs, "clean", judge=judge)
    assert check.raw_verdict == "holds" and check.verdict == "fails"  # nothing better after adjustment
    assert set(check.adjusted.values()) == {"not resolved", "inconclusive"}
    text, _ = honest_reading(inputs, judge=judge)
    assert "the claim does NOT hold (before adjustment: holds)" in text
    assert "(+5.00 pp [+4.50, +5.50], better; Holm: not resolved)" in text


def test_claim_fails_plainly_when_reliability_gets_worse() -> None:
    worse = dict(BASE, prr_sem=0.30, ece_sem=0.09, prr_geo=0.30, ece_geo=0.08)
    text, facts = read(inputs_of({("baseline", "clean"): BASE, ("reliocc", "clean"): worse}))
    assert "the claim does NOT hold" in text and facts["conditions"]["clean"]["verdict"] == "fails"
    assert "ECE_sem 6.00 → 9.00 % (+3.00 pp [+2.50, +3.50], worse)" in text


def test_an_inferior_accuracy_fails_the_claim_and_an_inconclusive_one_holds_it_in_part() -> None:
    inputs = inputs_of({("baseline", "clean"): BASE, ("reliocc", "clean"): better(iou=0.38)})
    check = check_claim(inputs, "clean", judge=judge_of(inputs))
    assert not check.accuracy_held and check.verdict == "fails"
    assert "IoU 40.00 → 38.00 % (-2.00 pp [-2.50, -1.50]; margin -0.70 pp: inferior)" in read(inputs)[0]
    inputs = inputs_of({("baseline", "clean"): BASE, ("reliocc", "clean"): better(iou=0.394)})
    check = check_claim(inputs, "clean", judge=judge_of(inputs))
    assert check.accuracy_held and check.verdicts["iou"] == "inconclusive" and check.verdict == "partly"


def test_partial_improvement_and_corruption_table() -> None:
    runs = {("baseline", "clean"): BASE, ("reliocc", "clean"): better(ece_geo=0.07)}
    runs[("baseline", "fog-strong")] = BASE
    runs[("reliocc", "fog-strong")] = better()
    runs[("baseline", "rain-weak")] = BASE  # reliocc missing there: not judged
    text, facts = read(inputs_of(runs))
    assert facts["conditions"]["clean"]["verdict"] == "partly"
    assert facts["conditions"]["fog-strong"]["verdict"] == "holds"
    assert facts["conditions"]["fog-strong"]["family"] == "secondary"
    assert facts["conditions"]["rain-weak"]["verdict"] == "missing"
    assert "of 1 corrupted conditions with both models, it holds in 1" in text
    assert ("| fog-strong | holds | +5.00 [+4.50, +5.50] better | -3.00 [-3.50, -2.50] better | +7.00 [+6.50, +7.50] "
            "better | -2.00 [-2.50, -1.50] better | +0.00 [-0.50, +0.50] non-inferior | +0.00 [-0.50, +0.50] "
            "non-inferior |") in text
    # the robustness claim: ReliOcc's drop at fog-strong minus the baseline's (0 - 0 for the baseline)
    assert "**The robustness claim**" in text and "ECE_geo -4.00 [-4.50, -3.50] (degrades less)" in text


def test_missing_models_cannot_be_judged() -> None:
    text, facts = read(inputs_of({("baseline", "clean"): BASE}))
    assert "cannot be judged" in text and facts["conditions"]["clean"]["verdict"] == "missing"


def test_every_verdict_comes_from_the_judge() -> None:
    runs = {("baseline", "clean"): BASE, ("reliocc", "clean"): better(iou=0.30),
            ("baseline", "fog-strong"): dict(BASE, miou=0.10), ("reliocc", "fog-strong"): better(),
            ("temps", "clean"): dict(BASE, ece_sem=0.01), ("prior", "clean"): dict(BASE, miou=0.05, iou=0.2)}
    text, facts = read(inputs_of(runs), kind=Unresolved)
    assert set(facts["conditions"]["clean"]["verdicts"].values()) == {"not resolved", "inconclusive"}
    assert facts["conditions"]["clean"]["verdict"] == "fails"  # nothing better
    assert "better)" not in text and "worse)" not in text
    assert "no interval excludes 0 (test judge)" in text
    assert facts["offline"]["raised_ece_sem"] == [] and "ECE_sem change not resolved with: TempS" in text
    assert facts["corruption"]["conditions"]["fog-strong"]["reading"] == "accuracy held"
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
    text, facts = read(inputs_of(runs))
    offline = facts["offline"]
    assert offline["best"]["ece_sem"] == "temps" and offline["best"]["prr_sem"] == "reliocc_cal"
    assert offline["raised_ece_sem"] == ["metac"] and offline["accuracy_changed"] == ["metac"]
    assert "ranks 3 of 4 by ECE_sem and 1 of 3 by PRR_sem" in text  # MetaC's PRR is not ranked
    assert "Sanity check FAILED" in text and "mIoU 20.00 vs 25.00 %" in text
    # the paper's best of the same four calibrators: ECE_geo DeptS in both frameworks, ECE_sem ReliOcc
    assert offline["paper"]["ece_geo"] == {"here": "depts", "paper": {"VoxFormer": "depts", "SGN": "depts"}}
    assert "ECE_geo: here DeptS, the paper DeptS (VoxFormer and SGN): agrees" in text
    assert "ECE_sem: here TempS, the paper ReliOcc (offline) (VoxFormer and SGN): differs" in text
    assert "as the paper reports" not in text


def test_metac_prr_is_flagged_and_never_the_best() -> None:
    runs = {("baseline", "clean"): BASE, ("temps", "clean"): dict(BASE, prr_sem=0.41, prr_geo=0.36),
            ("metac", "clean"): dict(BASE, prr_sem=0.81, prr_geo=0.82, iou=0.23)}
    text, facts = read(inputs_of(runs))
    assert facts["offline"]["best"]["prr_sem"] == "temps" and facts["offline"]["prr_not_comparable"] == ["metac"]
    assert "MetaC's PRR (PRR_sem 81.00 %, PRR_geo 82.00 %) is left out of these bests: MetaC sends" in text


def effects_runs() -> tuple[dict, dict]:
    runs = {("baseline", "clean"): BASE, ("reliocc", "clean"): better(),
            ("baseline", "frame_drop-strong"): dict(BASE, miou=0.17, iou=0.30),
            ("baseline", "fog-strong"): dict(BASE, miou=0.198, iou=0.399),
            ("baseline", "rain-strong"): dict(BASE, miou=0.18, iou=0.39),
            ("prior", "clean"): dict(BASE, miou=0.10, iou=0.25)}
    stereo = {"clean": (0.35, 0.70, 0.05), "frame_drop-strong": (0.02, 0.05, 0.07),
              "fog-strong": (0.34, 0.69, 0.052), "rain-strong": (0.345, 0.69, 0.05)}
    return runs, stereo


def test_the_worst_corruption_and_its_untested_cause() -> None:
    runs, stereo = effects_runs()
    text, facts = read(inputs_of(runs, stereo))
    block = facts["corruption"]
    assert block["worst"] == {"miou": "frame_drop-strong", "iou": "frame_drop-strong"}
    assert block["conditions"]["frame_drop-strong"]["reading"] == "accuracy falls; cause not tested (no attribution runs)"
    assert ("the largest mIoU drop is under `frame_drop-strong`: mIoU 20.00 → 17.00 % (-3.00 pp [-3.50, -2.50], "
            "worse, NOT held)") in text
    assert "its stereo: 2.00 % within 5 % (clean 35.00 %) and 5.00 % coverage (clean 70.00 %)" in text
    assert "depth lost" not in text and "appearance lost" not in text  # no cause from a stereo threshold
    assert ("| rain-strong | -2.00 [-2.50, -1.50] | -1.00 [-1.50, -0.50] | 34.50 | 69.00 | accuracy falls; cause not "
            "tested (no attribution runs) |") in text


def test_attribution_runs_name_the_cause() -> None:
    runs, stereo = effects_runs()
    inputs = inputs_of(runs, stereo)
    for name, values in (("frame_drop-strong@clean-stereo", dict(BASE, miou=0.199, iou=0.398)),
                         ("frame_drop-strong@clean-images", dict(BASE, miou=0.172, iou=0.31))):
        inputs.variants[("baseline", name)] = RunRecord(model="baseline", condition=name, metrics=values, run={},
                                                        path=Path("x.json"))
    text, facts = read(inputs)
    reading = facts["corruption"]["conditions"]["frame_drop-strong"]["reading"]
    assert reading == "accuracy falls; attribution mIoU: depth; IoU: depth, not additive"
    assert facts["corruption"]["conditions"]["rain-strong"]["causes"] == {}  # no variants there


def test_least_costly_strong_level_is_scoped_to_its_metric() -> None:
    runs, stereo = effects_runs()
    text, facts = read(inputs_of(runs, stereo))
    # fog-strong costs least by mIoU and IoU, but the reliability columns are level (BASE everywhere): by metric
    assert facts["corruption"]["least_costly_strong"].startswith("costs least, metric by metric")
    assert "by IoU `fog-strong`" in text and "by every metric" not in text
    for condition in ("frame_drop-strong", "rain-strong"):
        runs[("baseline", condition)] = dict(runs[("baseline", condition)], prr_sem=0.30, ece_sem=0.08, prr_geo=0.30,
                                             ece_geo=0.07)
    text, facts = read(inputs_of(runs, stereo))
    assert "`fog-strong` costs least by every metric (mIoU, PRR_sem, ECE_sem, IoU, PRR_geo, ECE_geo)" in text


def test_a_strong_corruption_that_leaves_miou_held_is_described_with_its_stereo() -> None:
    runs, stereo = effects_runs()
    text, facts = read(inputs_of(runs, stereo))
    assert ("`fog-strong` moves mIoU by only -0.20 pp [-0.70, +0.30] (not resolved); its stereo: 34.00 % "
            "within 5 % (clean 35.00 %) and 69.00 % coverage (clean 70.00 %).") in text
    assert "`rain-strong` moves" not in text  # -2 pp is resolved
    del stereo["fog-strong"]
    text, _ = read(inputs_of(runs, stereo))
    assert "`fog-strong` moves mIoU by only -0.20 pp [-0.70, +0.30] (not resolved); it has no stereo diagnostics." in text


def test_falls_back_only_where_not_resolved_above_the_prior_or_the_whole_kept_lead_is_under_half() -> None:
    runs = {("baseline", "clean"): BASE, ("mcd", "clean"): dict(BASE, iou=0.20),
            ("baseline", "frame_drop-strong"): dict(BASE, miou=0.11, iou=0.26),
            ("baseline", "rain-weak"): dict(BASE, miou=0.18, iou=0.3995),
            ("baseline", "fog-strong"): dict(BASE, miou=0.14),
            ("mcd", "frame_drop-strong"): dict(BASE, iou=0.15),
            ("prior", "clean"): dict(BASE, miou=0.10, iou=0.25)}  # the prior's clean run stands for every condition
    inputs = inputs_of(runs)
    judge = judge_of(inputs)
    status, kept = prior_status(inputs, "baseline", "frame_drop-strong", "miou", judge)
    assert status == FALLS_BACK and kept == pytest.approx(0.1)  # resolved above the prior, lead 0.1 +- 0.005 < 0.5
    # kept 0.4: under half, but with a half-width of 0.2 its interval [0.2, 0.6] reaches 0.5: not a fall back
    wide = judge_of(inputs, half_width=0.002)
    assert prior_status(inputs, "baseline", "fog-strong", "miou", wide) == (FALLS_BACK, pytest.approx(0.4))
    lead = wide.kept_lead("baseline", "fog-strong", "miou")
    assert lead.value == pytest.approx(0.4) and lead.high < 0.5
    wider = judge_of(inputs, half_width=0.05)  # +0.04 +- 0.05 over the prior: not resolved above it
    assert prior_status(inputs, "baseline", "fog-strong", "miou", wider)[0] == FALLS_BACK
    inputs_near = inputs_of({**runs, ("prior", "clean"): dict(BASE, miou=0.05, iou=0.25)})  # kept (0.14-0.05)/0.15 = 0.6
    assert prior_status(inputs_near, "baseline", "fog-strong", "miou", judge_of(inputs_near))[0] == TOWARD
    inputs_half = inputs_of({**runs, ("baseline", "fog-strong"): dict(BASE, miou=0.149)})  # kept 0.49
    half = judge_of(inputs_half, half_width=0.02)  # lead 0.49 +- 0.02: upper end 0.51, not below 0.5
    assert prior_status(inputs_half, "baseline", "fog-strong", "miou", half)[0] == KEEPS_UNDER_HALF
    assert prior_status(inputs, "baseline", "rain-weak", "miou", judge) == (TOWARD, pytest.approx(0.8))
    assert prior_status(inputs, "baseline", "rain-weak", "iou", judge)[0] == HOLDS
    assert prior_status(inputs, "mcd", "frame_drop-strong", "iou", judge)[0] == FALLS_BACK  # below, and further
    assert prior_status(inputs, "mcd", "frame_drop-strong", "miou", judge)[0] == HOLDS
    assert prior_status(inputs, "mcd", "rain-weak", "iou", judge)[0] == MISSING
    text, facts = honest_reading(inputs, judge=judge)
    assert facts["prior"]["frame_drop-strong"]["baseline"]["miou"]["status"] == FALLS_BACK
    assert facts["prior"]["frame_drop-strong"]["baseline"]["miou"]["kept_high"] == pytest.approx(0.105)
    assert ("| frame_drop-strong | `baseline` (mIoU 11.00 %, IoU 26.00 %); `mcd` (IoU 15.00 %) | – | 0 of 2 | 10 % / 7 % | "
            "100 % / – |") in text  # mcd's IoU has no clean lead to keep
    assert "Not above the prior even on clean: `mcd` (IoU)." in text
    assert "| rain-weak | – | – | 1 of 1 | 80 % / 100 % | – |" in text  # mcd has no rain-weak run
    inputs.runs.pop(("baseline", "clean"))
    assert prior_status(inputs, "baseline", "rain-weak", "miou", judge_of(inputs))[0] == MISSING
    runs_below = inputs_of({**runs, ("mcd", "rain-weak"): dict(BASE, iou=0.20)})
    assert NOT_ABOVE == prior_status(runs_below, "mcd", "rain-weak", "iou", judge_of(runs_below))[0]


def test_resilience_ranges_are_scoped_to_their_metric() -> None:
    runs = {("baseline", "clean"): BASE, ("reliocc", "clean"): BASE,
            ("baseline", "fog-weak"): dict(BASE, iou=0.384, prr_geo=0.28),
            ("reliocc", "fog-weak"): dict(BASE, iou=0.404, prr_geo=0.35)}
    text, facts = read(inputs_of(runs))
    assert facts["resilience_ranges"]["iou"] == pytest.approx([0.96, 1.01])
    assert facts["resilience_ranges"]["prr_geo"] == pytest.approx([0.8, 1.0])
    assert "IoU 96.0–101.0 %" in text and "PRR_geo 80.0–100.0 %" in text and "mIoU 100.0–100.0 %" in text
    assert "for every model" not in text
