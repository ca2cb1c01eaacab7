"""Disparity of a rectified colour pair with OpenCV's semi-global block matcher (core, no contrib).

The matcher runs on the grey images (``cv2.COLOR_RGB2GRAY``) with the settings as given, its own
left-right check and speckle filter included; its int16 output has 4 fractional bits. Pixels it
marks invalid (``(min_disparity - 1) * 16``) become NaN and nothing is filled in. OpenCV itself
applies a 3 x 3 median to the map before the speckle filter, which can move the boundary of an
invalid region by a pixel; that is part of the matcher, not of this module.

Determinism: the output depends on the input bytes and the settings only, not on
``cv2.setNumThreads`` (the 3-way matcher cuts the image into a fixed 4 stripes whatever the thread
count, "to make the results fully reproducible" in OpenCV's words; the other modes gave the same
bytes with any thread count too). Tested for every mode with 1 and 2 threads and across processes
(``tests/reliocc/test_stereo.py``), so the thread count is not pinned and the caller's is kept.
"""

from __future__ import annotations

import cv2
import numpy as np

from reliocc.errors import DataFormatError
from reliocc.stereo.settings import StereoSettings

__all__ = ["disparity", "check_pair"]

_CV_MODES = {
    "sgbm": cv2.StereoSGBM_MODE_SGBM,
    "sgbm_3way": cv2.StereoSGBM_MODE_SGBM_3WAY,
    "hh": cv2.StereoSGBM_MODE_HH,
    "hh4": cv2.StereoSGBM_MODE_HH4,
}
_DISP_SCALE = 16  # OpenCV's 4 fractional bits


def check_pair(left_rgb: np.ndarray, right_rgb: np.ndarray, settings: StereoSettings) -> None:
    """Raise ``DataFormatError`` unless both images are (H, W, 3) uint8 of the same size, wide enough.

    The matcher needs ``W >= min_disparity + num_disparities + block_size`` (OpenCV fails or
    allocates without bound below it, depending on the mode).
    """
    for name, image in (("left", left_rgb), ("right", right_rgb)):
        if not isinstance(image, np.ndarray) or image.dtype != np.uint8 or image.ndim != 3 or image.shape[2] != 3:
            what = f"{image.dtype} {image.shape}" if isinstance(image, np.ndarray) else type(image).__name__
            raise DataFormatError(f"stereo: {name} image must be (H, W, 3) uint8 RGB, got {what}")
    if left_rgb.shape != right_rgb.shape:
        raise DataFormatError(f"stereo: left {left_rgb.shape[:2]} and right {right_rgb.shape[:2]} images differ in "
                              "size, expected one rectified pair (H, W)")
    width = left_rgb.shape[1]
    needed = settings.min_disparity + settings.num_disparities + settings.block_size
    if width < needed:
        raise DataFormatError(f"stereo: images are {width} px wide, the matcher needs >= {needed} "
                              "(min_disparity + num_disparities + block_size)")


def disparity(left_rgb: np.ndarray, right_rgb: np.ndarray, settings: StereoSettings) -> np.ndarray:
    """Disparity of the left image against the right one.

    Args:
        left_rgb: (H, W, 3) uint8 RGB, the left camera (KITTI ``image_2``).
        right_rgb: (H, W, 3) uint8 RGB, the right camera (``image_3``), rectified with the left.
        settings: the matcher's settings.

    Returns:
        (H, W) float32 pixels, ``u_left - u_right`` of each left pixel, in steps of 1/16 px; NaN
        exactly where the matcher found none (always the left ``min_disparity + num_disparities``
        columns, whose search range leaves the right image).

    Raises:
        DataFormatError: the images are not a same-size pair of (H, W, 3) uint8, or too narrow.
    """
    check_pair(left_rgb, right_rgb, settings)
    grey_left = cv2.cvtColor(np.ascontiguousarray(left_rgb), cv2.COLOR_RGB2GRAY)
    grey_right = cv2.cvtColor(np.ascontiguousarray(right_rgb), cv2.COLOR_RGB2GRAY)
    raw = _matcher(settings).compute(grey_left, grey_right)
    out = raw.astype(np.float32) / np.float32(_DISP_SCALE)
    out[raw < settings.min_disparity * _DISP_SCALE] = np.nan  # the invalid code is (min_disparity - 1) * 16
    return out


def _matcher(settings: StereoSettings) -> cv2.StereoSGBM:
    """A fresh matcher (it holds work buffers, so one is never shared between calls or threads)."""
    # OpenCV runs disp12MaxDiff <= 0 as 1: a difference of num_disparities can never occur, so it disables the check
    lr_check = settings.disp12_max_diff if settings.disp12_max_diff > 0 else settings.num_disparities
    return cv2.StereoSGBM_create(
        minDisparity=settings.min_disparity, numDisparities=settings.num_disparities, blockSize=settings.block_size,
        P1=settings.p1, P2=settings.p2, disp12MaxDiff=lr_check, preFilterCap=settings.pre_filter_cap,
        uniquenessRatio=settings.uniqueness_ratio, speckleWindowSize=settings.speckle_window_size,
        speckleRange=settings.speckle_range, mode=_CV_MODES[settings.mode],
    )
