"""Paper-shaped markdown tables: right numbers, rows and columns left out when empty; without states no interval
and no bold (intervals and the resolved-best bold on real states: test_report_intervals)."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from reliocc.report.catalog import (
    ABLATION_OFFLINE_TABLE,
    ABLATION_ONLINE_TABLE,
    METRICS,
    METHOD_COLUMNS,
    MISSING_CELL,
    OFFLINE_TABLE,
    ONLINE_TABLE,
    PAPER_COLUMNS,
    display_name,
    model_colour,
)
from reliocc.report.inputs import ReportInputs, RunRecord
from tests.reliocc.report_specimen import SPECIMEN_ROLES, specimen_metrics
from reliocc.report.robustness_tables import mrr_table, robustness_tables, stereo_condition_table
from reliocc.report.tables import (
    best_flags,
    empty_share,
    format_percent,
    method_table,
    per_class_table,
    second_view_table,
)

CONDITIONS = ("clean", "fog-weak", "fog-strong", "rain-strong")


def make_inputs(models, conditions=("clean",), seed=0) -> ReportInputs:
    rng = np.random.default_rng(seed)
    inputs = ReportInputs(roles=SPECIMEN_ROLES)
    for model in models:
        for condition in conditions:
            metrics = specimen_metrics(rng, strength=1.0 if condition == "clean" else 0.8)
            inputs.runs[(model, condition)] = RunRecord(
                model=model, condition=condition, metrics=metrics, run={}, path=Path(f"{model}/{condition}.json")
            )
    return inputs


def parse(table) -> tuple[list[str], dict[str, list[str]]]:
    """Header cells and body rows keyed by the model key in backticks (or the first cell)."""
    lines = table.render().splitlines()
    split = lambda line: [c.strip() for c in line.strip().strip("|").split("|")]  # noqa: E731
    header = split(lines[0])
    rows = {}
    for line in lines[2:]:
        cells = split(line)
        key = cells[0].split("`")[1] if "`" in cells[0] else cells[0]
        rows[key] = cells
    return header, rows


def number(cell: str) -> float:
    """The value of a cell (``44.72``, ``**44.72 ± 1.20**``, ``44.72 ± 1.20 (sd 0.30)``)."""
    text = cell.strip("*").split(" ")[0]
    return math.nan if text == MISSING_CELL else float(text)


def test_format_percent() -> None:
    assert format_percent(0.44721) == "44.72"
    assert format_percent(1.0) == "100.00"
    assert format_percent(math.nan) == MISSING_CELL
    assert format_percent(math.inf) == MISSING_CELL


def test_best_flags_direction_ties_and_nan() -> None:
    assert best_flags([0.1, 0.3, 0.2], True) == [False, True, False]
    assert best_flags([0.1, 0.3, 0.2], False) == [True, False, False]
    assert best_flags([0.30001, 0.3, math.nan], True) == [True, True, False]  # equal at 2 decimals of percent
    assert best_flags([0.5, math.nan], True) == [False, False]  # nothing to compare with


def test_online_table_numbers_and_references() -> None:
    inputs = make_inputs(["baseline", "hau", "dul", "mcd", "reliocc", "empty", "prior"])
    inputs.runs[("empty", "clean")].metrics["iou"] = 0.999  # a reference is never marked best
    header, rows = parse(method_table(ONLINE_TABLE, inputs))
    assert header[0] == "Method" and header[1:] == [METRICS[k].header for k in METHOD_COLUMNS]
    assert header[1:] == ["mIoU (%) ↑", "PRR_sem,occ (%) ↑", "ECE_sem,occ (%) ↓", "PRR_sem (%) ↑", "ECE_sem (%) ↓",
                          "IoU (%) ↑", "PRR_geo (%) ↑", "ECE_geo (%) ↓"]  # the occupied view leads reliability
    compared = ["baseline", "hau", "dul", "mcd", "reliocc"]
    assert list(rows) == compared + ["empty", "prior"]
    for col, key in enumerate(METHOD_COLUMNS, start=1):
        values = {m: inputs.runs[(m, "clean")].value(key) for m in rows}
        for model, cells in rows.items():
            assert number(cells[col]) == pytest.approx(round(100 * values[model], 2), abs=1e-9)
        assert not any("**" in rows[m][col] or "\u00b1" in rows[m][col] for m in rows)  # no states: nothing resolved
    assert rows["empty"][0].startswith("*") and "`empty`" in rows["empty"][0]


def test_rows_without_files_and_undefined_cells() -> None:
    inputs = make_inputs(["baseline", "reliocc"])
    inputs.runs[("reliocc", "clean")].metrics["prr_geo"] = math.nan
    _, rows = parse(method_table(ONLINE_TABLE, inputs))
    assert list(rows) == ["baseline", "reliocc"]  # hau, dul, mcd have no files: left out
    col = 1 + METHOD_COLUMNS.index("prr_geo")
    assert rows["reliocc"][col] == MISSING_CELL
    assert not rows["baseline"][col].startswith("**")  # one finite value: nothing to compare
    assert method_table(OFFLINE_TABLE, make_inputs(["hau"])) is None


def test_column_without_any_value_is_left_out() -> None:
    inputs = make_inputs(["baseline", "reliocc"])
    for run in inputs.runs.values():
        run.metrics["ece_geo"] = math.nan
    header, _ = parse(method_table(ONLINE_TABLE, inputs))
    assert METRICS["ece_geo"].header not in header and len(header) == len(METHOD_COLUMNS)


def test_offline_table_rows_and_occupied_columns() -> None:
    inputs = make_inputs(["baseline", "temps", "reliocc_cal", "reliocc_cal_noaffine", "depts"])
    header, rows = parse(method_table(OFFLINE_TABLE, inputs))
    assert list(rows) == ["baseline", "temps", "depts", "reliocc_cal", "reliocc_cal_noaffine"]
    assert rows["reliocc_cal_noaffine"][0] == "+ ReliOcc (offline), no affine (argmax kept) (`reliocc_cal_noaffine`)"
    col = header.index("ECE_sem,occ (%) ↓")
    value = inputs.runs[("reliocc_cal_noaffine", "clean")].value("ece_sem_occupied")
    assert number(rows["reliocc_cal_noaffine"][col]) == round(100 * value, 2)
    assert model_colour("reliocc_cal_noaffine") not in {model_colour(m) for m in SPECIMEN_ROLES.offline[:-1]}


def test_offline_ablation_starts_with_tempS_and_names_the_scaling_variant() -> None:
    spec = ABLATION_OFFLINE_TABLE
    assert spec.rows[:3] == ("baseline", "temps", "reliocc_cal_scale")
    flags = dict(zip(spec.rows, spec.flag_values))
    assert dict(zip(spec.flags, flags["temps"])) == {"Scaling calib.": True, "Per-voxel T_σ": False,
                                                      "Affine W, b": False, "Relative unc.": False,
                                                      "Absolute unc.": False}
    assert flags["reliocc_cal_scale"] == (True, True, True, False, False)
    assert flags["reliocc_cal_noaffine"] == (True, True, False, True, True)
    assert "scaling + affine, no uncertainty terms" in display_name("reliocc_cal_scale")
    _, rows = parse(method_table(spec, make_inputs(spec.rows)))
    assert list(rows)[:3] == ["baseline", "temps", "reliocc_cal_scale"]


def stereo_doc(within: float, coverage: float, error: float) -> dict:
    return {"condition": "x", "total": {"within_5pct": within, "coverage": coverage, "median_relative_error": error}}


def test_stereo_condition_table_beside_accuracy() -> None:
    inputs = make_inputs(["baseline", "reliocc"], ("clean", "fog-strong", "rain-strong"))
    inputs.runs.update(make_inputs(["prior"]).runs)  # the prior: clean only
    inputs.stereo = {"clean": stereo_doc(0.31, 0.68, 0.057), "fog-strong": stereo_doc(0.28, 0.67, 0.065),
                     "train+calib": stereo_doc(0.41, 0.71, 0.041)}  # rain-strong has none
    header, rows = parse(stereo_condition_table(inputs))
    assert list(rows) == ["clean", "fog-strong", "rain-strong"]  # train+calib is not a condition
    assert header[1:4] == ["stereo within 5 % (%) ↑", "stereo coverage (%) ↑", "stereo median rel. error (%) ↓"]
    assert rows["fog-strong"][1:4] == ["28.00", "67.00", "6.50"] and rows["rain-strong"][1:4] == [MISSING_CELL] * 3
    for model in ("baseline", "reliocc"):
        for key in ("iou", "miou", "prr_sem", "ece_sem"):
            col = header.index(f"{display_name(model).lstrip('+ ')} {METRICS[key].header}")
            value = inputs.runs[(model, "rain-strong")].value(key)
            assert number(rows["rain-strong"][col]) == round(100 * value, 2)
    col = header.index(f"{display_name('prior')} {METRICS['miou'].header}")
    prior = round(100 * inputs.runs[("prior", "clean")].value("miou"), 2)
    assert [number(rows[c][col]) for c in rows] == [prior] * 3  # it reads no image: its clean run stands in
    assert not any("**" in cell for row in rows.values() for cell in row)
    assert stereo_condition_table(ReportInputs(roles=SPECIMEN_ROLES)) is None


def test_empty_share_from_class_voxels() -> None:
    inputs = make_inputs(["baseline"])
    assert math.isnan(empty_share(inputs))
    inputs.runs[("baseline", "clean")].metrics["class_voxels"] = {"empty": 81, "car": 9, "road": 10}
    assert empty_share(inputs) == pytest.approx(0.81)


@pytest.mark.parametrize("spec", [ABLATION_ONLINE_TABLE, ABLATION_OFFLINE_TABLE])
def test_ablation_check_marks(spec) -> None:
    inputs = make_inputs(spec.rows)
    header, rows = parse(method_table(spec, inputs))
    assert header[1 : 1 + len(spec.flags)] == list(spec.flags)
    for model, flags in zip(spec.rows, spec.flag_values):
        marks = rows[model][1 : 1 + len(spec.flags)]
        assert marks == ["✓" if f else "" for f in flags]


def test_second_view_and_per_class() -> None:
    inputs = make_inputs(["baseline", "reliocc", "prior"])
    header, rows = parse(second_view_table(inputs))
    assert header[1:5] == ["mIoU_present (%) ↑", "PRR_relis_sem,occ (%) ↑", "PRR_relis_sem (%) ↑", "PRR_relis_geo (%) ↑"]
    col = header.index("PRR_relis_sem (%) ↑")
    assert number(rows["prior"][col]) == round(100 * inputs.runs[("prior", "clean")].value("prr_relis_sem"), 2)
    header, rows = parse(per_class_table(inputs))
    base, prop = inputs.runs[("baseline", "clean")], inputs.runs[("reliocc", "clean")]
    car = next(cells for key, cells in rows.items() if key.startswith("car"))
    assert number(car[1]) == round(100 * base.metrics["per_class_iou"]["car"], 2)
    assert number(car[2]) == round(100 * prop.metrics["per_class_iou"]["car"], 2)
    assert not car[1].startswith("**") and not car[2].startswith("**")  # no states: nothing resolved


def test_robustness_values_and_resilience_computed_independently() -> None:
    inputs = make_inputs(["baseline", "reliocc", "hau"], CONDITIONS)
    inputs.runs.pop(("hau", "rain-strong"))  # a missing run: its cell is a dash, mRR over the rest
    for metric in ("miou", "ece_geo"):
        values, rates = robustness_tables(inputs, metric)
        v_header, v_rows = parse(values)
        r_header, r_rows = parse(rates)
        assert v_header[1:-1] == [f"{c} (%)" for c in CONDITIONS]
        assert r_header[1:-1] == [f"RR {c} (%)" for c in CONDITIONS[1:]]
        for model in ("baseline", "reliocc", "hau"):
            clean = inputs.runs[(model, "clean")].value(metric)
            rrs: dict[str, list[float]] = {}
            for i, condition in enumerate(CONDITIONS[1:], start=1):
                run = inputs.runs.get((model, condition))
                if run is None:
                    assert r_rows[model][i] == MISSING_CELL and v_rows[model][i + 1] == MISSING_CELL
                    continue
                rr = run.value(metric) / clean
                rrs.setdefault(condition.split("-")[0], []).append(rr)
                assert number(r_rows[model][i]) == pytest.approx(round(100 * rr, 2), abs=1e-9)
                assert number(v_rows[model][i + 1]) == pytest.approx(round(100 * run.value(metric), 2), abs=1e-9)
            # RoboBEV: RR_i = the mean over corruption i's severities, mRR = the mean of RR_i (fog has two here, rain one)
            mrr = np.mean([np.mean(v) for v in rrs.values()])
            assert number(v_rows[model][-1]) == pytest.approx(round(100 * mrr, 2), abs=1e-9)
            if model == "baseline":  # not the plain mean over the conditions when the severities are unequal
                plain = np.mean([r for v in rrs.values() for r in v])
                assert round(100 * mrr, 2) != round(100 * plain, 2)
            assert r_rows[model][-1] == v_rows[model][-1]
    header, rows = parse(mrr_table(inputs, PAPER_COLUMNS))
    assert list(rows) == ["baseline", "hau", "reliocc"]


def test_resilience_may_exceed_100_percent() -> None:
    inputs = make_inputs(["baseline"], ("clean", "fog-weak"))
    inputs.runs[("baseline", "clean")].metrics["iou"] = 0.2
    inputs.runs[("baseline", "fog-weak")].metrics["iou"] = 0.3
    _, rows = parse(robustness_tables(inputs, "iou")[1])
    assert number(rows["baseline"][1]) == 150.0


def test_robustness_needs_a_corrupted_condition() -> None:
    assert robustness_tables(make_inputs(["baseline"]), "miou") is None
    assert mrr_table(make_inputs(["baseline"]), PAPER_COLUMNS) is None


def test_corruption_summary_mce_and_mrr_computed_independently() -> None:
    from reliocc.report.robustness_tables import corruption_summary_table

    inputs = make_inputs(["baseline", "reliocc", "hau"], CONDITIONS, seed=7)
    inputs.runs[("prior", "clean")] = RunRecord(model="prior", condition="clean", metrics=specimen_metrics(
        np.random.default_rng(8)), run={}, path=Path("prior/clean.json"))
    header, rows = parse(corruption_summary_table(inputs))
    assert header == ["Method", "mCE mIoU (%) ↓", "mCE IoU (%) ↓", "mRR mIoU (%) ↑", "mRR IoU (%) ↑"]
    assert list(rows) == ["baseline", "hau", "reliocc", "prior"]
    types = {"fog": ["fog-weak", "fog-strong"], "rain": ["rain-strong"]}
    for model in ("baseline", "reliocc", "hau", "prior"):
        for i, metric in enumerate(("miou", "iou")):
            def value(m, c):
                return inputs.runs[(m, "clean" if m == "prior" else c)].value(metric)
            ces = [sum(1 - value(model, c) for c in cs) / sum(1 - value("baseline", c) for c in cs) for cs in types.values()]
            rrs = [np.mean([value(model, c) / value(model, "clean") for c in cs]) for cs in types.values()]
            assert number(rows[model][1 + i]) == pytest.approx(round(100 * np.mean(ces), 2), abs=1e-9)
            assert number(rows[model][3 + i]) == pytest.approx(round(100 * np.mean(rrs), 2), abs=1e-9)
    assert number(rows["baseline"][1]) == 100.0 and number(rows["prior"][3]) == 100.0  # by definition
    assert not any("**" in c for r in rows.values() for c in r)  # no states: nothing is resolved
    assert corruption_summary_table(make_inputs(["baseline", "reliocc"])) is None  # no corrupted baseline run


def test_field_failure_and_calibration_detail_tables() -> None:
    from reliocc.report.catalog import CALIBRATION_DETAIL_COLUMNS, FAILURE_COLUMNS, FIELD_COLUMNS
    from reliocc.report.tables import calibration_detail_table, failure_table, field_table

    inputs = make_inputs(["baseline", "hau", "reliocc", "prior"])
    header, rows = parse(field_table(ONLINE_TABLE, inputs))
    assert header[1:] == [METRICS[k].header for k in FIELD_COLUMNS]
    assert header[1] == "NLL_sem,occ (nats) ↓" and header[2] == "Brier_sem,occ (score) ↓"
    for col, key in enumerate(FIELD_COLUMNS, start=1):
        for model in ("baseline", "reliocc", "prior"):
            value = inputs.runs[(model, "clean")].value(key)
            if METRICS[key].unit == "fraction":
                assert number(rows[model][col]) == pytest.approx(round(100 * value, 2), abs=1e-9)
            else:  # NLL in nats, the Brier score as it is: three decimals
                assert rows[model][col] == f"{value:.3f}"
    for table, keys in ((failure_table(inputs), FAILURE_COLUMNS), (calibration_detail_table(inputs), CALIBRATION_DETAIL_COLUMNS)):
        header, rows = parse(table)
        assert header[1:] == [METRICS[k].header for k in keys] and list(rows) == ["baseline", "hau", "reliocc", "prior"]
        for col, key in enumerate(keys, start=1):
            assert number(rows["hau"][col]) == pytest.approx(round(100 * inputs.runs[("hau", "clean")].value(key), 2), abs=1e-9)
    for run in inputs.runs.values():  # a metrics file without the new metrics (an older run): no such table
        for key in (*FIELD_COLUMNS, *FAILURE_COLUMNS):
            run.metrics.pop(key)
    assert field_table(ONLINE_TABLE, inputs) is None and failure_table(inputs) is None
