"""Per-pixel affine blends on uint8 frames, the last step of every image corruption.

Each corruption reduces to ``out = frame * gain + offset`` per pixel and channel (plus the sensor
noise), with gain and offset maps built from the sampled record. A frame is split into its three
channel planes once; per-pixel work is done in strips of rows of about ``STRIP_PIXELS`` pixels, one
plane at a time, so the working set stays in cache, no frame-sized float temporary is allocated and
a map shared by the channels (fog's transmission) is never copied three times. The strip layout
depends on the frame width only.

The result is rounded to nearest, ties to even, and saturated to [0, 255] (OpenCV's
``saturate_cast``); the torch backend quantises with ``torch.round`` (also ties to even), so the
two agree to a grey level. Every step is one IEEE operation per value in a fixed order (numpy
``*`` and ``+``; ``cv2.multiply`` of a uint8 plane by a float32 map with scale 1: an exact
conversion, then one product; ``cv2.split`` / ``cv2.merge`` / ``cv2.LUT`` copies; and
``cv2.add(a, b, dtype=CV_8U)``: one float add, then round and saturate), so the bytes do not
depend on the instruction set (see :mod:`corruptions.exact`; ``tests/corruptions/test_isa.py``).
"""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import TYPE_CHECKING

import cv2
import numpy as np

from corruptions.scratch import scratch

if TYPE_CHECKING:
    from corruptions.sensor import FrameNoise

STRIP_PIXELS = 1 << 16

Maps = Callable[[slice], tuple[np.ndarray, np.ndarray]]


def row_strips(height: int, width: int) -> list[slice]:
    """Row slices covering ``height`` rows, each about ``STRIP_PIXELS`` pixels."""
    rows = max(1, STRIP_PIXELS // max(1, width))
    return [slice(y, min(height, y + rows)) for y in range(0, height, rows)]


def add_u8(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """``round(a + b)`` saturated to [0, 255] (ties to even), float32 arrays of one shape: one pass, one rounding."""
    return cv2.add(a, b, dtype=cv2.CV_8U)


def _planes(frame: np.ndarray) -> tuple[list[np.ndarray], list[np.ndarray]]:
    """The frame's three channel planes and three output planes, in this thread's scratch buffers."""
    height, width = frame.shape[:2]
    planes = cv2.split(frame, [scratch(f"blend.in{c}", (height, width), np.uint8) for c in range(3)])
    return list(planes), [scratch(f"blend.out{c}", (height, width), np.uint8) for c in range(3)]


def _merged(planes: list[np.ndarray], out: np.ndarray | None) -> np.ndarray:
    """The planes interleaved into ``out`` (H, W, 3) uint8 when given, else into a new array."""
    if out is None:
        return cv2.merge(planes)
    merged = cv2.merge(planes, out)
    if merged.ctypes.data != out.ctypes.data:  # OpenCV wrote elsewhere (an unexpected layout): copy
        out[...] = merged
    return out


def affine_frame(frame: np.ndarray, maps: Maps, noise: FrameNoise | None = None, out: np.ndarray | None = None) -> np.ndarray:
    """``round(frame * gain + offset [+ noise])`` saturated to [0, 255], quantised once.

    Args:
        frame: (H, W, 3) uint8.
        maps: ``maps(rows) -> (gain, offset)`` for a strip of rows, (h, W) float32 each: the gain
            (in [0, 1] when there is noise) and the offset in grey levels, the same for the channels.
        noise: the frame's sensor noise (:class:`corruptions.sensor.FrameNoise`), restored with
            ``sqrt(1 - gain^2)``; None or silent: none.
        out: optional (H, W, 3) uint8 C-contiguous array to write the result into.

    Returns:
        (H, W, 3) uint8 (``out`` when given).
    """
    from corruptions.sensor import restoring_scale

    height, width = frame.shape[:2]
    planes, result = _planes(frame)
    restore = noise is not None and not noise.silent
    for rows in row_strips(height, width):
        gain, offset = maps(rows)
        scale = restoring_scale(gain) if restore else None
        for c, plane in enumerate(planes):
            scaled = cv2.multiply(plane[rows], gain, dtype=cv2.CV_32F)  # x g: one exact conversion and product
            if scale is None:
                result[c][rows] = add_u8(scaled, offset)
            else:
                shift = noise.field(c, rows)  # sigma_c z, grey levels
                shift *= scale
                shift += offset
                result[c][rows] = add_u8(scaled, shift)
    return _merged(result, out)


def screen_frame(
    frame: np.ndarray,
    gains: Sequence[np.ndarray],
    scales: Sequence[np.ndarray] | None,
    noise: FrameNoise | None,
    out: np.ndarray | None = None,
) -> np.ndarray:
    """``255 - round((255 - frame) g_c)``, or ``round(255 - (255 - frame) g_c + s_c n_c)``, per channel.

    Args:
        frame: (H, W, 3) uint8.
        gains: three (H, W) float32 gains on ``255 - frame``, one per channel.
        scales: three (H, W) float32 scales of the restored noise (None without noise).
        noise: the frame's sensor noise; None or silent: none.
        out: optional (H, W, 3) uint8 C-contiguous array to write the result into.

    Returns:
        (H, W, 3) uint8 (``out`` when given).
    """
    height, width = frame.shape[:2]
    planes, result = _planes(frame)
    restore = noise is not None and not noise.silent and scales is not None
    for rows in row_strips(height, width):
        for c, plane in enumerate(planes):
            dark = cv2.multiply(cv2.subtract(255, plane[rows]), gains[c][rows], dtype=cv2.CV_32F)
            if not restore:
                result[c][rows] = np.subtract(255, cv2.convertScaleAbs(dark), dtype=np.uint8)
            else:
                lifted = noise.field(c, rows)
                lifted *= scales[c][rows]
                lifted += np.float32(255.0)
                result[c][rows] = add_u8(lifted, np.negative(dark, out=dark))
    return _merged(result, out)
