"""ECE and reliability-diagram data against a loop over bins; bin edges; calibrated and extreme inputs."""

from __future__ import annotations

import numpy as np
import pytest
import torch

from reliocc.metrics.accumulators import OccupancyMetrics
from reliocc.metrics.binning import ece_bin_index

try:
    from test_metrics_naive import naive_ece, naive_reliability, naive_views, random_inputs, to_tensors
except ModuleNotFoundError:  # tests/reliocc became a package
    from tests.reliocc.test_metrics_naive import naive_ece, naive_reliability, naive_views, random_inputs, to_tensors


def _accumulate(probs: np.ndarray, labels: np.ndarray, **kwargs) -> dict:
    metrics = OccupancyMetrics(num_classes=probs.shape[1], **kwargs)
    metrics.update(*to_tensors(probs, labels))
    return metrics.compute()


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_ece_matches_loop_reference(dtype: type) -> None:
    rng = np.random.default_rng(1)
    probs, labels = random_inputs(rng, 30_000, dtype=dtype, sharpness=1.5)
    result = _accumulate(probs, labels)
    v = naive_views(probs, labels)
    occ = v["gt_occupied"]
    assert result["ece_geo"] == pytest.approx(naive_ece(v["geo_conf"], v["geo_right"]), abs=1e-12)
    assert result["ece_sem"] == pytest.approx(naive_ece(v["sem_conf"], v["sem_right"]), abs=1e-12)
    assert result["ece_sem_occupied"] == pytest.approx(naive_ece(v["sem_conf"][occ], v["sem_right"][occ]), abs=1e-12)


def test_reliability_bins_match_loop_reference() -> None:
    rng = np.random.default_rng(2)
    probs, labels = random_inputs(rng, 20_000, sharpness=1.0)
    result = _accumulate(probs, labels)
    v = naive_views(probs, labels)
    for view, conf, right in (
        ("geo", v["geo_conf"], v["geo_right"]),
        ("sem", v["sem_conf"], v["sem_right"]),
        ("sem_occupied", v["sem_conf"][v["gt_occupied"]], v["sem_right"][v["gt_occupied"]]),
    ):
        counts, mean_conf, acc = naive_reliability(conf, right)
        bins = result["reliability"][view]
        assert bins["count"] == counts
        np.testing.assert_allclose(bins["mean_confidence"], mean_conf, atol=1e-12, equal_nan=True)
        np.testing.assert_allclose(bins["accuracy"], acc, atol=1e-12, equal_nan=True)
        np.testing.assert_allclose(bins["bin_lower"], np.linspace(0, 1, 16)[:-1])
        np.testing.assert_allclose(bins["bin_upper"], np.linspace(0, 1, 16)[1:])


def test_bin_edges_are_lo_exclusive_hi_inclusive() -> None:
    edges = np.linspace(0.0, 1.0, 16)
    # Every float32 neighbour of every edge, plus 0 and 1 exactly.
    values = [0.0, 1.0]
    for e in edges:
        f = np.float32(e)
        values += [np.nextafter(f, np.float32(-1)), f, np.nextafter(f, np.float32(2))]
    c = np.clip(np.array(values, dtype=np.float32), 0, 1)
    expected = []
    for x in c.astype(np.float64):
        expected.append(0 if x == 0 else int(np.flatnonzero((x > edges[:-1]) & (x <= edges[1:]))[0]))
    got = ece_bin_index(torch.from_numpy(c).to(torch.float64), 15).tolist()
    assert got == expected


def test_perfectly_calibrated_is_zero() -> None:
    # Confidence 0.75 on class 0, right in exactly 3 of every 4 voxels: one bin, accuracy = confidence.
    probs = np.tile(np.array([[0.75, 0.25]]), (400, 1))
    labels = np.tile(np.array([0, 0, 0, 1], dtype=np.uint8), 100)
    result = _accumulate(probs, labels, prr_bins=100)
    assert result["ece_sem"] == 0.0 and result["ece_geo"] == 0.0
    assert result["reliability"]["sem"]["count"][11] == 400  # 0.75 is in (11/15, 12/15]


def test_all_confident_all_wrong_has_ece_one() -> None:
    probs = np.tile(np.array([[0.0, 1.0, 0.0]]), (30, 1))
    result = _accumulate(probs, np.full(30, 2, dtype=np.uint8), prr_bins=100)
    assert result["ece_sem"] == 1.0 and result["ece_sem_occupied"] == 1.0
    assert result["ece_geo"] == 0.0  # occupied predicted and occupied in truth, with p_occ = 1


def test_geometric_confidence_follows_the_argmax() -> None:
    # p_empty = 0.4 wins the argmax although p_occ = 0.6: predicted empty with confidence 0.4.
    probs = np.array([[0.4, 0.3, 0.3]] * 10)
    labels = np.zeros(10, dtype=np.uint8)
    result = _accumulate(probs, labels, prr_bins=100)
    assert result["reliability"]["geo"]["mean_confidence"][5] == pytest.approx(0.4)  # (5/15, 6/15]
    assert result["ece_geo"] == pytest.approx(0.6)  # all right, confidence 0.4
    assert result["iou"] != result["iou"]  # nothing occupied: undefined
