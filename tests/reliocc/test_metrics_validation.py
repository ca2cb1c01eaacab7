"""Every bad input is one MetricInputError line naming the problem."""

from __future__ import annotations

import pytest
import torch

from reliocc.errors import MetricInputError
from reliocc.metrics.accumulators import OccupancyMetrics
from reliocc.metrics.definitions import PROBABILITY_SUM_TOLERANCE
from reliocc.metrics.validation import probabilities_from_logits

GRID = (4, 3, 2)


def _good(num_classes: int = 5) -> tuple[torch.Tensor, torch.Tensor]:
    g = torch.Generator().manual_seed(0)
    probs = torch.softmax(torch.randn(2, num_classes, *GRID, generator=g), 1)
    labels = torch.randint(0, num_classes, (2, *GRID), generator=g)
    return probs, labels


def _update(probs: torch.Tensor, labels: torch.Tensor, uncertainty: torch.Tensor | None = None) -> str:
    with pytest.raises(MetricInputError) as info:
        OccupancyMetrics(num_classes=5, prr_bins=50).update(probs, labels, uncertainty)
    message = str(info.value)
    assert "\n" not in message
    return message


def test_nan_and_inf_probabilities() -> None:
    probs, labels = _good()
    bad = probs.clone()
    bad[1, 3, 2, 1, 0] = float("nan")
    message = _update(bad, labels)
    assert "NaN or infinite" in message and "batch 1" in message and "(2, 1, 0)" in message and "class 3" in message
    bad = probs.clone()
    bad[0, 0, 0, 0, 1] = float("inf")
    assert "NaN or infinite" in _update(bad, labels)


def test_probabilities_not_summing_to_one() -> None:
    probs, labels = _good()
    message = _update(probs * 1.5, labels)
    assert "do not sum to 1" in message and f"{PROBABILITY_SUM_TOLERANCE:g}" in message and "logits" in message
    logits = torch.randn(2, 5, *GRID, generator=torch.Generator().manual_seed(1))
    assert "negative" in _update(logits, labels) or "do not sum to 1" in _update(logits, labels)


def test_tolerance_accepts_float16_rounding_and_rejects_more() -> None:
    probs, labels = _good()
    slightly = probs.clone()
    slightly[:, 0] += 5e-4
    OccupancyMetrics(num_classes=5, prr_bins=50).update(slightly, labels)
    slightly[:, 0] += 2e-3
    assert "do not sum to 1" in _update(slightly, labels)


def test_negative_probability() -> None:
    probs, labels = _good()
    bad = probs.clone()
    bad[0, 1, 0, 0, 0] -= 0.2
    bad[0, 2, 0, 0, 0] += 0.2
    bad[0, 1, 0, 0, 0] = -0.1
    bad[0, 2, 0, 0, 0] = 1.1 - bad[0, [0, 3, 4], 0, 0, 0].sum()
    assert "negative probability" in _update(bad, labels)


@pytest.mark.parametrize("value", [5, 254, -1, 300])
def test_labels_outside_classes_and_ignore(value: int) -> None:
    probs, labels = _good()
    bad = labels.clone()
    bad[1, 0, 0, 0] = value
    message = _update(probs, bad)
    assert "outside 0..4 and 255" in message and str(value) in message


def test_ignore_label_is_accepted() -> None:
    probs, labels = _good()
    labels[0] = 255
    metrics = OccupancyMetrics(num_classes=5, prr_bins=50)
    metrics.update(probs, labels)
    assert metrics.num_voxels == labels[1].numel()


def test_float_labels_rejected() -> None:
    probs, labels = _good()
    assert "integer" in _update(probs, labels.float())


@pytest.mark.parametrize(
    ("probs_shape", "labels_shape", "fragment"),
    [
        ((2, 5, 4, 3), (2, 4, 3), "(B, C, X, Y, Z)"),
        ((2, 4, *GRID), (2, *GRID), "num_classes=5"),
        ((2, 5, *GRID), (2, 4, 3, 3), "does not match"),
        ((2, 5, *GRID), (1, *GRID), "does not match"),
    ],
)
def test_shape_mismatches(probs_shape: tuple, labels_shape: tuple, fragment: str) -> None:
    probs = torch.full(probs_shape, 1.0 / probs_shape[1])
    labels = torch.zeros(labels_shape, dtype=torch.int64)
    assert fragment in _update(probs, labels)


def test_integer_probabilities_rejected() -> None:
    _, labels = _good()
    assert "floating point" in _update(torch.zeros(2, 5, *GRID, dtype=torch.int64), labels)


@pytest.mark.parametrize("value", [0.0, -1.0, float("nan"), float("inf")])
def test_bad_uncertainty_values(value: float) -> None:
    probs, labels = _good()
    sigma = torch.ones(2, *GRID)
    sigma[0, 1, 1, 1] = value
    assert "uncertainty" in _update(probs, labels, sigma) and "finite and > 0" in _update(probs, labels, sigma)


def test_uncertainty_shapes() -> None:
    probs, labels = _good()
    OccupancyMetrics(num_classes=5, prr_bins=50).update(probs, labels, torch.ones(2, 1, *GRID))  # (B, 1, ...) ok
    assert "uncertainty shape" in _update(probs, labels, torch.ones(2, 2, *GRID))


def test_nan_logits() -> None:
    logits = torch.zeros(1, 5, *GRID)
    logits[0, 2, 1, 1, 1] = float("nan")
    with pytest.raises(MetricInputError, match="logits: 1 NaN or infinite"):
        probabilities_from_logits(logits)
    logits[0, 2, 1, 1, 1] = float("-inf")
    with pytest.raises(MetricInputError, match="NaN or infinite"):
        OccupancyMetrics(num_classes=5).update_logits(logits, torch.zeros(1, *GRID, dtype=torch.int64))


def test_error_location_is_right_across_chunks() -> None:
    probs, labels = _good()
    bad = probs.clone()
    bad[1, 2, 3, 1, 1] = float("nan")  # flat voxel 3*6 + 1*2 + 1 = 21 of scan 1, in the fifth 5-voxel chunk
    with pytest.raises(MetricInputError, match=r"batch 1, voxel \(3, 1, 1\), class 2"):
        OccupancyMetrics(num_classes=5, prr_bins=50, chunk_voxels=5).update(bad, labels)
