"""The SemanticKITTI / MonoScene 1:N label downsampling rule, on hand-built blocks and against a naive loop."""

from __future__ import annotations

import numpy as np
import pytest

from reliocc.classes import EMPTY, IGNORE
from reliocc.data.downsample import downsample_labels
from reliocc.errors import ConfigError


def _block(values: list[int], f: int = 2) -> np.ndarray:
    """One f x f x f block filled in C order with ``values`` followed by EMPTY."""
    flat = np.full(f ** 3, EMPTY, dtype=np.uint8)
    flat[: len(values)] = values
    return flat.reshape(f, f, f)


@pytest.mark.parametrize(
    ("values", "expected"),
    [
        ([1], 1),                                  # one car voxel among empties: the block is a car
        ([9, 9, 13], 9),                           # the most frequent semantic label
        ([13, 9, 13, 9], 9),                       # a tie goes to the smallest id
        ([], EMPTY),                               # all empty
        ([IGNORE] * 8, IGNORE),                    # all ignored
        ([IGNORE] * 4, IGNORE),                    # 4 ignored + 4 empty, no semantic: tie -> ignored
        ([IGNORE] * 3, EMPTY),                     # 3 ignored + 5 empty: more empty -> empty
        ([IGNORE] * 7 + [17], 17),                 # ignored voxels do not outvote a label
    ],
)
def test_factor_two_blocks(values: list[int], expected: int) -> None:
    assert downsample_labels(_block(values), 2).item() == expected


def test_factor_four_uses_monoscene_threshold() -> None:
    # 64 voxels, threshold 0.95 * 64 = 60.8: 3 semantic voxels (61 free) -> free; 4 semantic -> semantic
    assert downsample_labels(_block([15, 15, 15], 4), 4).item() == EMPTY
    assert downsample_labels(_block([15, 15, 15, 16], 4), 4).item() == 15
    # the occupancy-preserving variant keeps a single voxel
    assert downsample_labels(_block([18], 4), 4, empty_fraction=1.0).item() == 18


def _naive(labels: np.ndarray, f: int, empty_fraction: float) -> np.ndarray:
    out = np.zeros(tuple(n // f for n in labels.shape), dtype=np.uint8)
    for i, j, k in np.ndindex(out.shape):
        block = labels[i * f:(i + 1) * f, j * f:(j + 1) * f, k * f:(k + 1) * f].reshape(-1)
        n0 = int((block == EMPTY).sum())
        n255 = int((block == IGNORE).sum())
        sem = block[(block != EMPTY) & (block != IGNORE)]
        if n0 + n255 > empty_fraction * f ** 3 or sem.size == 0:
            out[i, j, k] = EMPTY if n0 > n255 else IGNORE
        else:
            counts = np.bincount(sem)
            out[i, j, k] = int(np.flatnonzero(counts == counts.max())[0])
    return out


@pytest.mark.parametrize("factor", [2, 4])
@pytest.mark.parametrize("empty_fraction", [0.95, 1.0])
def test_matches_naive_reference(factor: int, empty_fraction: float) -> None:
    rng = np.random.default_rng(factor)
    labels = rng.choice(np.array([0, 0, 0, 0, 1, 9, 11, 13, 15, IGNORE], dtype=np.uint8), (8, 8, 8))
    np.testing.assert_array_equal(downsample_labels(labels, factor, empty_fraction=empty_fraction),
                                  _naive(labels, factor, empty_fraction))


def test_shape_and_bad_factor() -> None:
    labels = np.zeros((16, 8, 8), dtype=np.uint8)
    assert downsample_labels(labels, 8).shape == (2, 1, 1)
    np.testing.assert_array_equal(downsample_labels(labels, 1), labels)
    with pytest.raises(ConfigError, match="does not divide"):
        downsample_labels(np.zeros((6, 6, 6), np.uint8), 4)
