"""Issue 23 end to end on the tiny profile: the LiDAR reference (trained, evaluated on clean beside the camera
models) and the calibrators' fits on bootstrap resamples of the calib streets (fitted from one pass, evaluated on
clean, summarised), in the pipeline's layout."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from typer.testing import CliRunner

from pipeline.cli import app
from reliocc.calibration.files import load_calibrator
from reliocc.data.manifest import read_manifest, resolve_tree, splits_for
from reliocc.layout import Layout, resample_head
from reliocc.models.checkpoint import read_checkpoint
from reliocc.report.calibrator_spread import calibrator_spread
from reliocc.report.intervals import IntervalSettings
from reliocc.report.lidar_table import RELIABILITY, lidar_table
from tests.params_sections import load_all

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "configs" / "tiny.yaml"
CALIBRATORS = "evaluate.calibrators=[temps, metac, metac_keep]"
runner = CliRunner()


def invoke(*args: object):
    return runner.invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def project(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny dataset, stereo, clean condition, a trained baseline and LiDAR model and three calibrators with two
    resamples each, in the pipeline's layout under one folder."""
    root = tmp_path_factory.mktemp("project")
    layout = Layout()
    steps = [
        ("data", "generate", "--params", TINY, "--set", "data.synthetic.sequences={train: 2, calib: 2, val: 1}",
         "--out", root / layout.dataset),  # two calib streets to resample
        ("stereo", "dataset", "--params", TINY, "--data", root / layout.dataset, "--split", "train", "--split", "calib",
         "--out", root / layout.stereo),
        ("corrupt", "dataset", "--params", TINY, "--condition", "clean", "--data", root / layout.dataset,
         "--out", root / layout.condition("clean")),
        ("train", "--model", "baseline", "--params", TINY, "--set", "train.threads=1", "--data", root / layout.dataset,
         "--stereo", root / layout.stereo, "--val-images", root / layout.condition("clean"),
         "--val-stereo", root / layout.condition("clean"), "--out", root / layout.checkpoint("baseline", 0),
         "--log", root / layout.train_log("baseline", 0)),
        ("train", "--model", "lidar", "--params", TINY, "--set", "train.threads=1", "--data", root / layout.dataset,
         "--out", root / layout.checkpoint("lidar", 0), "--log", root / layout.train_log("lidar", 0)),
        ("calibrate", "--params", TINY, "--set", CALIBRATORS, "--set", "calibrate.resamples=2",
         "--set", "calibrate.fit.steps=40", "--checkpoint", root / layout.checkpoint("baseline", 0),
         "--data", root / layout.dataset, "--stereo", root / layout.stereo, "--out-dir", root / layout.offline(0)),
    ]
    for args in steps:
        result = invoke(*args)
        assert result.exit_code == 0, (args[:2], result.output)
    return root


def evaluate(project: Path, monkeypatch: pytest.MonkeyPatch, *sets: str):
    monkeypatch.chdir(project)
    return invoke("evaluate", "condition", "--condition", "clean", "--params", TINY, "--set", "evaluate.threads=1",
                  "--set", "evaluate.models=[baseline]", "--set", "evaluate.references=[]", "--set", CALIBRATORS, "--set", "calibrate.resamples=2", *sets)


@pytest.mark.slow
def test_the_lidar_model_reads_the_scan_and_trains_like_the_others(project: Path) -> None:
    layout = Layout()
    meta = read_checkpoint(project / layout.checkpoint("lidar", 0))
    assert meta["architecture"] is None and meta["method"]["method"] == "lidar"
    assert meta["data_manifest_sha256"] == read_checkpoint(project / layout.checkpoint("baseline", 0))["data_manifest_sha256"]
    header = (project / layout.train_log("lidar", 0)).read_text().splitlines()[0].split(",")
    assert header[:5] == ["epoch", "loss", "ce", "geo_scal", "sem_scal"] and "val_iou" in header  # the same objective
    assert read_manifest(project / layout.dataset)  # the scans it read are part of the manifested tree


@pytest.mark.slow
def test_resampled_fits_share_the_pass_and_leave_the_single_fits_alone(project: Path, tmp_path: Path) -> None:
    layout = Layout()
    root, manifest = resolve_tree(project / layout.dataset)
    streets = splits_for(root, manifest, "calib")
    single = load_calibrator(project / layout.calibrator("metac", 0))
    for k in range(2):
        fits = {c: load_calibrator(project / layout.resampled_calibrator(c, 0, k)) for c in ("temps", "metac", "metac_keep")}
        drawn = fits["temps"].meta["resample"]["streets"]
        assert all(f.meta["resample"]["streets"] == drawn for f in fits.values())  # one draw for every method
        assert set(drawn) <= set(streets) and len(drawn) == len(streets) == 2  # with replacement, from the calib streets
        assert fits["metac_keep"].threshold.item() == fits["metac"].threshold.item()  # metac_keep: metac's fit
        assert fits["metac"].meta["num_voxels"] > 0 and fits["metac"].meta["split"] == "calib"
        assert fits["temps"].meta["base_checkpoint_sha256"] == single.meta["base_checkpoint_sha256"]
    # Without resamples, the single fits are byte for byte those of the run with them.
    result = invoke("calibrate", "--params", TINY, "--set", CALIBRATORS, "--set", "calibrate.resamples=0",
                    "--set", "calibrate.fit.steps=40", "--checkpoint", project / layout.checkpoint("baseline", 0),
                    "--data", project / layout.dataset, "--stereo", project / layout.stereo, "--out-dir", tmp_path)
    assert result.exit_code == 0, result.output
    assert not (tmp_path / "resamples").exists()
    for name in ("temps", "metac", "metac_keep"):
        assert (tmp_path / f"{name}.pt").read_bytes() == (project / layout.calibrator(name, 0)).read_bytes()


@pytest.mark.slow
def test_clean_evaluates_the_resamples_and_the_lidar_model(project: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    layout = Layout()
    first = evaluate(project, monkeypatch)
    assert first.exit_code == 0, first.output
    # baseline, lidar, 3 calibrators and their 2 x 3 resamples
    assert "11 evaluated, 0 re-used" in first.output and "@r" not in first.output  # resample rows not printed
    metrics = project / layout.results("metrics", "clean", 0)
    resampled = sorted(p.name for p in (metrics / "resamples").iterdir())
    assert resampled == sorted(f"{resample_head(c, k)}.json" for c in ("temps", "metac", "metac_keep") for k in range(2))
    assert not (project / layout.results("states", "clean", 0) / "resamples").exists()  # metrics only
    assert (project / layout.result("states", "clean", "lidar", 0)).is_file()
    assert (project / layout.result("samples", "clean", "lidar", 0)).is_file()
    docs = {h: json.loads((metrics / f"{h}.json").read_text()) for h in ("baseline", "lidar", "metac", "metac_keep")}
    assert docs["lidar"]["run"]["base_model"] == "lidar"
    assert docs["lidar"]["metrics"]["ece_sem"] != docs["baseline"]["metrics"]["ece_sem"]  # another network (tiny: both near the prior)
    assert docs["metac_keep"]["metrics"]["iou"] == docs["baseline"]["metrics"]["iou"]  # the argmax is kept
    assert docs["metac_keep"]["metrics"]["miou"] == docs["baseline"]["metrics"]["miou"]
    # Fewer resamples: the extra ones are removed, the rest re-used; other conditions get none.
    again = evaluate(project, monkeypatch, "--set", "calibrate.resamples=1")
    assert again.exit_code == 0, again.output
    assert "0 evaluated, 8 re-used" in again.output
    assert sorted(p.name for p in (metrics / "resamples").iterdir()) == sorted(
        f"{resample_head(c, 0)}.json" for c in ("temps", "metac", "metac_keep"))
    # The report's two blocks from these files.
    spread = calibrator_spread(project / layout.metrics, ["temps", "metac", "metac_keep"], seeds=[0])
    assert spread["resamples"] == 1 and spread["calibrators"]["temps"]["ece_sem"]["n"] == 1
    assert spread["calibrators"]["temps"]["ece_sem"]["single"] == docs_metric(metrics, "temps", "ece_sem")
    table = lidar_table(project / layout.metrics, project / layout.states, lidar=["lidar"], seeds=[0],
                        intervals=IntervalSettings())
    assert table["missing"] == [] and table["rows"]["lidar"]["iou"]["value"] == docs["lidar"]["metrics"]["iou"]
    assert table["rows"]["lidar"]["iou"]["low"] is None  # the tiny val is one street: the street jackknife has no interval
    assert table["verdicts"]["lidar"]["verdict"] in ("supported", "partly supported", "mixed", "contradicted", "not resolved")
    assert sorted(sum((table["verdicts"]["lidar"][k] for k in ("better", "worse", "not_resolved")), [])) == sorted(RELIABILITY)


def docs_metric(folder: Path, head: str, metric: str) -> float:
    return json.loads((folder / f"{head}.json").read_text())["metrics"][metric]


def test_params_keep_lidar_models_out_of_the_camera_conditions() -> None:
    from pipeline.params import ParamsError

    with pytest.raises(ParamsError, match="list it in evaluate.lidar"):
        load_all(TINY, ["evaluate.models=[baseline, lidar]"])
    with pytest.raises(ParamsError, match="needs method lidar"):
        load_all(TINY, ["evaluate.lidar=[reliocc_abs]"])
    with pytest.raises(ParamsError, match="in both models and lidar"):
        load_all(TINY, ["evaluate.lidar=[baseline]"])
    with pytest.raises(ParamsError, match="resamples"):
        load_all(TINY, ["calibrate.resamples=-1"])
    assert load_all(TINY, ["evaluate.lidar=[]"]).evaluate.lidar == []
