"""examples/foreign_model: a model that is not ours, run as a command line and scored in the official format."""

from __future__ import annotations

import ast
import json
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from pipeline.cli import app
from reliocc.data.synthetic.config import SyntheticConfig
from reliocc.data.synthetic.writer import generate_dataset

ROOT = Path(__file__).resolve().parents[2]
EXAMPLE = ROOT / "examples" / "foreign_model"
RUN = EXAMPLE / "run.py"
CONFIG = SyntheticConfig(seed=3, sequences={"train": 0, "calib": 0, "val": 1}, frames_per_sequence=11, label_every=5,
                         image_width=320, image_height=96, grid=(64, 64, 8), sweep_step_m=4.0)
OURS = ("reliocc", "corruptions", "pipeline")


@pytest.fixture(scope="module")
def tree(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("foreign") / "dataset"
    generate_dataset(out, CONFIG)
    return out


def _model(*args: str) -> subprocess.CompletedProcess:
    return subprocess.run([sys.executable, str(RUN), *args], capture_output=True, text=True, cwd=ROOT)


def test_its_files_import_nothing_of_ours() -> None:
    files = sorted(EXAMPLE.rglob("*.py"))
    assert {f.name for f in files} >= {"run.py", "stereo_voxels.py", "kitti_files.py"}
    for path in files:
        for node in ast.walk(ast.parse(path.read_text())):
            names = []
            if isinstance(node, ast.Import):
                names = [a.name for a in node.names]
            elif isinstance(node, ast.ImportFrom):
                names = [node.module or ""]
            elif isinstance(node, ast.Call) and getattr(node.func, "attr", getattr(node.func, "id", "")) in (
                    "import_module", "__import__"):
                names = [a.value for a in node.args if isinstance(a, ast.Constant)]
            for name in names:
                assert name.split(".")[0] not in OURS, f"{path.name} imports {name}"


def test_predictions_of_a_tree_without_labels_are_scored_like_any_model(tree: Path, tmp_path: Path) -> None:
    # The model sees a copy of the tree without voxels/: it cannot read labels.
    blind = tmp_path / "blind"
    shutil.copytree(tree, blind, ignore=shutil.ignore_patterns("voxels", "depth_*", "manifest.json"))
    pred = tmp_path / "pred"
    done = _model("--dataset", str(blind), "--predictions", str(pred), "--sequences", "00", "--grid", "64", "64", "8")
    assert done.returncode == 0, done.stderr
    folder = pred / "sequences" / "00" / "predictions"
    labelled = sorted(p.stem for p in (tree / "sequences" / "00" / "voxels").glob("*.label"))
    assert labelled == ["000000", "000005", "000010"]  # every 5th frame: what the model predicts
    assert sorted(p.name for p in folder.iterdir()) == sorted(
        [f"{s}.label" for s in labelled] + [f"{s}.conf.npz" for s in labelled])
    assert all((folder / f"{s}.label").stat().st_size == 2 * 64 * 64 * 8 for s in labelled)

    out = tmp_path / "metrics.json"
    result = CliRunner().invoke(app, ["evaluate", "predictions", str(pred), "--data", str(tree), "--out", str(out),
                                      "--params", str(ROOT / "configs" / "tiny.yaml"), "--name", "foreign"])
    assert result.exit_code == 0, result.output
    record = json.loads(out.read_text())
    metrics = record["metrics"]
    assert record["run"]["inputs"] == ["label", "conf"] and record["run"]["num_samples"] == 3
    # A weak but real method: far better precision than chance, some recall, PRR above random ranking.
    assert metrics["precision"] > 0.3 and metrics["recall"] > 0.03, metrics
    assert metrics["prr_geo"] > 0.05 and 0 < metrics["ece_geo"] < 0.5, metrics
    assert metrics["iou"] == record["semantickitti"]["iou_completion"]

    again = tmp_path / "again"
    assert _model("--dataset", str(blind), "--predictions", str(again), "--sequences", "00",
                  "--grid", "64", "64", "8").returncode == 0
    for path in folder.iterdir():  # byte-identical on a second run
        assert path.read_bytes() == (again / "sequences" / "00" / "predictions" / path.name).read_bytes(), path.name


def test_fusing_previous_frames_adds_evidence(tree: Path, tmp_path: Path) -> None:
    single, fused = tmp_path / "single", tmp_path / "fused"
    for out, history in ((single, "0"), (fused, "4")):
        done = _model("--dataset", str(tree), "--predictions", str(out), "--sequences", "00", "--grid", "64", "64", "8",
                      "--history", history)
        assert done.returncode == 0, done.stderr
    occupied = [np.count_nonzero(np.fromfile(d / "sequences" / "00" / "predictions" / "000010.label", "<u2"))
                for d in (single, fused)]
    assert occupied[1] > occupied[0] > 0


@pytest.mark.parametrize("case", ["grid", "poses", "sequence"])
def test_bad_inputs_are_one_line(tree: Path, tmp_path: Path, case: str) -> None:
    args = ["--dataset", str(tree), "--predictions", str(tmp_path / "p"), "--sequences", "00", "--grid", "64", "64", "8"]
    expected = {"grid": "expected cubic voxels", "poses": "poses.txt: poses file not found",
                "sequence": "calib.txt: calibration file not found"}[case]
    if case == "grid":
        args[-3:] = ["64", "64", "16"]
    elif case == "poses":
        copy = tmp_path / "nopose"
        shutil.copytree(tree, copy, ignore=shutil.ignore_patterns("poses.txt"))
        args[1] = str(copy)
    else:
        args[5] = "07"
    done = _model(*args)
    assert done.returncode == 1 and done.stderr.startswith("error:") and done.stderr.count("\n") == 1, done.stderr
    assert expected in done.stderr
    assert not (tmp_path / "p").exists()


def test_lost_frames_give_empty_predictions_not_a_crash(tree: Path, tmp_path: Path) -> None:
    """Frame drop blackens frames: nothing matches in them, so nothing is occupied (found by the tiny pipeline)."""
    dark = tmp_path / "dark"
    shutil.copytree(tree, dark, ignore=shutil.ignore_patterns("voxels", "depth_*", "manifest.json"))
    import cv2

    for image in dark.rglob("image_*/*.png"):
        cv2.imwrite(str(image), np.zeros((CONFIG.image_height, CONFIG.image_width, 3), np.uint8))
    pred = tmp_path / "pred"
    done = _model("--dataset", str(dark), "--predictions", str(pred), "--sequences", "00", "--grid", "64", "64", "8")
    assert done.returncode == 0, done.stderr
    labels = [np.fromfile(p, dtype="<u2") for p in sorted(pred.rglob("*.label"))]
    assert labels and all((raw == 0).all() for raw in labels)
