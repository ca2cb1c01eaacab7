"""Settings of the stereo matcher (OpenCV StereoSGBM) and of the depth it may report, with their checks.

Every default is chosen for the KITTI-like 610 x 185 frames of the synthetic world (f = 353.5 px,
B = 0.538 m, so f * B = 190.2 px m) and measured on its frames (``docs/stereo.md``). A frame of
another size has another f * B: ``check_depth_range`` refuses settings whose disparity search range
cannot reach ``min_depth_m`` (or ``max_depth_m``) at the frame's f * B.
"""

from __future__ import annotations

import dataclasses
import math
from dataclasses import dataclass

from reliocc.data.semantickitti import DEPTH_MAX_M
from reliocc.errors import ConfigError

__all__ = ["MODES", "StereoSettings", "check_depth_range", "depth_reach_m"]

MODES = ("sgbm", "sgbm_3way", "hh", "hh4")
"""OpenCV's SGBM variants: single-pass 5 paths (``sgbm``), 3 paths (``sgbm_3way``), Hirschmüller's
full two-pass 8 paths (``hh``), and its 4-path variant (``hh4``)."""

_MAX_DISPARITIES = 512
_MAX_P2 = 16000


@dataclass(frozen=True, slots=True, kw_only=True)
class StereoSettings:
    """What ``reliocc.stereo`` computes from a rectified pair; every disparity is in pixels.

    Defaults: chosen on the 12 train pairs of ``benchmarks/bench_stereo.py`` (610 x 185, one change
    at a time) and confirmed on its 12 val pairs; w5 = share of the reference pixels within 5 %,
    outliers = share of the covered pixels off by more than 20 %, figures as train / val
    (``docs/stereo.md`` has the tables).

    Attributes:
        mode: ``sgbm_3way``, the only mode near the 15 ms budget on one thread (``sgbm``, ``hh``,
            ``hh4`` take 1.1 to 2.3 times as long); ``hh4`` is more accurate (w5 0.513 / 0.508 vs
            0.478 / 0.501), ``sgbm`` less (0.391 / 0.390).
        min_disparity: 0: rectified parallel cameras see every point at a disparity >= 0; a positive
            value caps the depth at f * B / min_disparity.
        num_disparities: 64 (a multiple of 16): disparities 0..63 reach f * B / 63 = 3.02 m; the
            nearest rendered depth of the 24 pairs is 3.12 m, 0.66 % of the hits are nearer than
            4 m (what 48 would reach). A surface nearer than the range gets wrong matches, not none
            (12 % of a plane at 2.5 m gets a depth), hence ``check_depth_range``.
        block_size: 5 px (odd, 3..11): 3 has more outliers (0.152 / 0.113 vs 0.091 / 0.078), 7 a
            lower w5 (0.472 / 0.483).
        p1: 300 = 12 * block_size^2, the penalty for a disparity change of 1 px between neighbours.
        p2: 1200 = 48 * block_size^2, for larger changes; 1.5 x OpenCV's usual 8 / 32 x channels x
            block_size^2 (200 / 800 on grey images: w5 0.471 / 0.481); 400 / 1600 adds outliers
            (0.103 / 0.084). At most 16000: OpenCV's path costs are int16 (at 40000 nothing is valid).
        disp12_max_diff: 1 px, the tightest left-right check (off: +2.3 / +0.6 points of outliers);
            negative turns it off. 0 is refused: OpenCV runs every value <= 0 as 1 (tested).
        pre_filter_cap: 31, the clip of the x-derivative prefilter (odd, 15..63: OpenCV raises lower
            values to 15 and even ones to the next odd value); 15 and 63 are within 0.7 points.
        uniqueness_ratio: 10 %: the best cost must beat the others by this much; 5 gives +3.4 / +2.0
            points of coverage and +1.1 / +0.5 of outliers, 15 loses 3.6 / 2.8 points of coverage
            (0..99: 100 crashes the 3-way matcher).
        speckle_window_size: 100 px: connected regions smaller than this (disparity steps within
            ``speckle_range``) are marked invalid, 0 disables; against 50: -0.5 / -0.2 points of
            outliers for -0.6 / -0.3 of coverage.
        speckle_range: 2 px, the disparity step that separates two speckle regions (>= 1).
        min_depth_m: 3.1 m, the nearest depth reported, and the nearest the search range must reach
            at the frame's f * B (``check_depth_range``): 3.02 m with the defaults at 610 x 185.
        max_depth_m: 60 m, the farthest depth reported: the SemanticKITTI grid's farthest corner is
            57.2 m from camera 2; at 60 m, d = 3.2 px and 0.25 px of disparity error is 4.7 m. At
            most ``DEPTH_MAX_M`` (65.535 m, the most a millimetre PNG holds).
    """

    mode: str = "sgbm_3way"
    min_disparity: int = 0
    num_disparities: int = 64
    block_size: int = 5
    p1: int = 300
    p2: int = 1200
    disp12_max_diff: int = 1
    pre_filter_cap: int = 31
    uniqueness_ratio: int = 10
    speckle_window_size: int = 100
    speckle_range: int = 2
    min_depth_m: float = 3.1
    max_depth_m: float = 60.0

    def __post_init__(self) -> None:
        if self.mode not in MODES:
            raise ConfigError(f"mode must be one of {', '.join(MODES)}; got {self.mode!r}")
        for key in ("min_disparity", "num_disparities", "block_size", "p1", "p2", "disp12_max_diff",
                    "pre_filter_cap", "uniqueness_ratio", "speckle_window_size", "speckle_range"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, int):
                raise ConfigError(f"{key} must be an integer, got {value!r}")
        _in_range("min_disparity", self.min_disparity, 0, 1024, "pixels")
        if self.num_disparities % 16 or not 16 <= self.num_disparities <= _MAX_DISPARITIES:
            raise ConfigError(f"num_disparities must be a multiple of 16 in 16..{_MAX_DISPARITIES}, "
                              f"got {self.num_disparities}")
        if self.block_size % 2 == 0 or not 3 <= self.block_size <= 11:
            raise ConfigError(f"block_size must be odd in 3..11 pixels, got {self.block_size}")
        if not 1 <= self.p1 < self.p2 <= _MAX_P2:
            raise ConfigError(f"p1, p2 must satisfy 1 <= p1 < p2 <= {_MAX_P2} (OpenCV's path costs are int16), "
                              f"got p1={self.p1}, p2={self.p2}")
        if self.disp12_max_diff == 0:
            raise ConfigError("disp12_max_diff must be >= 1 pixel, or negative to disable the left-right check; "
                              "got 0 (OpenCV would run it as 1)")
        if self.pre_filter_cap % 2 == 0 or not 15 <= self.pre_filter_cap <= 63:
            raise ConfigError(f"pre_filter_cap must be odd in 15..63, got {self.pre_filter_cap}")
        _in_range("uniqueness_ratio", self.uniqueness_ratio, 0, 99, "percent")
        _in_range("speckle_window_size", self.speckle_window_size, 0, 1 << 20, "pixels, 0 disables")
        _in_range("speckle_range", self.speckle_range, 1, 1024, "pixels")
        for key in ("min_depth_m", "max_depth_m"):
            value = getattr(self, key)
            if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
                raise ConfigError(f"{key} must be a finite number of metres, got {value!r}")
        if not 0 < self.min_depth_m < self.max_depth_m <= DEPTH_MAX_M:
            raise ConfigError(f"min_depth_m, max_depth_m must satisfy 0 < min_depth_m < max_depth_m <= {DEPTH_MAX_M} "
                              f"(a millimetre PNG's range), got {self.min_depth_m!r}, {self.max_depth_m!r}")

    @property
    def max_disparity(self) -> int:
        """Largest disparity the matcher searches, pixels: ``min_disparity + num_disparities - 1``."""
        return self.min_disparity + self.num_disparities - 1


def depth_reach_m(settings: StereoSettings, focal_px: float, baseline_m: float) -> tuple[float, float]:
    """(nearest, farthest) depth in metres along the optical axis the search range can measure.

    ``f * B / max_disparity`` and ``f * B / min_disparity`` (``inf`` when ``min_disparity`` is 0).
    """
    fb = float(focal_px) * float(baseline_m)
    far = math.inf if settings.min_disparity == 0 else fb / settings.min_disparity
    return fb / settings.max_disparity, far


def check_depth_range(settings: StereoSettings, focal_px: float, baseline_m: float) -> None:
    """Refuse settings whose disparity range does not cover [min_depth_m, max_depth_m] at f * B.

    Raises:
        ConfigError: one line naming the key to change and the value that would do.
    """
    near, far = depth_reach_m(settings, focal_px, baseline_m)
    fb = float(focal_px) * float(baseline_m)
    if near > settings.min_depth_m:
        needed = 16 * math.ceil((fb / settings.min_depth_m - settings.min_disparity + 1) / 16)
        raise ConfigError(
            f"num_disparities {settings.num_disparities} reaches {near:.2f} m at f*B = {fb:.1f} px m, nearer than "
            f"min_depth_m {settings.min_depth_m:g} m is not measurable; set num_disparities >= {needed} or "
            f"min_depth_m >= {near:.2f}")
    if far < settings.max_depth_m:
        raise ConfigError(
            f"min_disparity {settings.min_disparity} caps the depth at {far:.2f} m at f*B = {fb:.1f} px m, below "
            f"max_depth_m {settings.max_depth_m:g} m; set min_disparity <= {int(fb / settings.max_depth_m)} "
            f"or max_depth_m <= {far:.2f}")


def reaching(settings: StereoSettings, focal_px: float, baseline_m: float) -> StereoSettings:
    """``settings`` with ``num_disparities`` raised (to a multiple of 16) until the search range reaches
    ``min_depth_m`` at f * B: the same matcher for another image width (KITTI's 1241 px doubles f).
    Unchanged when it already reaches; a ``min_disparity`` that caps ``max_depth_m`` still raises."""
    fb = float(focal_px) * float(baseline_m)
    near, _ = depth_reach_m(settings, focal_px, baseline_m)
    if near > settings.min_depth_m:
        needed = 16 * math.ceil((fb / settings.min_depth_m - settings.min_disparity + 1) / 16)
        settings = dataclasses.replace(settings, num_disparities=needed)
    check_depth_range(settings, focal_px, baseline_m)
    return settings


def _in_range(key: str, value: int, low: int, high: int, unit: str) -> None:
    if not low <= value <= high:
        raise ConfigError(f"{key} must be in {low}..{high} ({unit}), got {value}")
