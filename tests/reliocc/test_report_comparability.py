"""Whether two runs rank the same errors (``reliocc.report.comparability``): each run's argmax against its base's,
measured from the metrics files' accuracy or, where states exist, from the per-scan confusion; and how the tables
and the reading use it (measured on real states: test_report_claims)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from reliocc.report.catalog import NOT_COMPARABLE_MARK, OTHER_NETWORK_MARK
from reliocc.report.comparability import (
    BASE,
    CHANGED,
    DESIGN_EVIDENCE,
    FILE_EVIDENCE,
    KEPT,
    OTHER_NETWORK,
    REFERENCE,
    STATES_EVIDENCE,
    UNKNOWN,
    ArgmaxChecks,
)
from reliocc.report.inputs import ReportInputs, RunRecord
from tests.reliocc.report_specimen import SPECIMEN_ROLES, specimen_metrics


def inputs_of(metrics: dict[str, dict], seeded: bool = True) -> ReportInputs:
    inputs = ReportInputs(roles=SPECIMEN_ROLES)
    for model, m in metrics.items():
        run = {"calibrator": model} if model in SPECIMEN_ROLES.offline else {}
        record = RunRecord(model=model, condition="clean", metrics=m, run=run, path=Path(f"clean/{model}.json"))
        inputs.runs[(model, "clean")] = record
        if seeded:
            inputs.seed_runs[(model, "clean")] = {None if model in SPECIMEN_ROLES.references else 0: record}
    return inputs


def specimen() -> dict[str, dict]:
    base = specimen_metrics(np.random.default_rng(3))
    other = specimen_metrics(np.random.default_rng(4))
    accuracy = ("iou", "miou", "precision", "recall", "per_class_iou")
    return {
        "baseline": base,
        "temps": dict(base, ece_sem=0.01, prr_sem=0.5),  # a temperature: the baseline's accuracy, other confidences
        "metac": dict(base, miou=base["miou"] - 0.02),
        "reliocc_cal": dict(base, iou=base["iou"] + 0.01),  # an affine calibrator moves the argmax
        "hau": {**base, **{k: other[k] for k in accuracy if k in other}, "iou": base["iou"] + 0.03},
        "prior": other,
    }


def test_status_from_the_metrics_files() -> None:
    checks = ArgmaxChecks(inputs_of(specimen()))
    status = {m: checks.status(m, "clean") for m in specimen()}
    assert {m: s.status for m, s in status.items()} == {"baseline": BASE, "temps": KEPT, "metac": CHANGED,
                                                       "reliocc_cal": CHANGED, "hau": OTHER_NETWORK, "prior": REFERENCE}
    assert status["temps"].evidence == FILE_EVIDENCE and status["temps"].base == "baseline"
    assert status["metac"].reason.startswith("MetaC sends the voxels it rejects")  # the catalog's reason
    assert "ReliOcc (offline)'s argmax differs from Baseline's" in status["reliocc_cal"].reason  # the measured one
    assert "IoU" in status["reliocc_cal"].detail and "under `clean`" in status["reliocc_cal"].detail
    assert [checks.comparable(m, "prr_sem", "clean") for m in ("temps", "metac", "reliocc_cal", "hau")] == [
        True, False, False, True]
    assert checks.comparable("metac", "ece_sem", "clean") and checks.comparable("metac", "aurc_sem", "clean")
    assert checks.mark("metac", "auroc_geo", "clean") == NOT_COMPARABLE_MARK
    assert checks.mark("hau", "fpr95_sem", "clean") == OTHER_NETWORK_MARK and checks.mark("hau", "iou", "clean") == ""
    assert checks.mark("temps", "prr_sem", "clean") == "" and checks.mark("prior", "prr_sem", "clean") == ""
    assert checks.pair(("temps", "clean"), ("baseline", "clean"), "prr_sem") == {"error_sets": "same", "comparable": True}
    assert checks.pair(("metac", "clean"), ("temps", "clean"), "eaurc_sem") == {"error_sets": "differ",
                                                                               "comparable": False}
    assert checks.pair(("hau", "clean"), ("baseline", "clean"), "ece_sem") is None  # not an error-set metric
    assert checks.as_dict()["temps"]["clean"] == {"base": "baseline", "status": KEPT, "evidence": FILE_EVIDENCE}


def test_without_a_base_file_only_the_design_decides() -> None:
    runs = specimen()
    del runs["baseline"]
    checks = ArgmaxChecks(inputs_of(runs))
    assert checks.status("metac", "clean").status == CHANGED
    assert checks.status("metac", "clean").evidence == DESIGN_EVIDENCE
    assert checks.status("temps", "clean").status == UNKNOWN and checks.comparable("temps", "prr_sem", "clean")


def test_the_states_confusion_outranks_the_files() -> None:
    """Equal accuracy in the files, but another confusion on some scan: changed (and the converse)."""
    runs = specimen()
    digests = {("baseline", "clean"): {0: "a"}, ("temps", "clean"): {0: "b"}, ("reliocc_cal", "clean"): {0: "a"}}
    checks = ArgmaxChecks(inputs_of(runs), lambda run: digests.get(run))
    temps, cal = checks.status("temps", "clean"), checks.status("reliocc_cal", "clean")
    assert (temps.status, temps.evidence) == (CHANGED, STATES_EVIDENCE)
    assert (cal.status, cal.evidence) == (KEPT, STATES_EVIDENCE)
    assert checks.status("metac", "clean").evidence == FILE_EVIDENCE  # a side without states: the files decide


def test_the_offline_reading_leaves_out_a_measured_change() -> None:
    """A calibrator outside ``catalog.PRR_NOT_COMPARABLE`` whose argmax changed is left out of the PRR bests too."""
    from reliocc.report.intervals import Stats
    from reliocc.report.reading_methods import offline_paragraph
    from reliocc.report.verdicts import BootstrapJudge

    runs = specimen()
    runs["reliocc_cal"]["prr_sem"] = 0.99
    runs["temps"]["prr_sem"] = 0.6
    text, facts = offline_paragraph(inputs_of(runs), BootstrapJudge(stats=Stats(inputs_of(runs))))
    assert facts["best"]["prr_sem"] == "temps"
    assert set(facts["prr_not_comparable"]) == {"metac", "reliocc_cal"}
    assert "ReliOcc (offline)'s PRR" in text and "is left out of these bests" in text
