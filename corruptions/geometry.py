"""Camera geometry the depth-aware corruptions share: the depth-free fallback distance map.

When no depth is given, fog and rain assume a flat road seen by a level camera: a pixel below
the horizon row ``cy`` sees the ground at distance ``l = z * sqrt(1 + x^2 + y^2)`` along its ray,
with ``z = camera_height * fy / (v - cy)`` and ``(x, y)`` the normalised image coordinates; the
horizon and everything above it (sky, far facades) are put at ``max_distance_m``. Distances are
capped at ``max_distance_m``. Without intrinsics, KITTI's left colour camera is assumed, scaled to
the frame (fx = fy = 0.5698 W, cx = 0.4850 W, cy = 0.4870 H, from P2 of sequences 04-10).
"""

from __future__ import annotations

import functools

import numpy as np

from corruptions import exact

KITTI_FX_PER_WIDTH = 707.0912 / 1241.0
KITTI_CX_PER_WIDTH = 601.8873 / 1241.0
KITTI_CY_PER_HEIGHT = 183.1104 / 376.0


def default_intrinsics(height: int, width: int) -> np.ndarray:
    """KITTI-like (3, 3) intrinsics for a ``height`` x ``width`` frame (pixels)."""
    f = KITTI_FX_PER_WIDTH * width
    return np.array(
        [[f, 0.0, KITTI_CX_PER_WIDTH * width], [0.0, f, KITTI_CY_PER_HEIGHT * height], [0.0, 0.0, 1.0]]
    )


def ground_plane_distance(
    height: int,
    width: int,
    intrinsics: np.ndarray | None,
    camera_height_m: float,
    max_distance_m: float,
) -> np.ndarray:
    """Fallback distance along each pixel's ray, (H, W) float32 metres (read-only, cached)."""
    k = default_intrinsics(height, width) if intrinsics is None else np.asarray(intrinsics, dtype=np.float64)
    key = (height, width, tuple(np.round(k.ravel(), 9)), float(camera_height_m), float(max_distance_m))
    return _ground_plane_distance(*key)


@functools.lru_cache(maxsize=16)
def _ground_plane_distance(
    height: int, width: int, k: tuple[float, ...], camera_height_m: float, max_distance_m: float
) -> np.ndarray:
    fx, cx, fy, cy = k[0], k[2], k[4], k[5]
    x = (np.arange(width, dtype=np.float64) - cx) / fx
    y = (np.arange(height, dtype=np.float64) - cy) / fy
    below = y > 0
    z = np.where(below, camera_height_m / np.where(below, y, 1.0), np.inf)
    dist = z[:, None] * np.sqrt(1.0 + x[None, :] ** 2 + y[:, None] ** 2)
    out = np.minimum(dist, max_distance_m).astype(np.float32)
    out.setflags(write=False)
    return out


def distance_maps(
    depth: np.ndarray | None,
    n_frames: int,
    height: int,
    width: int,
    intrinsics: np.ndarray | None,
    camera_height_m: float,
    max_distance_m: float,
) -> list[np.ndarray]:
    """Per-frame distance (H, W) float32 metres: the given depth (inf = sky) or the fallback."""
    if depth is None:
        fallback = ground_plane_distance(height, width, intrinsics, camera_height_m, max_distance_m)
        return [fallback] * n_frames
    return list(depth)


def transmission(distance_m: np.ndarray, beta_per_m: float) -> np.ndarray:
    """``exp(-beta * l)``, (H, W) float32 in [0, 1]; ``l = inf`` gives 0 (1 when beta is 0).

    Computed by :func:`corruptions.exact.exp_neg` (basic operations only: the same bits on any
    instruction set; relative error < 3e-7).
    """
    if beta_per_m == 0.0:
        return np.ones(distance_m.shape, dtype=np.float32)
    return exact.exp_neg(distance_m, float(beta_per_m))
