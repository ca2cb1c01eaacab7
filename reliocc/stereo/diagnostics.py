"""How good a depth map is against a reference, as tallies that add across frames exactly.

The reference is a depth map along the same rays (metres, ``inf`` where there is none): the
rendered ``depth_2`` (dense) or LiDAR points projected into the image (sparse). Only reference
pixels nearer than ``max_range_m`` count. Per frame, ``depth_errors`` returns integer counts; a
split's tallies are the sum of its frames' (``+``, or ``sum(frames, DepthTallies.empty())``), and
``summary`` turns a sum into fractions:

- ``pixels``: reference pixels with ``reference < max_range_m``;
- ``coverage``: the share of them with a valid estimate;
- ``median_relative_error``: median of ``|d - d_ref| / d_ref`` over the covered pixels, read from a
  fixed histogram with ``BINS_PER_DECADE`` log-spaced bins from ``1e-4`` to ``10``: exact to a factor
  ``10 ** (1 / BINS_PER_DECADE)`` (1.2 %: a 3.00 % median reads 2.97..3.03 %); below ``1e-4`` it
  reads 0, at or above ``10`` it reads 10;
- ``within_5pct``: the share of the reference pixels (covered or not) whose estimate is within 5 %
  (``|d - d_ref| <= 0.05 d_ref``), counted exactly.

Undefined fractions (no reference pixel, nothing covered) are NaN.
"""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from typing import Any

import numpy as np

from reliocc.errors import MetricInputError

__all__ = ["BINS_PER_DECADE", "RELATIVE_ERROR_EDGES", "WITHIN", "DepthTallies", "depth_errors", "summary"]

BINS_PER_DECADE = 200
RELATIVE_ERROR_EDGES = 10.0 ** np.linspace(-4.0, 1.0, 5 * BINS_PER_DECADE + 1)
"""Edges of the relative-error histogram; bin 0 holds [0, 1e-4), the last bin [10, inf)."""
WITHIN = 0.05
"""Relative error counted as good by ``within_5pct``."""
_NUM_BINS = RELATIVE_ERROR_EDGES.size + 1


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class DepthTallies:
    """Integer counts of one frame or of a sum of frames.

    Attributes:
        pixels: reference pixels nearer than the range.
        covered: of them, pixels with a valid estimate.
        within: of those, pixels within ``WITHIN`` relative error.
        histogram: (len(RELATIVE_ERROR_EDGES) + 1,) int64 covered pixels per relative-error bin.
    """

    pixels: int
    covered: int
    within: int
    histogram: np.ndarray

    @staticmethod
    def empty() -> DepthTallies:
        """Tallies of no pixels (the start of a sum)."""
        return DepthTallies(pixels=0, covered=0, within=0, histogram=np.zeros(_NUM_BINS, dtype=np.int64))

    def __add__(self, other: DepthTallies) -> DepthTallies:
        if not isinstance(other, DepthTallies):
            return NotImplemented
        return DepthTallies(pixels=self.pixels + other.pixels, covered=self.covered + other.covered,
                            within=self.within + other.within, histogram=self.histogram + other.histogram)

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, DepthTallies):
            return NotImplemented
        return ((self.pixels, self.covered, self.within) == (other.pixels, other.covered, other.within)
                and np.array_equal(self.histogram, other.histogram))

    __hash__ = None  # type: ignore[assignment]

    def __radd__(self, other: Any) -> DepthTallies:
        if isinstance(other, int) and other == 0:  # sum() without a start value
            return self
        return NotImplemented

    def to_dict(self) -> dict[str, Any]:
        """Plain ints and a list, for a JSON sidecar."""
        return {"pixels": self.pixels, "covered": self.covered, "within": self.within,
                "histogram": self.histogram.tolist()}

    @staticmethod
    def from_dict(values: dict[str, Any]) -> DepthTallies:
        """Inverse of ``to_dict``.

        Raises:
            MetricInputError: a histogram of another length (another binning) or negative counts.
        """
        histogram = np.asarray(values["histogram"], dtype=np.int64)
        if histogram.shape != (_NUM_BINS,) or (histogram < 0).any():
            raise MetricInputError(f"depth tallies: histogram must hold {_NUM_BINS} counts >= 0, got shape "
                                   f"{histogram.shape}")
        return DepthTallies(pixels=int(values["pixels"]), covered=int(values["covered"]),
                            within=int(values["within"]), histogram=histogram)


def depth_errors(estimate: np.ndarray, valid: np.ndarray, reference: np.ndarray, max_range_m: float) -> DepthTallies:
    """Tallies of one frame's depth estimate against a reference along the same rays.

    Args:
        estimate: (H, W) metres along the ray; read only where ``valid``.
        valid: (H, W) bool, where the estimate holds a depth.
        reference: (H, W) metres along the ray, ``inf`` where there is no reference.
        max_range_m: reference pixels at or beyond this distance are left out, metres.

    Raises:
        MetricInputError: shapes differ, a valid estimate is not finite and > 0, the reference holds
            NaN or values <= 0, or ``max_range_m`` is not > 0.
    """
    estimate, valid, reference = np.asarray(estimate), np.asarray(valid), np.asarray(reference)
    if estimate.ndim != 2 or estimate.shape != valid.shape or estimate.shape != reference.shape:
        raise MetricInputError(f"depth errors: estimate {estimate.shape}, valid {valid.shape} and reference "
                               f"{reference.shape} must be the same (H, W)")
    if valid.dtype != bool:
        raise MetricInputError(f"depth errors: valid must be a bool mask, got {valid.dtype}")
    if not max_range_m > 0:
        raise MetricInputError(f"depth errors: max_range_m must be > 0, got {max_range_m!r}")
    reference = reference.astype(np.float64)
    if np.isnan(reference).any() or (reference <= 0).any():
        raise MetricInputError("depth errors: reference must be metres > 0 or inf (no reference), found NaN or <= 0")
    ref_mask = reference < max_range_m
    both = ref_mask & valid
    d = estimate[both].astype(np.float64)
    if not (np.isfinite(d) & (d > 0)).all():
        raise MetricInputError("depth errors: every valid estimate must be finite metres > 0")
    ref = reference[both]
    relative = np.abs(d - ref) / ref
    bins = np.searchsorted(RELATIVE_ERROR_EDGES, relative, side="right")
    histogram = np.bincount(bins, minlength=_NUM_BINS).astype(np.int64)
    return DepthTallies(pixels=int(ref_mask.sum()), covered=int(both.sum()),
                        within=int((np.abs(d - ref) <= WITHIN * ref).sum()), histogram=histogram)


def summary(tallies: DepthTallies | Iterable[DepthTallies]) -> dict[str, float | int]:
    """``{"coverage", "median_relative_error", "within_5pct", "pixels"}`` of tallies or of their sum."""
    total = tallies if isinstance(tallies, DepthTallies) else sum(tallies, DepthTallies.empty())
    nan = float("nan")
    return {
        "coverage": total.covered / total.pixels if total.pixels else nan,
        "median_relative_error": _histogram_median(total.histogram) if total.covered else nan,
        "within_5pct": total.within / total.pixels if total.pixels else nan,
        "pixels": total.pixels,
    }


def _histogram_median(histogram: np.ndarray) -> float:
    """Median of the binned values: the mean of the two middle ranks, each placed log-linearly in its bin."""
    n = int(histogram.sum())
    cumulative = np.cumsum(histogram)
    return 0.5 * (_value_at_rank(histogram, cumulative, (n - 1) // 2) + _value_at_rank(histogram, cumulative, n // 2))


def _value_at_rank(histogram: np.ndarray, cumulative: np.ndarray, rank: int) -> float:
    k = int(np.searchsorted(cumulative, rank, side="right"))  # the bin holding the 0-based rank
    if k == 0:
        return 0.0
    if k == _NUM_BINS - 1:
        return float(RELATIVE_ERROR_EDGES[-1])
    low, high = np.log(RELATIVE_ERROR_EDGES[k - 1]), np.log(RELATIVE_ERROR_EDGES[k])
    before = cumulative[k] - histogram[k]
    fraction = (rank - before + 0.5) / histogram[k]
    return float(np.exp(low + fraction * (high - low)))
