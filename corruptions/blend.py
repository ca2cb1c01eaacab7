"""Per-pixel affine blends on uint8 frames, the last step of every image corruption.

Per-pixel work is done in strips of rows of about ``STRIP_PIXELS`` pixels: the working set stays
in cache and no frame-sized temporary is allocated per step, which is several times faster on a
busy machine than whole-frame passes. The strip layout depends on the frame width only.

Each corruption reduces to ``out = frame * gain + offset`` per pixel (and channel), with gain and
offset maps built from the sampled record. The result is rounded to nearest, ties to even, and
saturated to [0, 255] (OpenCV's ``saturate_cast``); the torch backend quantises with
``torch.round`` (also ties to even), so the two agree to a grey level.
"""

from __future__ import annotations

import cv2
import numpy as np

STRIP_PIXELS = 1 << 16


def row_strips(height: int, width: int) -> list[slice]:
    """Row slices covering ``height`` rows, each about ``STRIP_PIXELS`` pixels."""
    rows = max(1, STRIP_PIXELS // max(1, width))
    return [slice(y, min(height, y + rows)) for y in range(0, height, rows)]


def three_channels(plane: np.ndarray) -> np.ndarray:
    """(H, W) -> (H, W, 3) float32 (a 3-channel map is returned unchanged)."""
    if plane.ndim == 3:
        return plane
    plane = np.ascontiguousarray(plane, dtype=np.float32)
    return cv2.merge([plane, plane, plane])


def quantise_u8(values: np.ndarray, *, signed: bool) -> np.ndarray:
    """Round (H, W, 3) float32 grey levels to nearest, ties to even, saturated to [0, 255].

    ``signed``: the values may be negative (sensor noise was added); they are clipped at 0 first
    (in place), since ``cv2.convertScaleAbs`` would otherwise take their absolute value.
    """
    if signed:
        cv2.max(values, 0.0, dst=values)
    return cv2.convertScaleAbs(values)


def affine_u8(frame: np.ndarray, gain: np.ndarray, offset: np.ndarray, noise: np.ndarray | None = None) -> np.ndarray:
    """``round(frame * gain + offset [+ noise])`` saturated to [0, 255], quantised once.

    Args:
        frame: (H, W, 3) uint8.
        gain: (H, W) or (H, W, 3) float32, unitless.
        offset: (H, W) or (H, W, 3) float32, grey levels (0..255).
        noise: optional (H, W, 3) float32 zero-mean grey levels (the sensor noise).

    Returns:
        (H, W, 3) uint8.
    """
    out = frame * three_channels(gain)
    out += three_channels(offset)
    if noise is not None:
        out += noise
    return quantise_u8(out, signed=noise is not None)
