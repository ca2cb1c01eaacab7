"""``reliocc evaluate predictions`` on tiny SemanticKITTI-format trees built here."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from pipeline.cli import app
from reliocc.classes import CLASS_NAMES, RAW_ID
from reliocc.data.downsample import downsample_labels
from reliocc.data.grid import VoxelGrid
from reliocc.data.manifest import grid_to_json, write_manifest
from reliocc.data.semantickitti import write_voxels
from reliocc.metrics.accumulators import OccupancyMetrics

ROOT = Path(__file__).resolve().parents[2]
PARAMS = ROOT / "configs" / "tiny.yaml"
GRID = VoxelGrid(shape=(8, 8, 4), voxel_size=6.4, origin=(0.0, -25.6, -2.0))
FRAMES = {"08": [0, 5], "09": [0]}
RAW_OF_TRAIN = np.array([RAW_ID[name] for name in CLASS_NAMES], dtype=np.uint16)


def _labels(rng: np.random.Generator, shape: tuple[int, int, int]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(training ids with 255, raw ids, invalid mask) of one frame."""
    train = rng.choice(20, size=shape, p=np.r_[0.5, np.full(19, 0.5 / 19)]).astype(np.uint8)
    invalid = rng.random(shape) < 0.1
    raw = RAW_OF_TRAIN[train]
    expected = np.where(invalid, 255, train).astype(np.uint8)
    return expected, raw, invalid


def _tree(
    tmp_path: Path, rng: np.random.Generator, *, grid: VoxelGrid = GRID, manifest: bool = True, frames: dict = FRAMES
) -> dict:
    data = tmp_path / "dataset"
    labels = {}
    for seq, numbers in frames.items():
        for frame in numbers:
            expected, raw, invalid = _labels(rng, grid.shape)
            write_voxels(data / "sequences" / seq / "voxels" / f"{frame:06d}", raw, invalid)
            labels[(seq, frame)] = expected
    if manifest:
        write_manifest(
            data,
            {
                "format": "semantickitti", "kind": "synthetic", "root": ".", "version": 1, "grid": grid_to_json(grid),
                "splits": {"val": {"sequences": list(frames)}, "train": {"sequences": []}, "calib": {"sequences": []}},
            },
        )
    return {"data": data, "labels": labels}


def _predictions(tmp_path: Path, rng: np.random.Generator, labels: dict, factor: int = 1, *, sigma: bool = False) -> dict:
    pred_dir = tmp_path / "preds"
    arrays = {}
    for i, ((seq, frame), lab) in enumerate(sorted(labels.items())):
        shape = tuple(n // factor for n in lab.shape)
        logits = rng.normal(size=(20, *shape)).astype(np.float32) * 2
        folder = pred_dir / "sequences" / seq / "predictions"
        folder.mkdir(parents=True, exist_ok=True)
        extra = {"uncertainty": rng.lognormal(size=shape).astype(np.float16)} if sigma else {}
        if i % 2:
            np.savez_compressed(folder / f"{frame:06d}.npz", logits=logits.astype(np.float16), **extra)
            arrays[(seq, frame)] = torch.softmax(torch.from_numpy(logits.astype(np.float16).astype(np.float32)), 0)
        else:
            probs = torch.softmax(torch.from_numpy(logits), 0)
            np.savez(folder / f"{frame:06d}.npz", probs=probs.numpy(), **extra)
            arrays[(seq, frame)] = probs
        if sigma:
            arrays[(seq, frame, "sigma")] = torch.from_numpy(extra["uncertainty"].astype(np.float32))
    return {"dir": pred_dir, "probs": arrays}


def _run(*args: str) -> object:
    return CliRunner().invoke(app, ["evaluate", "predictions", *args, "--params", str(PARAMS)])


def test_evaluates_a_tiny_tree_like_the_library(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    tree = _tree(tmp_path, rng)
    preds = _predictions(tmp_path, rng, tree["labels"])
    out = tmp_path / "metrics.json"
    result = _run(str(preds["dir"]), "--data", str(tree["data"]), "--split", "val", "--out", str(out))
    assert result.exit_code == 0, result.output
    assert "prr_sem" in result.output and "miou" in result.output and "per-class IoU" in result.output
    record = json.loads(out.read_text())
    assert record["model"] == "preds" and record["condition"] == "clean"
    assert record["run"]["num_samples"] == 3 and record["run"]["inputs"] == ["logits", "probs"]
    metrics = record["metrics"]
    assert metrics["definitions_version"] and len(metrics["per_class_iou"]) == 19
    assert len(metrics["reliability"]["sem"]["count"]) == 15

    reference = OccupancyMetrics(prr_bins=10000)
    for key in sorted(tree["labels"]):
        reference.update(preds["probs"][key].unsqueeze(0), torch.from_numpy(tree["labels"][key]).unsqueeze(0))
    expected = reference.compute()
    assert metrics["num_voxels"] == expected["num_voxels"] == sum(int((v != 255).sum()) for v in tree["labels"].values())
    for key in ("iou", "miou", "precision", "recall", "ece_geo", "ece_sem", "ece_sem_occupied", "prr_geo", "prr_sem"):
        assert metrics[key] == pytest.approx(expected[key], abs=1e-6), key


def test_grid_downsample_and_uncertainty(tmp_path: Path) -> None:
    rng = np.random.default_rng(1)
    tree = _tree(tmp_path, rng)
    preds = _predictions(tmp_path, rng, tree["labels"], factor=2, sigma=True)
    out = tmp_path / "m.json"
    result = _run(str(preds["dir"]), "--data", str(tree["data"]), "--out", str(out), "--grid-downsample", "2")
    assert result.exit_code == 0, result.output
    metrics = json.loads(out.read_text())["metrics"]
    reference = OccupancyMetrics()
    for key in sorted(tree["labels"]):
        labels = torch.from_numpy(downsample_labels(tree["labels"][key], 2)).unsqueeze(0)
        reference.update(preds["probs"][key].unsqueeze(0), labels, preds["probs"][(*key, "sigma")].unsqueeze(0))
    expected = reference.compute()
    assert metrics["num_voxels"] == expected["num_voxels"]
    for key in ("miou", "prr_sem", "prr_sem_sigma", "prr_geo_sigma"):
        assert metrics[key] == pytest.approx(expected[key], abs=1e-6), key


def test_one_error_lists_missing_extra_and_bad_files(tmp_path: Path) -> None:
    rng = np.random.default_rng(2)
    tree = _tree(tmp_path, rng)
    preds = _predictions(tmp_path, rng, tree["labels"])
    folder = preds["dir"] / "sequences" / "08" / "predictions"
    (folder / "000005.npz").unlink()  # missing
    np.savez(folder / "000003.npz", probs=np.zeros((20, 8, 8, 4), np.float32))  # extra: frame without labels
    other = preds["dir"] / "sequences" / "09" / "predictions" / "000000.npz"
    np.savez(other, probs=np.zeros((20, 8, 8, 2), np.float64))  # wrong shape and dtype
    result = _run(str(preds["dir"]), "--data", str(tree["data"]), "--out", str(tmp_path / "m.json"))
    assert result.exit_code == 1
    message = result.output.strip()
    assert message.count("\n") == 0 and message.startswith("error:")
    assert "missing prediction files" in message and "000005.npz" in message
    assert "extra prediction files" in message and "000003.npz" in message
    assert "shape (20, 8, 8, 2)" in message and "float64" in message
    assert not (tmp_path / "m.json").exists()


def test_pickled_or_keyless_files_are_rejected_without_unpickling(tmp_path: Path) -> None:
    rng = np.random.default_rng(3)
    tree = _tree(tmp_path, rng)
    preds = _predictions(tmp_path, rng, tree["labels"])
    folder = preds["dir"] / "sequences" / "08" / "predictions"
    np.savez(folder / "000000.npz", probs=np.array([{"a": 1}], dtype=object))
    np.savez(folder / "000005.npz", scores=np.zeros((20, 8, 8, 4), np.float32))
    result = _run(str(preds["dir"]), "--data", str(tree["data"]), "--out", str(tmp_path / "m.json"))
    assert result.exit_code == 1
    assert "dtype object" in result.output and "neither of 'logits' and 'probs'" in result.output


def test_bad_values_name_the_file(tmp_path: Path) -> None:
    rng = np.random.default_rng(4)
    tree = _tree(tmp_path, rng)
    preds = _predictions(tmp_path, rng, tree["labels"])
    path = preds["dir"] / "sequences" / "09" / "predictions" / "000000.npz"
    np.savez(path, probs=np.full((20, 8, 8, 4), 0.5, np.float32))  # sums to 10: logits stored as probs, say
    result = _run(str(preds["dir"]), "--data", str(tree["data"]), "--out", str(tmp_path / "m.json"))
    assert result.exit_code == 1 and "000000.npz" in result.output
    assert "at 0 of 256 voxels" in result.output and "off by more than 0.001 at 256" in result.output  # the file's count
    assert "under the key 'logits'" in result.output and result.output.count("\n") == 1
    assert not (tmp_path / "m.json").exists()


def test_a_bare_semantickitti_tree_uses_params_splits(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    tree = _tree(tmp_path, rng, grid=VoxelGrid(), manifest=False, frames={"08": [0]})  # 256 x 256 x 32, no manifest
    preds = _predictions(tmp_path, rng, tree["labels"], factor=8)
    out = tmp_path / "m.json"
    result = CliRunner().invoke(
        app,
        ["evaluate", "predictions", str(preds["dir"]), "--data", str(tree["data"]), "--out", str(out),
         "--grid-downsample", "8", "--params", str(PARAMS), "--set", 'data.splits.val=["08"]'],
    )
    assert result.exit_code == 0, result.output
    record = json.loads(out.read_text())
    assert record["run"]["grid"] == [32, 32, 4] and record["run"]["sequences"] == ["08"]
    expected_labels = downsample_labels(tree["labels"][("08", 0)], 8)
    assert record["metrics"]["num_voxels"] == int((expected_labels != 255).sum())


def test_not_a_tree(tmp_path: Path) -> None:
    (tmp_path / "empty").mkdir()
    result = _run(str(tmp_path), "--data", str(tmp_path / "empty"), "--out", str(tmp_path / "m.json"))
    assert result.exit_code == 1 and "neither a reliocc dataset folder" in result.output
