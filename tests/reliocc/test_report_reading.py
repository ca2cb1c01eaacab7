"""The honest reading says plainly whether the paper's claim held, from the numbers alone."""

from __future__ import annotations

from pathlib import Path

from reliocc.report.inputs import ReportInputs, RunRecord
from reliocc.report.reading import Delta, check_claim, honest_reading

BASE = {"miou": 0.20, "iou": 0.40, "prr_sem": 0.40, "ece_sem": 0.06, "prr_geo": 0.35, "ece_geo": 0.05}
TOL, MARGIN = 0.01, 0.001


def inputs_of(runs: dict[tuple[str, str], dict]) -> ReportInputs:
    inputs = ReportInputs()
    for (model, condition), metrics in runs.items():
        inputs.runs[(model, condition)] = RunRecord(
            model=model, condition=condition, metrics=dict(metrics), run={}, path=Path("x.json")
        )
    return inputs


def better(**changes: float) -> dict:
    out = dict(BASE, prr_sem=0.45, ece_sem=0.03, prr_geo=0.42, ece_geo=0.03)
    out.update(changes)
    return out


def test_delta_verdicts_follow_direction_and_margin() -> None:
    assert Delta(metric="prr_sem", reference=0.4, candidate=0.5, margin=MARGIN).verdict == "better"
    assert Delta(metric="ece_sem", reference=0.04, candidate=0.05, margin=MARGIN).verdict == "worse"
    assert Delta(metric="ece_sem", reference=0.04, candidate=0.0405, margin=MARGIN).verdict == "unchanged"
    assert Delta(metric="ece_sem", reference=float("nan"), candidate=0.05, margin=MARGIN).verdict == "missing"


def test_claim_holds_when_every_reliability_metric_improves() -> None:
    inputs = inputs_of({("baseline", "clean"): BASE, ("reliocc", "clean"): better(miou=0.195)})
    check = check_claim(inputs, "clean", tolerance=TOL, margin=MARGIN)
    assert check.verdict == "holds" and check.accuracy_held
    text, facts = honest_reading(inputs, tolerance=TOL, margin=MARGIN)
    assert "Clean data: the claim holds." in text
    assert "PRR_sem 40.00 → 45.00 % (+5.00 pp, better)" in text
    assert facts["conditions"]["clean"]["verdict"] == "holds"


def test_claim_fails_plainly_when_reliability_gets_worse() -> None:
    worse = dict(BASE, prr_sem=0.30, ece_sem=0.09, prr_geo=0.30, ece_geo=0.08)
    inputs = inputs_of({("baseline", "clean"): BASE, ("reliocc", "clean"): worse})
    text, facts = honest_reading(inputs, tolerance=TOL, margin=MARGIN)
    assert "the claim does NOT hold" in text and facts["conditions"]["clean"]["verdict"] == "fails"
    assert "ECE_sem 6.00 → 9.00 % (+3.00 pp, worse)" in text


def test_accuracy_loss_beyond_tolerance_fails_the_claim() -> None:
    inputs = inputs_of({("baseline", "clean"): BASE, ("reliocc", "clean"): better(iou=0.38)})
    check = check_claim(inputs, "clean", tolerance=TOL, margin=MARGIN)
    assert not check.accuracy_held and check.verdict == "fails"
    assert "OUTSIDE the 1.00 pp tolerance" in honest_reading(inputs, tolerance=TOL, margin=MARGIN)[0]


def test_partial_improvement_and_corruption_table() -> None:
    runs = {("baseline", "clean"): BASE, ("reliocc", "clean"): better(ece_geo=0.07)}
    runs[("baseline", "fog-strong")] = BASE
    runs[("reliocc", "fog-strong")] = better()
    runs[("baseline", "rain-weak")] = BASE  # reliocc missing there: not judged
    inputs = inputs_of(runs)
    text, facts = honest_reading(inputs, tolerance=TOL, margin=MARGIN)
    assert facts["conditions"]["clean"]["verdict"] == "partly"
    assert facts["conditions"]["fog-strong"]["verdict"] == "holds"
    assert facts["conditions"]["rain-weak"]["verdict"] == "missing"
    assert "of 1 corrupted conditions with both models, the claim holds in 1" in text
    assert "| fog-strong | holds | +5.00 | -3.00 | +7.00 | -2.00 | +0.00 | +0.00 |" in text


def test_missing_models_cannot_be_judged() -> None:
    text, facts = honest_reading(inputs_of({("baseline", "clean"): BASE}), tolerance=TOL, margin=MARGIN)
    assert "cannot be judged" in text and facts["conditions"]["clean"]["verdict"] == "missing"


def test_offline_best_and_sanity_check() -> None:
    runs = {
        ("baseline", "clean"): BASE,
        ("temps", "clean"): dict(BASE, ece_sem=0.02, prr_sem=0.41),
        ("metac", "clean"): dict(BASE, ece_sem=0.07, miou=0.15, prr_sem=0.39),
        ("reliocc_cal", "clean"): dict(BASE, ece_sem=0.03, prr_sem=0.47),
        ("empty", "clean"): dict(BASE, miou=0.0, iou=0.0),
        ("prior", "clean"): dict(BASE, miou=0.25, iou=0.1),
    }
    text, facts = honest_reading(inputs_of(runs), tolerance=TOL, margin=MARGIN)
    assert facts["offline"]["best"]["ece_sem"] == "temps" and facts["offline"]["best"]["prr_sem"] == "reliocc_cal"
    assert facts["offline"]["raised_ece_sem"] == ["metac"] and facts["offline"]["accuracy_changed"] == ["metac"]
    assert "ranks 2 of 3 by ECE_sem and 1 of 3 by PRR_sem" in text
    assert "Sanity check FAILED" in text and "mIoU 20.00 vs 25.00 %" in text
