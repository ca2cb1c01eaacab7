"""``reliocc calibrate`` on a tiny synthetic tree and an untrained (but real) baseline checkpoint."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
from typer.testing import CliRunner

from pipeline.cli import app
from reliocc.calibration.config import METHOD_SECTIONS
from reliocc.calibration.files import load_calibrator
from reliocc.errors import CheckpointError
from tests.params_sections import load_all

ROOT = Path(__file__).resolve().parents[2]
TINY = str(ROOT / "configs/tiny.yaml")
SMALL_DATA = [
    "--set", "data.synthetic.frames_per_sequence=5",
    "--set", "data.synthetic.first_label=0",
    "--set", "data.synthetic.sequences={train: 1, calib: 1, val: 1}",
]
FAST = ["--set", "calibrate.fit.steps=15", "--set", "calibrate.fit.batch_size=256", "--set", "calibrate.fit.log_every=5"]


def invoke(*args: str):
    return CliRunner().invoke(app, list(args))


@pytest.fixture(scope="module")
def setup(tmp_path_factory: pytest.TempPathFactory) -> dict[str, Path]:
    """A 3-frame synthetic dataset and a baseline checkpoint with its initial weights (no training)."""
    from reliocc.data.dataset import open_split
    from reliocc.models.checkpoint import save_checkpoint
    from reliocc.models.factory import build_model

    folder = tmp_path_factory.mktemp("calibrate")
    data = folder / "dataset"
    result = invoke("data", "prepare", "--params", TINY, *SMALL_DATA, "--out", str(data))
    assert result.exit_code == 0, result.output
    stereo = folder / "stereo"
    result = invoke("stereo", "dataset", "--params", TINY, "--data", str(data), "--out", str(stereo))
    assert result.exit_code == 0, result.output
    p = load_all(TINY)
    dataset, fingerprint = open_split(data, "calib", window=p.data.window, image_size=p.data.image_size,
                                      grid_downsample=p.data.grid_downsample, stereo_root=stereo)
    net = build_model("baseline", dataset.model_grid, architecture=p.models.architecture,
                      method=p.models.online["baseline"], seed=3)
    checkpoint = folder / "baseline.pt"
    save_checkpoint(checkpoint, net, data_manifest_sha256=fingerprint)
    other = folder / "other.pt"
    save_checkpoint(other, net, data_manifest_sha256="sha256:" + "0" * 64)
    return {"data": data, "stereo": stereo, "checkpoint": checkpoint, "other": other, "folder": folder}


def calibrate(setup: dict[str, Path], *args: str):
    return invoke("calibrate", "--params", TINY, *FAST, "--checkpoint", str(setup["checkpoint"]),
                  "--data", str(setup["data"]), "--stereo", str(setup.get("stereo", setup["data"])), *args)


@pytest.mark.slow  # builds a synthetic dataset once (~10 s) for the module
def test_one_method(setup, tmp_path: Path) -> None:
    out = tmp_path / "temps.pt"
    result = calibrate(setup, "--method", "temps", "--out", str(out))
    assert result.exit_code == 0, result.output
    assert "calib scans" in result.output and "temps: 15 steps in" in result.output
    assert "NLL" in result.output and "ECE" in result.output and "argmax changed 0.00%" in result.output
    cal = load_calibrator(out)
    meta = cal.meta
    assert meta["split"] == "calib" and meta["method"] == "temps" and meta["fit"]["steps"] == 15
    assert meta["after"]["nll"] <= meta["before"]["nll"] + 1e-6  # NLL is what the fit lowers
    from reliocc.models.checkpoint import file_sha256

    assert meta["base_checkpoint_sha256"] == file_sha256(setup["checkpoint"])
    assert load_calibrator(out, base_checkpoint_sha256=meta["base_checkpoint_sha256"]).name == "temps"
    with pytest.raises(CheckpointError, match="fitted on network"):
        load_calibrator(out, base_checkpoint_sha256="f" * 64)


@pytest.mark.slow  # builds a synthetic dataset once (~10 s) for the module
def test_all_methods_from_one_pass_are_byte_identical_on_rerun(setup, tmp_path: Path) -> None:
    first, second = tmp_path / "a", tmp_path / "b"
    logs = tmp_path / "train"
    result = calibrate(setup, "--all", "--out-dir", str(first), "--log-dir", str(logs))
    assert result.exit_code == 0, result.output
    assert result.output.count("frozen baseline") == 1  # one pass of the network for all methods
    for name in METHOD_SECTIONS:
        cal = load_calibrator(first / f"{name}.pt")
        assert cal.name == name and cal.meta["preserves_argmax"] == cal.preserves_argmax
        if cal.preserves_argmax:
            assert cal.meta["after"]["argmax_changed"] == 0.0
        # The fitting curve, one row per 5 steps, in the reports/train CSV layout the report reads.
        lines = (logs / f"{name}.csv").read_text().splitlines()
        header = lines[0].split(",")
        assert header[:2] == ["epoch", "loss"] and header[-1] == "lr" and len(lines) == 1 + 3
        assert ("ru" in header) is (name in ("reliocc_cal", "reliocc_cal_rel", "reliocc_cal_noaffine"))
    # The same methods fitted one at a time draw the same streams: identical files.
    result = calibrate(setup, "--method", "reliocc_cal", "--method", "metac", "--out-dir", str(second))
    assert result.exit_code == 0, result.output
    for name in ("reliocc_cal", "metac"):
        assert (first / f"{name}.pt").read_bytes() == (second / f"{name}.pt").read_bytes()


@pytest.mark.slow  # builds a synthetic dataset once (~10 s) for the module
def test_calibrator_runs_in_the_evaluation_engine(setup, tmp_path: Path) -> None:
    from torch.utils.data import DataLoader

    from reliocc.data.dataset import collate_samples, open_split
    from reliocc.engine.infer import run_evaluation
    from reliocc.models.checkpoint import load_checkpoint

    result = calibrate(setup, "--method", "reliocc_cal", "--method", "depts", "--out-dir", str(tmp_path))
    assert result.exit_code == 0, result.output
    p = load_all(TINY)
    dataset, _ = open_split(setup["data"], "calib", window=p.data.window, image_size=p.data.image_size,
                            grid_downsample=p.data.grid_downsample, stereo_root=setup["stereo"])
    net, _ = load_checkpoint(setup["checkpoint"])
    heads = {"model": None, **{n: load_calibrator(tmp_path / f"{n}.pt") for n in ("reliocc_cal", "depts")}}
    loader = DataLoader(dataset, batch_size=1, collate_fn=collate_samples)
    metrics = run_evaluation(net, loader, "cpu", calibrators=heads).metrics
    assert set(metrics) == {"model", "reliocc_cal", "depts"}
    # DeptS keeps the argmax: the accuracy metrics are the raw model's.
    assert metrics["depts"]["miou"] == pytest.approx(metrics["model"]["miou"], nan_ok=True)
    assert metrics["depts"]["iou"] == pytest.approx(metrics["model"]["iou"])


@pytest.mark.parametrize(("args", "message"), [
    (["--method", "tempz", "--out", "x.pt"], "unknown calibration method"),
    (["--all", "--out", "x.pt"], "--out names one file"),
    (["--all", "--method", "temps"], "either --all or --method"),
    (["--set", "evaluate.calibrators=[]"], "evaluate.calibrators is empty"),
    (["--method", "temps", "--method", "temps"], "given twice"),
    (["--all", "--log", "x.csv"], "--log names one file"),
])
def test_bad_options_are_one_line_errors(tmp_path: Path, args: list[str], message: str) -> None:
    # Options are checked before any file is read: no dataset or checkpoint needed.
    result = calibrate({"checkpoint": tmp_path / "none.pt", "data": tmp_path / "none"}, *args)
    assert result.exit_code == 1
    lines = [line for line in result.output.splitlines() if line.strip()]
    assert len(lines) == 1 and message in lines[0]


@pytest.mark.slow  # builds a synthetic dataset once (~10 s) for the module
def test_bad_checkpoints_are_one_line_errors(setup, tmp_path: Path) -> None:
    for checkpoint, message in [(tmp_path / "missing.pt", "not found"), (setup["other"], "manifest sha256")]:
        result = invoke("calibrate", "--params", TINY, *FAST, "--method", "temps", "--checkpoint", str(checkpoint),
                        "--data", str(setup["data"]), "--stereo", str(setup["stereo"]), "--out", str(tmp_path / "t.pt"))
        assert result.exit_code == 1 and message in result.output, result.output
        assert len(result.output.strip().splitlines()) == 1
    assert not (tmp_path / "t.pt").exists()
