"""A coloured picture of a depth map: viridis on inverse depth, invalid pixels black."""

from __future__ import annotations

import cv2
import numpy as np

from reliocc.errors import DataFormatError

__all__ = ["depth_preview"]


def depth_preview(depth: np.ndarray, valid: np.ndarray, max_depth_m: float, *,
                  near_m: float | None = None) -> np.ndarray:
    """(H, W, 3) uint8 RGB: near yellow, far dark blue-purple (viridis), no depth black.

    The colour is linear in inverse depth, from ``1 / max_depth_m`` (the darkest colour; farther
    depths get it too) to ``1 / near_m`` (the brightest; ``max_depth_m / 20`` by default), so a
    pixel's colour step is about one disparity step.

    Args:
        depth: (H, W) metres; read only where ``valid``.
        valid: (H, W) bool.
        max_depth_m: depth of the darkest colour, metres.
        near_m: depth of the brightest colour, metres (< ``max_depth_m``).

    Raises:
        DataFormatError: shapes differ or the range is not 0 < near_m < max_depth_m.
    """
    depth, valid = np.asarray(depth), np.asarray(valid, dtype=bool)
    if depth.ndim != 2 or depth.shape != valid.shape:
        raise DataFormatError(f"depth preview: depth {depth.shape} and valid {valid.shape} must be the same (H, W)")
    near = max_depth_m / 20.0 if near_m is None else near_m
    if not 0 < near < max_depth_m < np.inf:
        raise DataFormatError(f"depth preview: needs 0 < near_m < max_depth_m, got {near!r}, {max_depth_m!r}")
    shown = valid & (depth > 0)
    inverse = np.zeros(depth.shape, dtype=np.float64)
    inverse[shown] = 1.0 / depth[shown]
    t = np.clip((inverse - 1.0 / max_depth_m) / (1.0 / near - 1.0 / max_depth_m), 0.0, 1.0)
    grey = np.rint(t * 255.0).astype(np.uint8)
    rgb = cv2.applyColorMap(grey, cv2.COLORMAP_VIRIDIS)[:, :, ::-1].copy()
    rgb[~shown] = 0
    return rgb
