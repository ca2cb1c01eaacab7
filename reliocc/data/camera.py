"""Camera geometry shared by the dataset and the synthetic world: resizing intrinsics.

Pixel centres sit at integer coordinates (OpenCV's convention, also ``cv2.resize``'s): resizing
an image by ``s`` maps ``u -> (u + 0.5) * s - 0.5``, so ``fx -> s * fx`` and ``cx -> (cx + 0.5) * s - 0.5``.
"""

from __future__ import annotations

import numpy as np

__all__ = ["scale_projection", "scale_intrinsics"]


def scale_projection(P: np.ndarray, from_size: tuple[int, int], to_size: tuple[int, int]) -> np.ndarray:
    """Scale a (3, 3) or (3, 4) projection from an image of ``from_size`` (W, H) to ``to_size`` (W, H) pixels."""
    P = np.asarray(P, dtype=np.float64)
    sx = to_size[0] / from_size[0]
    sy = to_size[1] / from_size[1]
    out = P.copy()
    out[0] = sx * P[0] + (0.5 * sx - 0.5) * P[2]
    out[1] = sy * P[1] + (0.5 * sy - 0.5) * P[2]
    return out


def scale_intrinsics(K: np.ndarray, from_size: tuple[int, int], to_size: tuple[int, int]) -> np.ndarray:
    """(3, 3) intrinsics of an image of ``from_size`` (W, H) resized to ``to_size`` (W, H)."""
    return scale_projection(K, from_size, to_size)
