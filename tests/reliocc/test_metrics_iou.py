"""Confusion matrix, IoU, precision/recall, mIoU (SemanticKITTI and present-only), ignore handling, argmax ties."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from reliocc.classes import CLASS_NAMES
from reliocc.metrics.accumulators import OccupancyMetrics

try:
    from test_metrics_naive import IGNORE, naive_confusion, naive_views, random_inputs, to_tensors
except ModuleNotFoundError:  # tests/reliocc became a package
    from tests.reliocc.test_metrics_naive import IGNORE, naive_confusion, naive_views, random_inputs, to_tensors


def _metrics(probs: np.ndarray, labels: np.ndarray, **kwargs) -> OccupancyMetrics:
    metrics = OccupancyMetrics(num_classes=probs.shape[1], **kwargs)
    metrics.update(*to_tensors(probs, labels))
    return metrics


def test_confusion_and_scores_match_counting() -> None:
    rng = np.random.default_rng(0)
    probs, labels = random_inputs(rng, 20_000, sharpness=1.0)
    metrics = _metrics(probs, labels)
    v = naive_views(probs, labels)
    cm = naive_confusion(v["pred"], v["labels"], 20)
    np.testing.assert_array_equal(metrics.state_dict()["confusion"].numpy(), cm)
    result = metrics.compute()

    tp, fp, fn = cm[1:, 1:].sum(), cm[0, 1:].sum(), cm[1:, 0].sum()
    assert result["iou"] == pytest.approx(tp / (tp + fp + fn), abs=1e-15)
    assert result["precision"] == pytest.approx(tp / (tp + fp), abs=1e-15)
    assert result["recall"] == pytest.approx(tp / (tp + fn), abs=1e-15)
    ious = []
    for c in range(1, 20):
        inter = cm[c, c]
        union = cm[c, :].sum() + cm[:, c].sum() - inter
        ious.append(inter / union if union else 0.0)
        assert result["per_class_iou"][CLASS_NAMES[c]] == pytest.approx(ious[-1], abs=1e-15)
    assert result["miou"] == pytest.approx(np.mean(ious), abs=1e-15)
    assert result["num_voxels"] == int((labels != IGNORE).sum())
    assert result["num_ignored"] == int((labels == IGNORE).sum())
    assert result["class_voxels"]["empty"] == int((labels == 0).sum())


def test_absent_class_scores_zero_in_miou_and_is_left_out_of_miou_present() -> None:
    # Three classes present in the ground truth (empty, car, road); none predicted as anything else.
    probs = np.zeros((6, 20))
    labels = np.array([0, 1, 1, 9, 9, 9], dtype=np.uint8)
    probs[np.arange(6), [0, 1, 0, 9, 9, 9]] = 1.0
    result = _metrics(probs, labels, prr_bins=100).compute()
    assert result["present_classes"] == ["car", "road"]
    assert result["per_class_iou"]["car"] == 0.5 and result["per_class_iou"]["road"] == 1.0
    assert result["per_class_iou"]["bicycle"] == 0.0
    assert result["miou"] == pytest.approx(1.5 / 19)
    assert result["miou_present"] == pytest.approx(0.75)
    assert result["iou"] == pytest.approx(4 / 5)  # 5 occupied in truth, one car voxel predicted empty


def test_ignored_voxels_change_nothing() -> None:
    rng = np.random.default_rng(4)
    probs, labels = random_inputs(rng, 5_000, ignore_fraction=0.3)
    first = _metrics(probs, labels).compute()
    scrambled = probs.copy()
    ignored = labels == IGNORE
    scrambled[ignored] = rng.dirichlet(np.ones(20), int(ignored.sum())).astype(np.float32)
    second = _metrics(scrambled, labels).compute()
    assert first == second or _same(first, second)
    dropped = _metrics(probs[~ignored], labels[~ignored]).compute()
    for key in ("iou", "miou", "ece_geo", "ece_sem", "prr_geo", "prr_sem", "prr_sem_occupied", "num_voxels"):
        assert first[key] == dropped[key]
    assert first["num_ignored"] == int(ignored.sum()) and dropped["num_ignored"] == 0


def _same(a: object, b: object) -> bool:
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    if isinstance(a, float) and math.isnan(a):
        return isinstance(b, float) and math.isnan(b)
    return a == b


def test_one_class_only() -> None:
    probs = np.tile(np.eye(20)[0], (10, 1))
    result = _metrics(probs, np.zeros(10, dtype=np.uint8), prr_bins=100).compute()
    assert math.isnan(result["iou"]) and "iou" in result["undefined"]
    assert math.isnan(result["precision"]) and math.isnan(result["recall"])
    assert result["miou"] == 0.0
    assert math.isnan(result["miou_present"]) and "miou_present" in result["undefined"]
    assert result["present_classes"] == []
    assert math.isnan(result["ece_sem_occupied"]) and "ece_sem_occupied" in result["undefined"]


def test_argmax_ties_take_the_first_class() -> None:
    probs = np.array([[0.0, 0.0, 0.0, 0.5, 0.0, 0.5] + [0.0] * 14, np.full(20, 0.05)])
    labels = np.array([3, 0], dtype=np.uint8)
    cm = _metrics(probs, labels, prr_bins=100).state_dict()["confusion"]
    assert cm[3, 3] == 1 and cm[0, 0] == 1 and int(cm.sum()) == 2


def test_no_valid_voxels_everything_undefined() -> None:
    probs = np.tile(np.eye(20)[0], (4, 1))
    result = _metrics(probs, np.full(4, IGNORE, dtype=np.uint8), prr_bins=100).compute()
    for key in ("iou", "miou", "miou_present", "ece_geo", "ece_sem", "prr_geo", "prr_sem"):
        assert math.isnan(result[key]) and key in result["undefined"], key
    assert result["num_voxels"] == 0 and result["num_ignored"] == 4


def test_uint8_and_int64_labels_agree() -> None:
    rng = np.random.default_rng(8)
    probs, labels = random_inputs(rng, 3_000)
    a = OccupancyMetrics(prr_bins=500)
    b = OccupancyMetrics(prr_bins=500)
    p, y = to_tensors(probs, labels)
    a.update(p, y)
    b.update(p, y.to(torch.int64))
    assert all(torch.equal(a.state_dict()[k], b.state_dict()[k]) for k in ("confusion", "ece_tally", "prr_tally"))
