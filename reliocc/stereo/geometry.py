"""Disparity -> depth along each pixel's ray, the project's depth convention (like ``depth_2``).

A rectified pair with focal length ``fx`` (pixels) and baseline ``B`` (metres) sees a point at
depth ``z = fx * B / d`` along the optical axis at disparity ``d``. The distance along the pixel's
ray is ``l = z * sqrt(1 + x^2 + y^2)`` with ``(x, y, 1) = K^-1 (u, v, 1)`` the pixel's normalised
coordinates; pixel centres sit at integer ``(u, v)`` (OpenCV's convention, ``reliocc.data.camera``).
"""

from __future__ import annotations

import numpy as np

from reliocc.errors import DataFormatError
from reliocc.stereo.settings import StereoSettings, check_depth_range

__all__ = ["depth_from_disparity", "ray_lengths", "check_camera"]


def check_camera(K: np.ndarray, baseline_m: float) -> tuple[np.ndarray, float]:
    """Validated (3, 3) float64 intrinsics and baseline in metres.

    Raises:
        DataFormatError: ``K`` is not a finite (3, 3) upper-triangular camera matrix with fx, fy > 0
            and last row (0, 0, 1), or the baseline is not a finite number > 0.
    """
    K = np.asarray(K, dtype=np.float64)
    if K.shape != (3, 3) or not np.all(np.isfinite(K)):
        raise DataFormatError(f"stereo: K must be a finite (3, 3) intrinsics matrix, got shape {K.shape}")
    if not (K[0, 0] > 0 and K[1, 1] > 0) or K[1, 0] != 0 or np.any(K[2] != (0.0, 0.0, 1.0)):
        raise DataFormatError(f"stereo: K must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0, got "
                              f"{K.tolist()}")
    baseline = float(baseline_m)
    if not np.isfinite(baseline) or baseline <= 0:
        raise DataFormatError(f"stereo: baseline must be a finite number of metres > 0, got {baseline_m!r}")
    return K, baseline


def ray_lengths(K: np.ndarray, shape: tuple[int, int]) -> np.ndarray:
    """(H, W) float64 ``sqrt(1 + x^2 + y^2)``: metres along each pixel's ray per metre of depth z."""
    height, width = shape
    y = ((np.arange(height, dtype=np.float64) - K[1, 2]) / K[1, 1])[:, None]
    u = np.arange(width, dtype=np.float64)[None, :]
    x = (u - K[0, 2] - K[0, 1] * y) / K[0, 0] if K[0, 1] else (u - K[0, 2]) / K[0, 0]  # (1, W) without skew
    out = x * x + (1.0 + y * y)
    return np.sqrt(out, out=out)


def depth_from_disparity(
    disparity: np.ndarray, K: np.ndarray, baseline_m: float, settings: StereoSettings
) -> tuple[np.ndarray, np.ndarray]:
    """Depth along the ray of every pixel of a left disparity map.

    Args:
        disparity: (H, W) float pixels, NaN where there is none (``reliocc.stereo.disparity``).
        K: (3, 3) intrinsics of the left camera, pixels (``Calib.K2``).
        baseline_m: distance between the camera centres along x, metres (``Calib.stereo_baseline_m``).
        settings: ``min_depth_m`` and ``max_depth_m`` bound the depths reported.

    Returns:
        depth: (H, W) float32 metres along the ray, ``inf`` where not valid (0 once written by
        ``write_depth``).
        valid: (H, W) bool: a disparity > 0 that gives ``min_depth_m <= depth <= max_depth_m``.

    Raises:
        DataFormatError: the disparity map is not 2-D float, or ``K`` / the baseline are malformed.
        ConfigError: the settings' search range cannot reach ``min_depth_m`` at this f * B.
    """
    K, baseline = check_camera(K, baseline_m)
    check_depth_range(settings, K[0, 0], baseline)
    disparity = np.asarray(disparity)
    if disparity.ndim != 2 or not np.issubdtype(disparity.dtype, np.floating):
        raise DataFormatError(f"stereo: disparity must be an (H, W) float map, got {disparity.dtype} {disparity.shape}")
    depth = (ray_lengths(K, disparity.shape) * (K[0, 0] * baseline)).astype(np.float32)  # f B x ray per metre of z
    with np.errstate(divide="ignore", invalid="ignore"):
        depth /= disparity  # z = f B / d along the ray
    valid = disparity > 0  # False for NaN
    valid &= depth >= np.float32(settings.min_depth_m)
    valid &= depth <= np.float32(settings.max_depth_m)
    depth[~valid] = np.inf
    return depth, valid
