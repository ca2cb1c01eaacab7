"""Reading the per-run files: contract checks, one clear error per bad file, absence is not an error."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from reliocc.errors import DataFormatError
from reliocc.report.inputs import gather_inputs, read_run, read_samples, read_train_log
from tests.reliocc.report_specimen import (
    write_specimen_runs,
    write_specimen_samples,
    write_specimen_train_log,
)


def one_line_error(func, *args) -> str:
    with pytest.raises(DataFormatError) as info:
        func(*args)
    message = str(info.value)
    assert "\n" not in message
    return message


def test_round_trip_of_specimen_runs(tmp_path: Path) -> None:
    written = write_specimen_runs(tmp_path, ["baseline", "reliocc"], ["clean", "fog-strong"], np.random.default_rng(1))
    inputs = gather_inputs(tmp_path, [tmp_path / "absent"], None)
    assert set(inputs.runs) == set(written)
    for key, doc in written.items():
        assert inputs.runs[key].value("miou") == doc["metrics"]["miou"]
        assert inputs.runs[key].run == doc["run"]
    assert inputs.train_logs == {} and inputs.sample_paths == {}


def test_absent_folders_give_empty_inputs(tmp_path: Path) -> None:
    inputs = gather_inputs(tmp_path / "a", [tmp_path / "b"], tmp_path / "c", stereo_dir=tmp_path / "d")
    assert not inputs.runs and not inputs.train_logs and not inputs.sample_paths


def test_null_is_nan_and_missing_key_is_nan(tmp_path: Path) -> None:
    path = tmp_path / "clean" / "baseline.json"
    path.parent.mkdir()
    path.write_text(json.dumps({"model": "baseline", "condition": "clean", "metrics": {"prr_geo": None, "iou": 0.5}}))
    run = read_run(path)
    assert math.isnan(run.value("prr_geo")) and math.isnan(run.value("ece_geo")) and run.value("iou") == 0.5


@pytest.mark.parametrize(
    ("text", "expected"),
    [
        ("{not json", "not valid JSON"),
        ("[1, 2]", "JSON object"),
        (json.dumps({"model": "baseline", "condition": "clean"}), "'metrics'"),
        (json.dumps({"model": "reliocc", "condition": "clean", "metrics": {}}), "path says"),
        (json.dumps({"model": "baseline", "condition": "clean", "metrics": {"miou": "high"}}), "metrics.miou"),
        (json.dumps({"model": "baseline", "condition": "clean", "metrics": {}, "run": 3}), "'run'"),
    ],
)
def test_malformed_metrics_file_names_itself(tmp_path: Path, text: str, expected: str) -> None:
    path = tmp_path / "clean" / "baseline.json"
    path.parent.mkdir()
    path.write_text(text)
    message = one_line_error(gather_inputs, tmp_path)
    assert str(path) in message and expected in message


def test_train_log_columns_and_terms(tmp_path: Path) -> None:
    path = tmp_path / "reliocc.csv"
    write_specimen_train_log(path, ["ce", "l_au", "l_ru"], 4, np.random.default_rng(0))
    log = read_train_log(path)
    assert log.loss_terms == ["loss", "ce", "l_au", "l_ru"]
    assert log.columns["epoch"].tolist() == [1, 2, 3, 4]
    assert log.val_metrics == ["iou", "miou"] and log.columns["val_iou"][-1] > log.columns["val_iou"][0]


@pytest.mark.parametrize(
    ("text", "expected"),
    [("", "header"), ("loss,lr\n1,2\n", "'epoch'"), ("epoch,loss\n0,abc\n", "'loss'"), ("epoch,loss\n0\n", "fields")],
)
def test_malformed_train_log(tmp_path: Path, text: str, expected: str) -> None:
    path = tmp_path / "baseline.csv"
    path.write_text(text)
    message = one_line_error(read_train_log, path)
    assert str(path) in message and expected in message


def test_train_log_blank_cell_is_nan(tmp_path: Path) -> None:
    path = tmp_path / "x.csv"
    path.write_text("epoch,loss,kl\n0,1.5,\n1,1.0,0.2\n")
    log = read_train_log(path)
    assert math.isnan(log.columns["kl"][0]) and log.columns["kl"][1] == 0.2


def test_samples_round_trip_and_errors(tmp_path: Path) -> None:
    path = tmp_path / "clean" / "reliocc.npz"
    arrays = write_specimen_samples(path, np.random.default_rng(0), count=2, shape=(8, 8, 2), with_sigma=True)
    samples = read_samples(path)
    assert np.array_equal(samples.labels, arrays["labels"]) and samples.sigma is not None
    assert samples.names == ["08/000000", "08/000005"]
    bad = tmp_path / "bad.npz"
    np.savez(bad, labels=arrays["labels"], pred=arrays["pred"])
    assert "confidence" in one_line_error(read_samples, bad)
    np.savez(bad, labels=arrays["labels"], pred=arrays["pred"][:, :4], confidence=arrays["confidence"])
    assert "pred has shape" in one_line_error(read_samples, bad)
    bad.write_bytes(b"not an npz")
    assert str(bad) in one_line_error(read_samples, bad)


def test_layout_is_one_folder_per_condition(tmp_path: Path) -> None:
    """``reliocc evaluate condition`` writes ``<condition>/<model>.json``; the reader keys the runs by
    the file's model/condition and rejects a file in the wrong condition folder."""
    doc = {"model": "temps", "condition": "fog-strong", "metrics": {"miou": 0.25}}
    (tmp_path / "fog-strong").mkdir()
    (tmp_path / "fog-strong" / "temps.json").write_text(json.dumps(doc))
    (tmp_path / "clean").mkdir()
    (tmp_path / "clean" / "baseline.json").write_text(json.dumps({**doc, "model": "baseline", "condition": "clean"}))
    samples = tmp_path / "samples"
    (samples / "fog-strong").mkdir(parents=True)
    (samples / "fog-strong" / "temps.npz").write_bytes(b"")
    inputs = gather_inputs(tmp_path, (), samples)
    assert set(inputs.runs) == {("temps", "fog-strong"), ("baseline", "clean")}
    assert inputs.runs[("temps", "fog-strong")].value("miou") == 0.25
    assert set(inputs.sample_paths) == {("temps", "fog-strong")}
    (tmp_path / "clean" / "temps.json").write_text(json.dumps(doc))
    assert "path says 'temps' / 'clean'" in one_line_error(gather_inputs, tmp_path)


def test_stereo_diagnostics_are_read_per_condition(tmp_path: Path) -> None:
    doc = {"condition": "fog-strong", "reference": "rendered depth", "total": {"coverage": 0.7, "within_5pct": 0.4,
           "median_relative_error": None, "pixels": 10}, "sequences": {}}
    (tmp_path / "fog-strong.json").write_text(json.dumps(doc))
    inputs = gather_inputs(None, (), None, stereo_dir=tmp_path)
    assert inputs.stereo["fog-strong"]["total"]["coverage"] == 0.7
    assert math.isnan(inputs.stereo["fog-strong"]["total"]["median_relative_error"])
    assert inputs.stereo_total("fog-strong", "within_5pct") == 0.4
    assert math.isnan(inputs.stereo_total("rain-strong", "within_5pct"))
    (tmp_path / "train+calib.json").write_text(json.dumps({**doc, "condition": "train+calib"}))
    assert gather_inputs(None, (), None, stereo_dir=tmp_path).stereo_conditions == {"fog-strong"}
    (tmp_path / "bad.json").write_text(json.dumps({"condition": "x"}))
    assert "'total'" in one_line_error(gather_inputs, None, (), None, None, tmp_path)


def test_a_reference_predictors_clean_run_stands_in(tmp_path: Path) -> None:
    write_specimen_runs(tmp_path, ["prior"], ["clean"], np.random.default_rng(0))
    write_specimen_runs(tmp_path, ["baseline"], ["clean", "fog-strong"], np.random.default_rng(1))
    inputs = gather_inputs(tmp_path)
    assert inputs.reference_run("prior", "fog-strong") is inputs.runs[("prior", "clean")]
    assert inputs.reference_run("empty", "fog-strong") is None


def test_wall_time_is_not_a_loss_term(tmp_path: Path) -> None:
    path = tmp_path / "x.csv"
    path.write_text("epoch,loss,ce,lr,wall_time_s,val_miou\n1,1.5,1.5,0.1,3.0,\n")
    log = read_train_log(path)
    assert log.loss_terms == ["loss", "ce"] and log.val_metrics == ["miou"]
