"""Test frames: a procedurally drawn street with exact depth, and a tiny tree of the project's generator.

A level camera 1.65 m above a flat road between two rows of facades (x = +-7 m, 4..45 m ahead,
9-14 m tall) and a far wall at 48 m with a gap; sky above. Distances are along the ray (metres),
inf for sky, like ``depth_2`` of the dataset.
"""

from __future__ import annotations

import atexit
import functools
import shutil
import tempfile
from pathlib import Path

import numpy as np

from corruptions.geometry import default_intrinsics

CAMERA_HEIGHT_M = 1.65
STEREO_BASELINE_M = 0.532  # KITTI: (P2[0, 3] - P3[0, 3]) / fx of sequence 00
NOISE_SIGMA = 0.015  # sensor noise of the drawn frames, fraction of full scale (3.8 grey levels)


def street_scene(
    height: int = 185,
    width: int = 610,
    *,
    variant: int = 0,
    camera_x_m: float = 0.0,
    noise_sigma: float = NOISE_SIGMA,
    texture: float = 0.0,
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(image (H, W, 3) uint8 RGB, distance (H, W) float32 metres, intrinsics (3, 3)).

    Args:
        height, width: frame size, pixels.
        variant: which of two facade layouts (0 or 1).
        camera_x_m: the camera's offset to the right along x, metres (``STEREO_BASELINE_M`` draws the
            right camera of a rectified pair: same intrinsics and rotation as the left one at 0).
        noise_sigma: standard deviation of the Gaussian sensor noise, fraction of full scale (0: none).
        texture: amplitude (fraction of full scale, peak to peak) of a value-noise grain fixed to the
            surfaces (15 cm cells: 5 px at 10 m, sub-pixel beyond 50 m), for the noise estimator's
            tests (0: none).
    """
    with np.errstate(invalid="ignore"):  # inf % x on rays that miss a surface
        return _draw(height, width, variant, camera_x_m, noise_sigma, texture)


def _hash01(i: np.ndarray, j: np.ndarray) -> np.ndarray:
    """A fixed pseudo-random value in [0, 1) per integer lattice point (i, j)."""
    h = np.sin(i * 12.9898 + j * 78.233) * 43758.5453
    return h - np.floor(h)


def _grain(a: np.ndarray, b: np.ndarray, cell_m: float = 0.15) -> np.ndarray:
    """Value noise in [-0.5, 0.5] over surface coordinates (a, b) metres: lattice values every
    ``cell_m``, smoothstep-interpolated (smooth near the camera, aliased far away, like a render)."""
    a = np.nan_to_num(a / cell_m, posinf=0.0, neginf=0.0)
    b = np.nan_to_num(b / cell_m, posinf=0.0, neginf=0.0)
    i, j = np.floor(a), np.floor(b)
    fa, fb = a - i, b - j
    sa, sb = fa * fa * (3 - 2 * fa), fb * fb * (3 - 2 * fb)
    top = _hash01(i, j) * (1 - sa) + _hash01(i + 1, j) * sa
    bottom = _hash01(i, j + 1) * (1 - sa) + _hash01(i + 1, j + 1) * sa
    return top * (1 - sb) + bottom * sb - 0.5


def _draw(
    height: int, width: int, variant: int, camera_x_m: float, noise_sigma: float, texture: float
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    k = default_intrinsics(height, width)
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    dx, dy = (u - k[0, 2]) / k[0, 0], (v - k[1, 2]) / k[1, 1]  # ray (dx, dy, 1), y down
    norm = np.sqrt(1 + dx**2 + dy**2)
    z = np.full(u.shape, np.inf)
    rgb = np.zeros(u.shape + (3,))
    sky = np.clip(0.5 - dy * 2.0, 0, 1)[..., None]
    rgb[:] = sky * np.array([0.55, 0.72, 0.95]) + (1 - sky) * np.array([0.75, 0.82, 0.92])
    # road: y = camera height
    zg = np.where(dy > 1e-6, CAMERA_HEIGHT_M / np.maximum(dy, 1e-6), np.inf)
    xg = camera_x_m + zg * dx
    road = np.isfinite(zg)
    stripe = (np.abs(xg) < 0.12) & ((zg % 6.0) < 3.0)
    road_rgb = np.where(stripe[..., None], [0.85, 0.85, 0.8], [0.32, 0.32, 0.34])
    road_rgb = np.where((np.abs(xg) > 5.0)[..., None], [0.55, 0.52, 0.48], road_rgb)  # sidewalk
    z = np.where(road, zg, z)
    rgb = np.where(road[..., None], road_rgb, rgb)
    grain = np.where(road, _grain(xg, zg), 0.0)
    # facades x = +-7 m
    for side, tint in ((-1, np.array([0.62, 0.45, 0.36])), (1, np.array([0.5, 0.55, 0.6]))):
        zf = np.where(side * dx > 1e-6, (7.0 - side * camera_x_m) / np.maximum(side * dx, 1e-6), np.inf)
        yf = zf * dy
        height_m = 9.0 + 5.0 * ((np.floor(zf / 8.0) + variant) % 2)
        hit = (zf > 4.0) & (zf < 45.0) & (yf > CAMERA_HEIGHT_M - height_m) & (yf < CAMERA_HEIGHT_M) & (zf < z)
        window = ((zf % 3.0) < 1.4) & (((yf - CAMERA_HEIGHT_M) % 3.0) < 1.5)
        shade = 0.9 if side < 0 else 0.65
        colour = np.where(window[..., None], [0.2, 0.25, 0.3], tint * shade)
        z = np.where(hit, zf, z)
        rgb = np.where(hit[..., None], colour, rgb)
        grain = np.where(hit, _grain(zf, yf), grain)
    # far wall at 48 m with a 6 m gap in the middle
    zw = np.full(u.shape, 48.0)
    xw, yw = camera_x_m + zw * dx, zw * dy
    wall = (np.abs(xw) < 7.0) & (np.abs(xw) > 3.0) & (yw > CAMERA_HEIGHT_M - 12.0) & (yw < CAMERA_HEIGHT_M) & (zw < z)
    z = np.where(wall, zw, z)
    rgb = np.where(wall[..., None], [0.45, 0.42, 0.4], rgb)
    grain = np.where(wall, _grain(xw, yw), grain)
    if texture > 0.0:
        rgb = np.clip(rgb + texture * grain[..., None], 0, 1)
    if noise_sigma > 0.0:
        rng = np.random.Generator(np.random.PCG64(1234 + variant + (0 if camera_x_m == 0.0 else 7919)))
        rgb = np.clip(rgb + rng.normal(0.0, noise_sigma, rgb.shape), 0, 1)
    image = np.floor(rgb * 255 + 0.5).astype(np.uint8)
    distance = (z * norm).astype(np.float32)
    return image, distance, k


def street_sequence(
    n: int, height: int = 185, width: int = 610, *, camera_x_m: float = 0.0
) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(frames (T, H, W, 3) uint8, depth (T, H, W) float32, intrinsics): frames of two variants."""
    scenes = [street_scene(height, width, variant=i % 2, camera_x_m=camera_x_m) for i in range(n)]
    return np.stack([s[0] for s in scenes]), np.stack([s[1] for s in scenes]), scenes[0][2]


def stereo_street(n: int, height: int = 185, width: int = 610) -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """``{"image_2": (frames, depth, K), "image_3": (...)}``: a rectified pair, the right camera 0.532 m along x."""
    return {"image_2": street_sequence(n, height, width), "image_3": street_sequence(n, height, width, camera_x_m=STEREO_BASELINE_M)}


@functools.lru_cache(maxsize=1)
def synthetic_tree() -> Path:
    """A tiny dataset written by the project's generator (one val sequence, 8 frames of 610 x 185),
    made once per test process in a temporary folder."""
    from reliocc.data.synthetic.config import SyntheticConfig
    from reliocc.data.synthetic.writer import generate_dataset

    folder = Path(tempfile.mkdtemp(prefix="reliocc-corruption-tests-"))
    atexit.register(shutil.rmtree, folder, ignore_errors=True)
    config = SyntheticConfig(seed=0, sequences={"train": 0, "calib": 0, "val": 1}, frames_per_sequence=8,
                             label_every=5, image_width=610, image_height=185, grid=(64, 64, 8))
    generate_dataset(folder / "dataset", config, workers=1)
    return folder / "dataset"


def synthetic_frames() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(frames (8, 185, 610, 3) uint8, depth (8, 185, 610) metres, intrinsics) rendered by the generator."""
    from reliocc.data import semantickitti as sk

    seq = synthetic_tree() / "sequences" / "00"
    frames = np.stack([sk.read_image(seq / "image_2" / f"{i:06d}.png") for i in range(8)])
    depth = np.stack([sk.read_depth(seq / "depth_2" / f"{i:06d}.png") for i in range(8)])
    return frames, depth, sk.read_calib(seq / "calib.txt").K2
