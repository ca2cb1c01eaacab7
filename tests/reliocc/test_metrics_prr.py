"""PRR: hand-computed values, undefined cases, ties, and the fine histogram against the exact sort."""

from __future__ import annotations

import math

import numpy as np
import pytest
import torch

from reliocc.metrics.accumulators import OccupancyMetrics
from reliocc.metrics import functional as F

try:
    from test_metrics_naive import naive_prr, naive_rejection_curve, naive_relis_prr, naive_views, random_inputs, to_tensors
except ModuleNotFoundError:  # tests/reliocc became a package
    from tests.reliocc.test_metrics_naive import (
        naive_prr, naive_rejection_curve, naive_relis_prr, naive_views, random_inputs, to_tensors,
    )


def tally(errors_then_rights: list[tuple[int, int]]) -> np.ndarray:
    """Bins in increasing confidence as (errors, rights) -> a (K, 2) [wrong, right] tally."""
    return np.array(errors_then_rights, dtype=np.int64)


# ------------------------------------------------------------------------------- hand-computed
def test_perfect_ranking_is_exactly_one() -> None:
    assert F.prediction_rejection_ratio(tally([(3, 0), (0, 5), (0, 2)])) == (1.0, None)


def test_constant_confidence_is_exactly_zero() -> None:
    assert F.prediction_rejection_ratio(tally([(3, 7)])) == (0.0, None)


def test_reversed_ranking_is_minus_one() -> None:
    assert F.prediction_rejection_ratio(tally([(0, 4), (2, 0)])) == (-1.0, None)


def test_hand_computed_partial_ranking() -> None:
    # Confidences ranked (least first): wrong, right, wrong, right. N = 4, E = 2.
    # Kept errors / N at 0..4 rejected: 2/4, 1/4, 1/4, 0, 0 -> trapezoid area (1.5/4 + 1/4 + 0.5/4 + 0)/4 = 3/16.
    # A_random = eps/2 = 1/4, A_oracle = eps^2/2 = 1/8: PRR = (1/4 - 3/16) / (1/4 - 1/8) = 1/2.
    value, reason = F.prediction_rejection_ratio(tally([(1, 0), (0, 1), (1, 0), (0, 1)]))
    assert reason is None and value == pytest.approx(0.5, abs=1e-15)
    assert F.rejection_area(tally([(1, 0), (0, 1), (1, 0), (0, 1)])) == pytest.approx(3 / 16, abs=1e-15)


def test_negative_prr_hand_value() -> None:
    # right, wrong, right, wrong (least confident first): area = (2 + 2 + 1 + 1 + 1 + 0... ) computed by the reference.
    t = tally([(0, 1), (1, 0), (0, 1), (1, 0)])
    conf = np.arange(4.0)
    error = np.array([0, 1, 0, 1])
    value, _ = F.prediction_rejection_ratio(t)
    assert value == pytest.approx(-0.5, abs=1e-15)
    assert value == pytest.approx(naive_prr(conf, error), abs=1e-12)


@pytest.mark.parametrize(
    ("t", "fragment"),
    [
        (tally([(0, 5), (0, 3)]), "no errors"),
        (tally([(4, 0), (2, 0)]), "every voxel is wrong"),
        (tally([(0, 0), (0, 0)]), "no valid voxels"),
    ],
)
def test_undefined_is_nan_with_reason(t: np.ndarray, fragment: str) -> None:
    value, reason = F.prediction_rejection_ratio(t)
    assert math.isnan(value) and fragment in reason
    value, reason = F.relis_prediction_rejection_ratio(t)
    assert math.isnan(value) and fragment in reason


# ----------------------------------------------------------------------- histogram vs exact sort
def _accumulate(probs: np.ndarray, labels: np.ndarray, sigma: np.ndarray | None = None, **kwargs) -> dict:
    metrics = OccupancyMetrics(num_classes=probs.shape[1], **kwargs)
    p, y = to_tensors(probs, labels)
    metrics.update(p, y, None if sigma is None else torch.from_numpy(sigma).reshape(y.shape))
    return metrics.compute()


@pytest.mark.parametrize(("sharpness", "seed"), [(0.3, 42), (0.5, 42), (3.0, 30), (12.0, 120), (40.0, 7)])
def test_histogram_prr_within_1e4_of_exact_sort(sharpness: float, seed: int) -> None:
    rng = np.random.default_rng(seed)
    probs, labels = random_inputs(rng, 60_000, sharpness=sharpness)
    result = _accumulate(probs, labels)
    v = naive_views(probs, labels)
    occ = v["gt_occupied"]
    exact = {
        "geo": naive_prr(v["geo_conf"], ~v["geo_right"]),
        "sem": naive_prr(v["sem_conf"], ~v["sem_right"]),
        "sem_occupied": naive_prr(v["sem_conf"][occ], ~v["sem_right"][occ]),
    }
    for view, value in exact.items():
        assert abs(result[f"prr_{view}"] - value) < 1e-4, (view, result[f"prr_{view}"], value)


def test_ties_match_random_tie_breaking_exactly() -> None:
    # Three confidence levels only: every tie group shares a bin, so the histogram is exact.
    rng = np.random.default_rng(7)
    levels = np.array([[0.5, 0.5, 0.0], [0.8, 0.1, 0.1], [1.0, 0.0, 0.0]], dtype=np.float64)
    choice = rng.integers(0, 3, 5000)
    probs = levels[choice]
    labels = np.where(rng.random(5000) < 0.3 + 0.2 * choice, 0, 1).astype(np.uint8)
    result = _accumulate(probs, labels, prr_bins=1000)
    v = naive_views(probs, labels)
    assert result["prr_sem"] == pytest.approx(naive_prr(v["sem_conf"], ~v["sem_right"]), abs=1e-12)
    assert result["prr_geo"] == pytest.approx(naive_prr(v["geo_conf"], ~v["geo_right"]), abs=1e-12)


def test_all_confident_and_right_is_undefined() -> None:
    probs = np.tile(np.array([[0.0, 1.0, 0.0]]), (50, 1))
    result = _accumulate(probs, np.ones(50, dtype=np.uint8), prr_bins=100)
    for key in ("prr_geo", "prr_sem", "prr_sem_occupied"):
        assert math.isnan(result[key]) and "no errors" in result["undefined"][key]
    assert result["ece_sem"] == 0.0


def test_all_wrong_is_undefined() -> None:
    probs = np.tile(np.array([[0.2, 0.8, 0.0]]), (40, 1))
    result = _accumulate(probs, np.full(40, 2, dtype=np.uint8), prr_bins=100)
    assert math.isnan(result["prr_sem"]) and "every voxel is wrong" in result["undefined"]["prr_sem"]
    assert result["ece_sem"] == pytest.approx(0.8, abs=1e-12)


@pytest.mark.parametrize("spread", ["wide, rounded", "narrow"])
def test_sigma_ranking_against_exact_sort(spread: str) -> None:
    rng = np.random.default_rng(3)
    probs, labels = random_inputs(rng, 40_000, ignore_fraction=0.0)
    v = naive_views(probs, labels)
    # An uncertainty that knows the semantic errors half of the time.
    if spread == "narrow":  # softplus-like values within about 0.3..1.0
        noise = np.log1p(np.exp(rng.normal(-0.5, 0.3, labels.size)))
        sigma = np.where(~v["sem_right"] & (rng.random(labels.size) < 0.5), noise * 1.2, noise).astype(np.float32)
    else:  # spread over decades, with ties from rounding
        noise = rng.lognormal(0.0, 1.0, labels.size)
        sigma = np.where(~v["sem_right"] & (rng.random(labels.size) < 0.5), noise * 4, noise)
        sigma = np.round(sigma, 2).astype(np.float32) + np.float32(0.01)
    result = _accumulate(probs, labels, sigma)
    confidence = 1.0 / (1.0 + sigma.astype(np.float64))
    assert result["prr_sem_sigma"] == pytest.approx(naive_prr(confidence, ~v["sem_right"]), abs=1e-4)
    assert result["prr_geo_sigma"] == pytest.approx(naive_prr(confidence, ~v["geo_right"]), abs=1e-4)
    occ = v["gt_occupied"]
    assert result["prr_sem_occupied_sigma"] == pytest.approx(
        naive_prr(confidence[occ], ~v["sem_right"][occ]), abs=1e-4
    )
    assert "geo_sigma" in result["rejection"]


def test_rejection_curves_match_the_sorted_curve() -> None:
    rng = np.random.default_rng(11)
    probs, labels = random_inputs(rng, 20_000)
    result = _accumulate(probs, labels)
    v = naive_views(probs, labels)
    exact = naive_rejection_curve(v["sem_conf"], ~v["sem_right"])
    curve = result["rejection"]["sem"]
    n = exact.size - 1
    fractions = np.array(curve["rejected_fraction"])
    assert fractions.size == 101 and fractions[0] == 0 and fractions[-1] == 1
    np.testing.assert_allclose(curve["model"], exact[np.round(fractions * n).astype(int)], atol=2e-4)
    eps = result["error_rate"]["sem"]
    np.testing.assert_allclose(curve["random"], eps * (1 - fractions), atol=1e-15)
    np.testing.assert_allclose(curve["oracle"], np.maximum(eps - fractions, 0), atol=1e-15)


def test_relis_comparable_prr_follows_relis_recipe() -> None:
    rng = np.random.default_rng(5)
    probs, labels = random_inputs(rng, 30_000, ignore_fraction=0.0)
    result = _accumulate(probs, labels)
    v = naive_views(probs, labels)
    relis = naive_relis_prr(v["sem_conf"].astype(np.float64), ~v["sem_right"])
    assert result["relis_comparable"]["prr_sem"] == pytest.approx(relis, abs=2e-4)
    eps = result["error_rate"]["sem"]
    assert result["relis_comparable"]["prr_sem"] == pytest.approx(
        result["prr_sem"] * (1 - eps) / (1 - eps / 100), rel=1e-9
    )
