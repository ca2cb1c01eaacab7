"""Official-format predictions (``FFFFFF.label`` + ``FFFFFF.conf.npz``): parity with the official rule,
with the npz of probabilities, and one clear line for every bad input."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch
from typer.testing import CliRunner

from pipeline.cli import app
from reliocc.classes import CLASS_NAMES
from reliocc.data.grid import VoxelGrid
from reliocc.data.manifest import grid_to_json, write_manifest
from reliocc.data.semantickitti import write_voxels
from reliocc.errors import DataFormatError
from reliocc.metrics.accumulators import OccupancyMetrics
from reliocc.metrics.label_predictions import (
    LabelPrediction, PREDICTABLE_RAW_IDS, confusion_of, prediction_probabilities, raw_to_classes,
    semantickitti_scores, without_confidence,
)

ROOT = Path(__file__).resolve().parents[2]
PARAMS = ROOT / "configs" / "tiny.yaml"
GRID = VoxelGrid(shape=(16, 16, 8), voxel_size=3.2, origin=(0.0, -25.6, -2.0))
FRAMES = {"08": [0, 5], "09": [0]}

# semantic-kitti.yaml's learning_map, transcribed here from the published file (independent of reliocc.classes).
OFFICIAL_LEARNING_MAP = {
    0: 0, 1: 0, 10: 1, 11: 2, 13: 5, 15: 3, 16: 5, 18: 4, 20: 5, 30: 6, 31: 7, 32: 8, 40: 9, 44: 10, 48: 11,
    49: 12, 50: 13, 51: 14, 52: 0, 60: 9, 70: 15, 71: 16, 72: 17, 80: 18, 81: 19, 99: 0, 252: 1, 253: 7,
    254: 6, 255: 8, 256: 5, 257: 5, 258: 4, 259: 5,
}
# learning_map_inv: training id -> raw id (what save_pred writes).
OFFICIAL_INV = [0, 10, 11, 15, 18, 20, 30, 31, 32, 40, 44, 48, 49, 50, 51, 70, 71, 72, 80, 81]
GT_RAW_IDS = np.array(sorted(OFFICIAL_LEARNING_MAP), dtype=np.uint16)  # ignored classes (1, 52, 99) included


def naive_official_scores(gt_stems: list[Path], pred_files: list[Path]) -> dict[str, float]:
    """evaluate_completion.py's rule, re-implemented from its documented behaviour with plain numpy.

    remap: a lookup table of max(raw)+100 zeros, learning_map written into it, every 0 -> 255, then
    raw 0 -> 0 again; voxels whose remapped ground truth is 255 or whose .invalid bit is set are left
    out; a 20 x 20 confusion matrix [pred, gt]; iou_completion = sum(conf[1:, 1:]) / (sum(conf) -
    conf[0, 0]); class IoU tp / (tp + fp + fn + 1e-15); iou_mean over classes 1..19.
    """
    lut = np.zeros(max(OFFICIAL_LEARNING_MAP) + 100, dtype=np.int32)
    lut[list(OFFICIAL_LEARNING_MAP)] = list(OFFICIAL_LEARNING_MAP.values())
    lut[lut == 0] = 255
    lut[0] = 0
    conf = np.zeros((20, 20), dtype=np.int64)
    for stem, pred_file in zip(gt_stems, pred_files):
        gt = lut[np.fromfile(str(stem) + ".label", dtype=np.uint16)]
        packed = np.fromfile(str(stem) + ".invalid", dtype=np.uint8)
        invalid = np.zeros(packed.size * 8, dtype=np.uint8)
        for bit in range(8):  # most significant bit first
            invalid[bit::8] = (packed >> (7 - bit)) & 1
        pred = lut[np.fromfile(pred_file, dtype=np.uint16)]
        keep = (gt != 255) & (invalid != 1)
        np.add.at(conf, (pred[keep], gt[keep]), 1)
    tp = np.diag(conf)
    fp = conf.sum(axis=1) - tp
    fn = conf.sum(axis=0) - tp
    jaccard = tp / (tp + fp + fn + 1e-15)
    scores = {"iou_completion": float(np.sum(conf[1:, 1:]) / (np.sum(conf) - conf[0, 0])),
              "iou_mean": float(jaccard[1:].mean())}
    scores.update({f"iou_{CLASS_NAMES[c]}": float(jaccard[c]) for c in range(1, 20)})
    return scores


def _tree(tmp_path: Path, rng: np.random.Generator, grid: VoxelGrid = GRID, frames: dict = FRAMES,
          manifest: bool = True) -> dict:
    """A SemanticKITTI-format tree with every raw id of learning_map in the ground truth."""
    data = tmp_path / "dataset"
    stems = {}
    for seq, numbers in frames.items():
        for frame in numbers:
            p = np.full(GT_RAW_IDS.size, 1.0)
            p[GT_RAW_IDS == 0] = GT_RAW_IDS.size  # about half empty
            raw = rng.choice(GT_RAW_IDS, size=grid.shape, p=p / p.sum()).astype(np.uint16)
            invalid = rng.random(grid.shape) < 0.1
            stem = data / "sequences" / seq / "voxels" / f"{frame:06d}"
            write_voxels(stem, raw, invalid)
            stems[(seq, frame)] = stem
    if manifest:
        write_manifest(data, {
            "format": "semantickitti", "kind": "synthetic", "root": ".", "version": 1, "grid": grid_to_json(grid),
            "splits": {"val": {"sequences": list(frames)}, "train": {"sequences": []}, "calib": {"sequences": []}},
        })
    return {"data": data, "stems": stems}


def _probs(rng: np.random.Generator, shape: tuple[int, ...]) -> np.ndarray:
    """(20, X, Y, Z) float32 softmax probabilities, confident enough that empty and classes compete."""
    logits = rng.normal(size=(20, *shape)) * 2.5
    logits[0] += 1.0
    return torch.softmax(torch.from_numpy(logits.astype(np.float32)), 0).numpy()


def _write_predictions(pred_dir: Path, stems: dict, probs: dict, *, conf_dtype=np.float32, with_conf: bool = True,
                       npz_dir: Path | None = None) -> dict:
    """Write each frame's argmax as raw ids (learning_map_inv, as save_pred) and, optionally, its confidences."""
    files = {}
    for key in sorted(stems):
        seq, frame = key
        folder = pred_dir / "sequences" / seq / "predictions"
        folder.mkdir(parents=True, exist_ok=True)
        p = probs[key]
        argmax = p.argmax(0)
        path = folder / f"{frame:06d}.label"
        np.asarray(OFFICIAL_INV, dtype=np.uint16)[argmax].astype("<u2").tofile(path)
        files[key] = path
        if with_conf:
            np.savez_compressed(folder / f"{frame:06d}.conf.npz", confidence=p.max(0).astype(conf_dtype),
                                p_empty=p[0].astype(conf_dtype))
        if npz_dir is not None:
            other = npz_dir / "sequences" / seq / "predictions"
            other.mkdir(parents=True, exist_ok=True)
            np.savez(other / f"{frame:06d}.npz", probs=p)
    return files


def _run(pred_dir: Path, data: Path, out: Path, *extra: str):
    return CliRunner().invoke(app, ["evaluate", "predictions", str(pred_dir), "--data", str(data), "--out", str(out),
                                    "--params", str(PARAMS), *extra])


def _all_probs(rng: np.random.Generator, stems: dict, shape: tuple[int, ...]) -> dict:
    return {key: _probs(rng, shape) for key in sorted(stems)}


# ----------------------------------------------------------------------------- parity


def test_label_predictions_give_the_official_scores_exactly(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    tree = _tree(tmp_path, rng)
    probs = _all_probs(rng, tree["stems"], GRID.shape)
    files = _write_predictions(tmp_path / "preds", tree["stems"], probs, with_conf=False)
    out = tmp_path / "m.json"
    result = _run(tmp_path / "preds", tree["data"], out)
    assert result.exit_code == 0, result.output
    record = json.loads(out.read_text())
    keys = sorted(tree["stems"])
    expected = naive_official_scores([tree["stems"][k] for k in keys], [files[k] for k in keys])
    assert record["semantickitti"] == expected  # bit for bit, every class
    assert record["metrics"]["iou"] == expected["iou_completion"]
    assert record["metrics"]["miou"] == expected["iou_mean"]
    assert record["run"]["format"] == "label" and record["run"]["inputs"] == ["label"]
    assert record["run"]["confidence"] is False
    metrics = record["metrics"]
    for key in ("ece_geo", "ece_sem", "prr_geo", "prr_sem", "prr_sem_occupied"):
        assert metrics[key] is None and "conf.npz" in metrics["undefined"][key]
    assert "PRR and ECE not computed" in result.output


def test_a_real_size_tree_matches_the_official_rule(tmp_path: Path) -> None:
    """256 x 256 x 32 (what the official script assumes), no manifest: a bare SemanticKITTI dataset/ folder."""
    rng = np.random.default_rng(1)
    grid = VoxelGrid()
    tree = _tree(tmp_path, rng, grid=grid, frames={"08": [0]}, manifest=False)
    raw = rng.choice(np.array(PREDICTABLE_RAW_IDS, dtype=np.uint16), size=grid.shape)
    raw[rng.random(grid.shape) < 0.6] = 0
    folder = tmp_path / "preds" / "sequences" / "08" / "predictions"
    folder.mkdir(parents=True)
    raw.astype("<u2").tofile(folder / "000000.label")
    out = tmp_path / "m.json"
    result = _run(tmp_path / "preds", tree["data"], out, "--set", 'data.splits.val=["08"]')
    assert result.exit_code == 0, result.output
    record = json.loads(out.read_text())
    expected = naive_official_scores([tree["stems"][("08", 0)]], [folder / "000000.label"])
    assert record["semantickitti"] == expected
    assert record["metrics"]["iou"] == expected["iou_completion"] and record["metrics"]["miou"] == expected["iou_mean"]
    assert record["run"]["grid"] == [256, 256, 32]


@pytest.mark.parametrize("conf_dtype", [np.float32, np.float16])
def test_confidence_files_give_the_metrics_of_the_probabilities(tmp_path: Path, conf_dtype) -> None:
    rng = np.random.default_rng(2)
    tree = _tree(tmp_path, rng)
    probs = _all_probs(rng, tree["stems"], GRID.shape)
    if conf_dtype == np.float16:  # what the npz equivalent of a float16 confidence file is: round-tripped values
        for key, p in probs.items():
            conf, p_empty = p.max(0).astype(np.float16).astype(np.float32), p[0].astype(np.float16).astype(np.float32)
            probs[key] = (p, conf, p_empty)
    _write_predictions(tmp_path / "labels", tree["stems"],
                       {k: (v[0] if isinstance(v, tuple) else v) for k, v in probs.items()}, conf_dtype=conf_dtype,
                       npz_dir=tmp_path / "npz")
    out_label, out_npz = tmp_path / "label.json", tmp_path / "npz.json"
    assert _run(tmp_path / "labels", tree["data"], out_label).exit_code == 0
    assert _run(tmp_path / "npz", tree["data"], out_npz).exit_code == 0
    label = json.loads(out_label.read_text())["metrics"]
    npz = json.loads(out_npz.read_text())["metrics"]
    assert json.loads(out_label.read_text())["run"]["inputs"] == ["label", "conf"]
    assert label["iou"] == npz["iou"] and label["miou"] == npz["miou"]
    assert label["per_class_iou"] == npz["per_class_iou"]
    keys = ("ece_geo", "ece_sem", "ece_sem_occupied", "prr_geo", "prr_sem", "prr_sem_occupied")
    if conf_dtype == np.float32:  # the same float32 top-1 and p_empty: every tally, so every number, is equal
        for key in keys:
            assert label[key] == npz[key], key
        assert label["reliability"] == npz["reliability"] and label["rejection"] == npz["rejection"]
    else:  # float16 storage moves each confidence by < 2^-11 relative
        for key in keys:
            assert label[key] == pytest.approx(npz[key], abs=2e-3), key


def test_the_reconstructed_distribution_keeps_top1_and_p_empty() -> None:
    rng = np.random.default_rng(3)
    p = _probs(rng, (6, 5, 4))
    argmax = p.argmax(0).astype(np.uint8)
    pred = LabelPrediction(classes=argmax, confidence=p.max(0), p_empty=p[0].copy())
    q = prediction_probabilities(pred)
    assert q.dtype == np.float32 and q.shape == p.shape
    np.testing.assert_array_equal(q.argmax(0), argmax)
    np.testing.assert_array_equal(q.max(0), p.max(0))
    np.testing.assert_array_equal(q[0], p[0])
    assert np.abs(q.sum(0) - 1).max() < 1e-5
    # float16 tie on an occupied voxel: p_empty == confidence keeps the .label's class
    tie = LabelPrediction(classes=np.array([[[3]]], np.uint8), confidence=np.array([[[0.4]]], np.float32),
                          p_empty=np.array([[[0.4]]], np.float32))
    t = prediction_probabilities(tie)
    assert t.argmax(0).item() == 3 and t[3].item() == np.float32(0.4) and t[0].item() < np.float32(0.4)
    one_hot = prediction_probabilities(LabelPrediction(classes=argmax))
    assert one_hot.dtype == np.float16 and (one_hot.argmax(0) == argmax).all() and (one_hot.sum(0) == 1).all()


def test_scores_follow_the_official_arithmetic_for_tiny_unions() -> None:
    """A class whose union is 1..15 voxels gets the official + 1e-15; absent classes score 0."""
    conf = np.zeros((20, 20), np.int64)
    conf[0, 0] = 50
    conf[1, 1], conf[1, 0] = 3, 6  # union 9: 3 / (9 + 1e-15) is not 3 / 9 in float64
    scores = semantickitti_scores(conf)
    assert scores["iou_car"] == 3 / (9 + 1e-15) != 3 / 9
    assert scores["iou_road"] == 0.0
    assert scores["iou_completion"] == 3 / 9
    assert scores["iou_mean"] == float(np.array([3 / (9 + 1e-15)] + [0.0] * 18).mean())


def test_confusion_leaves_out_ignored_voxels() -> None:
    classes = np.array([0, 1, 2, 1], np.uint8)
    labels = np.array([0, 1, 255, 2], np.uint8)
    conf = confusion_of(classes, labels)
    assert conf.sum() == 3 and conf[0, 0] == 1 and conf[1, 1] == 1 and conf[2, 1] == 1


def test_without_confidence_marks_every_calibration_number() -> None:
    metrics = OccupancyMetrics(prr_bins=100)
    probs = torch.zeros(1, 20, 2, 1, 1)
    probs[0, 0] = 1
    metrics.update(probs, torch.tensor([0, 1]).view(1, 2, 1, 1))
    out = without_confidence(metrics.compute())
    assert out["iou"] == 0.0 or out["iou"] != out["iou"]
    nan_keys = [k for k in out if k.startswith(("ece_", "prr_"))]
    assert nan_keys and all(out[k] != out[k] for k in nan_keys)
    assert all("conf.npz" in out["undefined"][k] for k in nan_keys)
    assert out["reliability"] == {} and out["rejection"] == {}


# ----------------------------------------------------------------------------- bad inputs


def test_learning_space_ids_are_refused_with_the_fix() -> None:
    with pytest.raises(DataFormatError, match="learning-space ids 0..19") as info:
        raw_to_classes(np.array([0, 1, 9, 13, 19], np.uint16), source="x.label")
    assert "learning_map_inv" in str(info.value) and "\n" not in str(info.value)
    with pytest.raises(DataFormatError, match="ignored classes"):
        raw_to_classes(np.array([0, 10, 52], np.uint16), source="x.label")
    with pytest.raises(DataFormatError, match="expected raw ids that learning_map sends"):
        raw_to_classes(np.array([0, 400], np.uint16), source="x.label")
    np.testing.assert_array_equal(raw_to_classes(np.array([0, 10, 252, 255, 60], np.uint16)), [0, 1, 1, 8, 9])


def _bad_case(tmp_path: Path, case: str) -> tuple[Path, Path, str]:
    """A tree and predictions with one defect; returns (pred dir, data, text the error must hold)."""
    rng = np.random.default_rng(4)
    tree = _tree(tmp_path, rng)
    probs = _all_probs(rng, tree["stems"], GRID.shape)
    pred = tmp_path / "preds"
    _write_predictions(pred, tree["stems"], probs)
    folder = pred / "sequences" / "08" / "predictions"
    label, conf = folder / "000005.label", folder / "000005.conf.npz"
    n = int(np.prod(GRID.shape))
    if case == "learning_ids":
        probs[("08", 5)].argmax(0).astype("<u2").tofile(label)  # forgot learning_map_inv
        return pred, tree["data"], "learning-space ids 0..19"
    if case == "wrong_size":
        np.zeros(n // 8, "<u2").tofile(label)  # the 1:2 grid
        return pred, tree["data"], f"expected {2 * n} (uint16 per voxel of the 16x16x8 grid) (that is the 1:2 grid 8x8x4"
    if case == "uint8":
        np.zeros(n, np.uint8).tofile(label)
        return pred, tree["data"], "1 byte per voxel (uint8?)"
    if case == "extra_label":
        np.zeros(n, "<u2").tofile(folder / "000003.label")
        return pred, tree["data"], "extra prediction files (frames without labels in the ground truth)"
    if case == "missing_label":
        label.unlink()
        conf.unlink()
        return pred, tree["data"], "missing prediction files"
    p = probs[("08", 5)]
    good = {"confidence": p.max(0), "p_empty": p[0]}
    if case == "nan":
        good["confidence"] = good["confidence"].copy()
        good["confidence"][1, 2, 3] = np.nan
        np.savez(conf, **good)
        return pred, tree["data"], "'confidence' holds 1 NaN/inf values (first at voxel (1, 2, 3))"
    if case == "out_of_range":
        good["p_empty"] = good["p_empty"] * 2.0
        np.savez(conf, **good)
        return pred, tree["data"], "'p_empty' holds"
    if case == "shape":
        np.savez(conf, confidence=good["confidence"][:, :, :4], p_empty=good["p_empty"])
        return pred, tree["data"], "'confidence' has shape (16, 16, 4); expected (16, 16, 8) or (2048,)"
    if case == "missing_key":
        np.savez(conf, confidence=good["confidence"])
        return pred, tree["data"], "no 'p_empty' array"
    if case == "conf_for_some":
        conf.unlink()
        return pred, tree["data"], "confidence files beside 2 of 3 .label files"
    if case == "inconsistent":
        swapped = {"confidence": good["p_empty"], "p_empty": good["confidence"]}
        np.savez(conf, **swapped)
        return pred, tree["data"], "voxels labelled"
    raise AssertionError(case)


@pytest.mark.parametrize("case", ["learning_ids", "wrong_size", "uint8", "extra_label", "missing_label", "nan",
                                  "out_of_range", "shape", "missing_key", "conf_for_some", "inconsistent"])
def test_bad_inputs_give_one_line_and_no_metrics_file(tmp_path: Path, case: str) -> None:
    pred, data, text = _bad_case(tmp_path, case)
    out = tmp_path / "m.json"
    result = _run(pred, data, out)
    assert result.exit_code == 1, result.output
    message = result.output.strip()
    assert message.startswith("error:") and message.count("\n") == 0, message
    assert text in message, message
    assert not out.exists()


def test_mixed_formats_and_grid_downsample_are_refused(tmp_path: Path) -> None:
    rng = np.random.default_rng(5)
    tree = _tree(tmp_path, rng)
    probs = _all_probs(rng, tree["stems"], GRID.shape)
    _write_predictions(tmp_path / "preds", tree["stems"], probs, npz_dir=tmp_path / "preds")
    result = _run(tmp_path / "preds", tree["data"], tmp_path / "m.json")
    assert result.exit_code == 1 and "expected one format" in result.output
    _write_predictions(tmp_path / "only", tree["stems"], probs)
    result = _run(tmp_path / "only", tree["data"], tmp_path / "m.json", "--grid-downsample", "2")
    assert result.exit_code == 1 and ".label predictions are at the label grid" in result.output
    assert not (tmp_path / "m.json").exists()


def test_raw_of_class_is_learning_map_inv() -> None:
    from reliocc.metrics.label_predictions import RAW_OF_CLASS
    assert RAW_OF_CLASS.tolist() == OFFICIAL_INV


def test_the_writer_round_trips_through_the_reader(tmp_path: Path) -> None:
    from reliocc.metrics.label_predictions import LabelPredictionFile, read_label_prediction, write_label_prediction
    rng = np.random.default_rng(6)
    p = _probs(rng, GRID.shape)
    sigma = rng.lognormal(size=GRID.shape).astype(np.float32)
    label, conf = write_label_prediction(tmp_path, "08", 5, torch.from_numpy(p), dtype=np.float32, uncertainty=sigma)
    assert label.name == "000005.label" and conf.name == "000005.conf.npz"
    item = LabelPredictionFile(sequence="08", frame=5, path=label, confidence_path=conf, has_uncertainty=True)
    back = read_label_prediction(item, GRID.shape)
    np.testing.assert_array_equal(back.classes, p.argmax(0))
    np.testing.assert_array_equal(back.confidence, p.max(0))
    np.testing.assert_array_equal(back.p_empty, p[0])
    np.testing.assert_array_equal(back.uncertainty, sigma)
    np.testing.assert_array_equal(np.fromfile(label, "<u2"), np.asarray(OFFICIAL_INV)[p.argmax(0)].reshape(-1))
    write_label_prediction(tmp_path, "08", 10, p)  # float16: still consistent with its .label
    half = read_label_prediction(LabelPredictionFile(sequence="08", frame=10, path=label.with_name("000010.label"),
                                                     confidence_path=conf.with_name("000010.conf.npz"),
                                                     has_uncertainty=False), GRID.shape)
    assert np.abs(half.confidence - p.max(0)).max() < 1e-3
