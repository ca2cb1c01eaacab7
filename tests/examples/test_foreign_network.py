"""examples/foreign_network.py: a network that is not ours, trained with L_au + L_ru, calibrated, scored (CI runs it)."""

from __future__ import annotations

import ast
import json
import math
import subprocess
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from pipeline.cli import app
from reliocc.data.synthetic.config import SyntheticConfig
from reliocc.data.synthetic.writer import generate_dataset

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "foreign_network.py"
CONFIG = SyntheticConfig(seed=5, sequences={"train": 1, "calib": 1, "val": 1}, frames_per_sequence=11, label_every=5,
                         image_width=320, image_height=96, grid=(64, 64, 8), sweep_step_m=4.0)


@pytest.fixture(scope="module")
def run(tmp_path_factory: pytest.TempPathFactory) -> dict:
    folder = tmp_path_factory.mktemp("foreign_network")
    generate_dataset(folder / "dataset", CONFIG)
    done = subprocess.run([sys.executable, str(EXAMPLE), "--data", str(folder / "dataset"), "--out",
                           str(folder / "summary.json"), "--steps", "6", "--calib-steps", "30", "--predictions",
                           str(folder / "predictions")], capture_output=True, text=True, cwd=ROOT)
    assert done.returncode == 0, done.stderr
    return {"folder": folder, "summary": json.loads((folder / "summary.json").read_text()), "stdout": done.stdout}


def test_it_uses_reliocc_only_through_the_public_api() -> None:
    modules = set()
    for node in ast.walk(ast.parse(EXAMPLE.read_text())):
        if isinstance(node, ast.ImportFrom) and (node.module or "").startswith("reliocc"):
            modules |= {f"{node.module}.{a.name}" if node.module == "reliocc" else node.module for a in node.names}
        elif isinstance(node, ast.Import):
            modules |= {a.name for a in node.names if a.name.startswith("reliocc")}
    assert modules == {"reliocc.api", "reliocc.data.dataset"}  # the API, and our loader for the data


def test_training_calibration_and_scores(run: dict) -> None:
    s = run["summary"]
    train = s["train"]
    assert train["steps"] == 6 and all(math.isfinite(train["last"][k]) for k in ("loss", "ce", "au", "ru"))
    assert train["last"]["loss"] < train["first"]["loss"]
    assert s["calibration"]["steps"] == 30 and s["calibration"]["voxels"] > 0
    softmax, calibrated = s["val"]["softmax"], s["val"]["reliocc_cal"]
    assert {"iou", "miou", "ece_sem", "prr_sem", "prr_sem_sigma", "prr_geo_sigma"} <= set(softmax)
    assert "prr_sem_sigma" not in calibrated and 0 <= calibrated["ece_sem"] <= 1
    assert "ReliOcc-Cal" in run["stdout"]


def test_its_official_format_predictions_score_the_same(run: dict) -> None:
    out = run["folder"] / "metrics.json"
    result = CliRunner().invoke(app, ["evaluate", "predictions", str(run["folder"] / "predictions"), "--data",
                                      str(run["folder"] / "dataset"), "--out", str(out), "--params",
                                      str(ROOT / "configs" / "tiny.yaml")])
    assert result.exit_code == 0, result.output
    scored = json.loads(out.read_text())
    calibrated = run["summary"]["val"]["reliocc_cal_label_grid"]
    assert scored["run"]["inputs"] == ["label", "conf"] and scored["run"]["num_samples"] == 3
    assert scored["metrics"]["iou"] == pytest.approx(calibrated["iou"], abs=1e-12)
    assert scored["metrics"]["miou"] == pytest.approx(calibrated["miou"], abs=1e-12)
    for key in ("ece_sem", "ece_geo", "prr_sem", "prr_geo"):  # float16 confidence files: within their rounding
        assert scored["metrics"][key] == pytest.approx(calibrated[key], abs=5e-4), key  # measured: < 2e-6
