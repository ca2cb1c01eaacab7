"""Depth along the ray from a rectified colour pair: ``disparity`` then ``depth_from_disparity``."""

from __future__ import annotations

import numpy as np

from reliocc.stereo.geometry import check_camera, depth_from_disparity
from reliocc.stereo.matcher import check_pair, disparity
from reliocc.stereo.settings import StereoSettings, check_depth_range

__all__ = ["stereo_depth", "right_stereo_depth"]


def stereo_depth(
    left_rgb: np.ndarray, right_rgb: np.ndarray, K: np.ndarray, baseline_m: float, settings: StereoSettings
) -> tuple[np.ndarray, np.ndarray]:
    """Depth of the left camera's pixels from a rectified pair.

    Every input is checked before the matcher runs. Deterministic: the same bytes in give the same
    bytes out, whatever ``cv2.setNumThreads`` is and in any process (``reliocc.stereo.matcher``).

    Args:
        left_rgb: (H, W, 3) uint8 RGB of the left camera (``image_2``).
        right_rgb: (H, W, 3) uint8 RGB of the right camera (``image_3``).
        K: (3, 3) intrinsics of the left camera, pixels.
        baseline_m: camera distance along x, metres.
        settings: matcher settings and the depth range reported.

    Returns:
        depth: (H, W) float32 metres along the ray, ``inf`` where not valid.
        valid: (H, W) bool.

    Raises:
        DataFormatError: malformed images, intrinsics or baseline.
        ConfigError: the settings' search range cannot reach ``min_depth_m`` at this f * B.
    """
    K, baseline = check_camera(K, baseline_m)
    check_depth_range(settings, K[0, 0], baseline)
    check_pair(left_rgb, right_rgb, settings)
    return depth_from_disparity(disparity(left_rgb, right_rgb, settings), K, baseline, settings)


def right_stereo_depth(
    left_rgb: np.ndarray, right_rgb: np.ndarray, K_right: np.ndarray, baseline_m: float, settings: StereoSettings
) -> tuple[np.ndarray, np.ndarray]:
    """Depth of the right camera's pixels (``image_3``) from the same rectified pair.

    The pair is matched mirrored: both images flipped left-right and swapped, so that the right
    image is the reference view of :func:`stereo_depth`, with the intrinsics mirrored to match
    (``cx -> W - 1 - cx``); the result is flipped back. Arguments and returns as :func:`stereo_depth`,
    ``K_right`` the right camera's (3, 3) intrinsics (``Calib.K3``).
    """
    width = np.asarray(right_rgb).shape[1]
    mirrored = np.array(K_right, dtype=np.float64, copy=True)
    mirrored[0, 2] = (width - 1) - mirrored[0, 2]
    mirrored[0, 1] = -mirrored[0, 1]
    depth, valid = stereo_depth(np.ascontiguousarray(right_rgb[:, ::-1]), np.ascontiguousarray(left_rgb[:, ::-1]),
                                mirrored, baseline_m, settings)
    return np.ascontiguousarray(depth[:, ::-1]), np.ascontiguousarray(valid[:, ::-1])
