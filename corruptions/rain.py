"""Rain: a rain veil (extinction, overcast light, lens haze) plus streaks drawn at several depths.

Veil, fixed along a sequence:

    x1 = g x t + A (1 - t),  t = exp(-beta l),  beta = 0.312 R^0.67 / km   (R in mm/h)
    x2 = x1 (1 - h) + A h

with ``g`` the overcast illumination gain, ``A`` the veil grey level (drawn per sequence), ``l``
the distance along the ray (depth, or the flat-road fallback) and ``h`` the haze of water on the
lens. Streaks: per frame, ``streak_density`` streaks per megapixel shared equally by depth layers at
``layer_distances_m`` (the far layers stand for many small drops, whose growing number with
distance is absorbed into the veil, as in layered rain renderers); length and opacity shrink as
d0 / d and sqrt(d0 / d). All streaks of a sequence fall at one angle; their
positions are redrawn every frame from the frame's recorded ``streak_seed``. A streak point is
hidden where the scene is nearer than its layer. The streak layer is blurred and blended in:
``out = x2 (1 - S) + b S``.

Rig: one rain for the scene (veil extinction, airlight, fall angle), drawn from the camera-less
key; the streaks are drawn per lens (``streak_seed`` keyed by the camera). With ``sensor_noise``
the sensor's noise is restored after the optics with the combined gain ``g t (1 - h)(1 - S)``
(:mod:`corruptions.sensor`), from a field drawn per camera and per frame.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from corruptions import exact, sensor
from corruptions.base import (
    PER_CAMERA, SHARED, CorruptionSpec, Record, RigGroup, Window, check_flag, check_interval, check_number,
)
from corruptions.blend import affine_frame
from corruptions.errors import BadParameter
from corruptions.geometry import distance_maps, transmission
from corruptions.keys import Keys, Stream, noise_rng
from corruptions.scratch import scratch

if TYPE_CHECKING:
    import torch


@dataclass(frozen=True, slots=True, kw_only=True)
class RainSeverity:
    """One rain level.

    Attributes:
        rain_rate_mm_h: rain rate R, mm/h; sets the veil's extinction 0.312 R^0.67 per km.
        illumination: gain (0..1) of scene light under rain clouds.
        airlight: [low, high] grey level (0..1) of the veil and overcast sky, drawn per sequence.
        lens_haze: blend (0..1) towards the veil grey by water on the lens.
        streak_density: streaks per megapixel of frame, all layers together.
        streak_length: [low, high] length of a nearest-layer streak / H.
        angle_deg: streaks fall within +-angle of vertical (one angle per sequence), degrees.
        streak_alpha: opacity (0..1) of a nearest-layer streak.
        streak_brightness: grey level (0..1) of a streak.
        blur_sigma: Gaussian blur of the streak layer / W.
        layer_distances_m: distances of the streak layers, metres, nearest first.
        fallback_camera_height_m, fallback_max_distance_m: depth-free fallback (see geometry).
        sensor_noise: restore the frame's sensor noise after the optics (``corruptions.sensor``).
    """

    rain_rate_mm_h: float
    illumination: float
    airlight: tuple[float, float]
    lens_haze: float
    streak_density: float
    streak_length: tuple[float, float]
    angle_deg: float
    streak_alpha: float
    streak_brightness: float
    blur_sigma: float
    layer_distances_m: tuple[float, ...]
    fallback_camera_height_m: float
    fallback_max_distance_m: float
    sensor_noise: bool = True

    def __post_init__(self) -> None:
        check_number("rain.rain_rate_mm_h", self.rain_rate_mm_h, 0.0, 1000.0)
        check_number("rain.illumination", self.illumination, 0.0, 1.0)
        check_interval("rain.airlight", self.airlight, 0.0, 1.0)
        check_number("rain.lens_haze", self.lens_haze, 0.0, 1.0)
        check_number("rain.streak_density", self.streak_density, 0.0, 1.0e5)
        check_interval("rain.streak_length", self.streak_length, 0.0, 2.0)
        check_number("rain.angle_deg", self.angle_deg, 0.0, 80.0)
        check_number("rain.streak_alpha", self.streak_alpha, 0.0, 1.0)
        check_number("rain.streak_brightness", self.streak_brightness, 0.0, 1.0)
        check_number("rain.blur_sigma", self.blur_sigma, 0.0, 0.05)
        layers = self.layer_distances_m
        if not isinstance(layers, tuple) or not 1 <= len(layers) <= 8:
            raise BadParameter(f"rain.layer_distances_m must list 1 to 8 distances; got {layers!r}")
        for i, d in enumerate(layers):
            check_number(f"rain.layer_distances_m[{i}]", d, 0.05, 1000.0)
        if list(layers) != sorted(layers):
            raise BadParameter(f"rain.layer_distances_m must be nearest first (increasing); got {list(layers)}")
        check_number("rain.fallback_camera_height_m", self.fallback_camera_height_m, 0.01, 100.0)
        check_number("rain.fallback_max_distance_m", self.fallback_max_distance_m, 1.0, 1.0e6)
        check_flag("rain.sensor_noise", self.sensor_noise)


@dataclass(frozen=True, slots=True, kw_only=True)
class RainParams:
    """Sampled rain of one sequence (see RainSeverity); ``angle_rad`` from vertical, + to the right."""

    beta_per_m: float
    illumination: float
    airlight: float
    lens_haze: float
    streak_density: float
    streak_length: tuple[float, float]
    angle_rad: float
    streak_alpha: float
    streak_brightness: float
    blur_sigma: float
    layer_distances_m: tuple[float, ...]
    fallback_camera_height_m: float
    fallback_max_distance_m: float
    sensor_noise: bool


@dataclass(frozen=True, slots=True, kw_only=True)
class RainFrameParams:
    """One frame of one camera: the seeds of its streak positions and of its sensor-noise field."""

    streak_seed: int
    sensor_seed: int


def rig(params: RainParams) -> tuple[RigGroup, ...]:
    """One rain for the scene (veil, fall angle, streak look); streaks and sensor noise per lens."""
    return (
        RigGroup(name="veil", sharing=SHARED, sequence_fields=(
            "beta_per_m", "illumination", "airlight", "lens_haze", "fallback_camera_height_m", "fallback_max_distance_m")),
        RigGroup(name="fall", sharing=SHARED, sequence_fields=(
            "angle_rad", "streak_density", "streak_length", "streak_alpha", "streak_brightness", "blur_sigma",
            "layer_distances_m")),
        RigGroup(name="streaks", sharing=PER_CAMERA, frame_fields=("streak_seed",)),
        RigGroup(name="sensor_model", sharing=SHARED, sequence_fields=("sensor_noise",)),
        RigGroup(name="sensor_noise", sharing=PER_CAMERA, frame_fields=("sensor_seed",)),
    )


def extinction_per_m(rain_rate_mm_h: float) -> float:
    """Rain extinction coefficient, 1/m: 0.312 R^0.67 per km (rain-rendering's veil model; exact power)."""
    return 0.312 * exact.pow_scalar(float(rain_rate_mm_h), 0.67) / 1000.0


def sample(keys: Keys, window: Window, severity: RainSeverity) -> tuple[RainParams, tuple[RainFrameParams, ...]]:
    """Draw the scene's veil grey and fall angle (shared), each frame's streak and sensor seeds (per camera)."""
    u_air, u_angle = (float(x) for x in keys.sequence_rng().random(2))
    lo, hi = severity.airlight
    params = RainParams(
        beta_per_m=extinction_per_m(severity.rain_rate_mm_h),
        illumination=float(severity.illumination),
        airlight=lo + (hi - lo) * u_air,
        lens_haze=float(severity.lens_haze),
        streak_density=float(severity.streak_density),
        streak_length=(float(severity.streak_length[0]), float(severity.streak_length[1])),
        angle_rad=math.radians(severity.angle_deg) * (2.0 * u_angle - 1.0),
        streak_alpha=float(severity.streak_alpha),
        streak_brightness=float(severity.streak_brightness),
        blur_sigma=float(severity.blur_sigma),
        layer_distances_m=tuple(float(d) for d in severity.layer_distances_m),
        fallback_camera_height_m=float(severity.fallback_camera_height_m),
        fallback_max_distance_m=float(severity.fallback_max_distance_m),
        sensor_noise=bool(severity.sensor_noise),
    )
    frames = tuple(
        RainFrameParams(streak_seed=keys.camera_noise_seed(f, Stream.STREAKS), sensor_seed=keys.camera_noise_seed(f, Stream.SENSOR))
        for f in window.frames
    )
    return params, frames


@dataclass(frozen=True, slots=True)
class StreakLayer:
    """Rasterised streak points of one depth layer: rows, columns (int64), opacity, distance (m)."""

    rows: np.ndarray
    cols: np.ndarray
    alpha: float
    distance_m: float


def streak_layers(p: RainParams, streak_seed: int, height: int, width: int) -> list[StreakLayer]:
    """The streak pixels of one frame, far layer first; shared by both backends (exact integers)."""
    rng = noise_rng(streak_seed)
    layers = np.asarray(p.layer_distances_m, dtype=np.float64)
    per_layer = int(round(p.streak_density * height * width / 1.0e6 / len(layers)))
    sin_a, cos_a = exact.sin_scalar(p.angle_rad), exact.cos_scalar(p.angle_rad)
    out = []
    for index in range(len(layers) - 1, -1, -1):
        scale = float(layers[0] / layers[index])
        draws = rng.random((per_layer, 3))
        if per_layer == 0:
            continue
        lo, hi = (p.streak_length[0] * height * scale, p.streak_length[1] * height * scale)
        length = lo + (hi - lo) * draws[:, 2]
        dx, dy = length * sin_a, length * cos_a
        x_lo, x_hi = min(0.0, -float(np.max(dx))), max(float(width), width - float(np.min(dx)))
        x0 = x_lo + (x_hi - x_lo) * draws[:, 0]
        y0 = -float(np.max(dy)) + (height + float(np.max(dy))) * draws[:, 1]
        steps = max(2, int(math.ceil(hi)) + 1)
        t = np.arange(steps, dtype=np.float64) / float(steps - 1)
        cols = np.floor(x0[:, None] + t[None, :] * dx[:, None] + 0.5).astype(np.int64).ravel()
        rows = np.floor(y0[:, None] + t[None, :] * dy[:, None] + 0.5).astype(np.int64).ravel()
        keep = (rows >= 0) & (rows < height) & (cols >= 0) & (cols < width)
        alpha = float(exact.quantise(np.float32(p.streak_alpha * math.sqrt(scale)), dtype=np.float64))  # 2^-11 grid
        out.append(StreakLayer(rows=rows[keep], cols=cols[keep], alpha=alpha, distance_m=float(layers[index])))
    return out


def blur_kernel_size(sigma_px: float) -> int:
    """Odd Gaussian kernel size covering +-3 sigma (both backends use it)."""
    return 2 * int(math.ceil(3.0 * sigma_px)) + 1


def line_peak(sigma_px: float) -> float:
    """Peak of a 1-px line after the blur: the kernel's centre weight (1 without blur)."""
    if sigma_px <= 0.0:
        return 1.0
    k = blur_kernel_size(sigma_px)
    return float(exact.dyadic_kernel(k, sigma_px)[k // 2])


def streak_mask(p: RainParams, frame: RainFrameParams, distance: np.ndarray) -> np.ndarray:
    """Opacity of the streaks of one frame, (H, W) float32 in [0, 1]; ``distance`` (H, W) metres.

    The streak pixels take the largest opacity of their visible layers (on the ``2^-11`` grid), the layer is
    blurred exactly (:func:`corruptions.exact.blur_exact`), then scaled by ``1 / line_peak`` so that
    a blurred 1-px line keeps its opacity, and clipped to 1.
    """
    height, width = distance.shape
    sigma = p.blur_sigma * width
    units = scratch("rain.units", (height * width,), np.float32)  # opacity in units of 2^-11
    units.fill(0.0)
    flat = distance.reshape(-1)
    for layer in streak_layers(p, frame.streak_seed, height, width):  # far first: a nearer layer is never fainter,
        index = layer.rows * width + layer.cols                       # so writing it over is the maximum
        units[index[flat[index] > layer.distance_m]] = np.float32(layer.alpha * (1 << exact.BLUR_BITS))
    units = units.reshape(height, width)
    if sigma > 0.0:
        mask = exact.blur_exact(units, blur_kernel_size(sigma), sigma)
        mask *= np.float32(1.0 / line_peak(sigma))
    else:
        mask = np.multiply(units, np.float32(1.0 / (1 << exact.BLUR_BITS)))
    return np.minimum(mask, np.float32(1.0), out=mask)


def rain_maps(p: RainParams, t: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gain and offset (H, W) float32 of veil + streaks, from t (H, W) and streak opacity S (H, W).

    ``gain = g t (1 - h)(1 - S)``; ``offset = A (1 - S)(1 - t (1 - h)) + b S``, evaluated as
    ``255 (A + (b - A) S - A (1 - h) t (1 - S))`` (grey levels).
    """
    veiled = np.subtract(np.float32(1.0), mask)
    veiled *= t  # t (1 - S)
    gain = np.multiply(veiled, np.float32(p.illumination * (1.0 - p.lens_haze)))
    offset = np.multiply(veiled, np.float32(-255.0 * p.airlight * (1.0 - p.lens_haze)))
    offset += mask * np.float32(255.0 * (p.streak_brightness - p.airlight))
    offset += np.float32(255.0 * p.airlight)
    return gain, offset


def apply(
    frames: np.ndarray, record: Record, depth: np.ndarray | None, intrinsics: np.ndarray | None
) -> np.ndarray:
    """Rain on (T, H, W, 3) uint8 frames; inputs already validated."""
    p: RainParams = record.sequence_params
    n, h, w = frames.shape[:3]
    dists = distance_maps(depth, n, h, w, intrinsics, p.fallback_camera_height_m, p.fallback_max_distance_m)
    out = np.empty_like(frames)
    for i in range(n):
        mask = streak_mask(p, record.frame_params[i], dists[i])
        noise = sensor.frame_noise(frames[i], record.frame_params[i].sensor_seed, p.sensor_noise)
        maps = lambda rows, d=dists[i], m=mask: rain_maps(p, transmission(d[rows], p.beta_per_m), m[rows])  # noqa: E731
        affine_frame(frames[i], maps, noise, out=out[i])
    return out


def streak_masks_torch(p: RainParams, frames: tuple[RainFrameParams, ...], distance: torch.Tensor) -> torch.Tensor:
    """Twin of :func:`streak_mask` for every frame: (T, H, W) float32 (the same dyadic kernel, float32 sums).

    ``distance`` is (T, H, W) or (1, H, W) metres; the blur runs once on the whole batch.
    """
    import kornia
    import torch

    n = len(frames)
    height, width = distance.shape[-2:]
    sigma = p.blur_sigma * width
    masks = torch.zeros((n, height, width), dtype=torch.float32, device=distance.device)
    for i, frame in enumerate(frames):
        dist, mask = distance[i if distance.shape[0] == n else 0], masks[i]
        for layer in streak_layers(p, frame.streak_seed, height, width):
            rows = torch.from_numpy(layer.rows).to(distance.device)
            cols = torch.from_numpy(layer.cols).to(distance.device)
            visible = dist[rows, cols] > layer.distance_m
            rows, cols = rows[visible], cols[visible]
            mask[rows, cols] = torch.clamp(mask[rows, cols], min=layer.alpha)
    if sigma > 0.0:
        k = blur_kernel_size(sigma)
        kernel = torch.from_numpy(np.array(exact.dyadic_kernel(k, sigma))).to(distance.device)[None]
        one = torch.ones((1, 1), dtype=torch.float32, device=distance.device)
        grid = float(1 << exact.BLUR_BITS)
        along_x = kornia.filters.filter2d_separable(masks[:, None] * grid, kernel, one, border_type="replicate")
        masks = kornia.filters.filter2d_separable(torch.round(along_x) / grid, one, kernel, border_type="replicate")[:, 0]
        masks = masks * float(np.float32(1.0 / line_peak(sigma)))
    return masks.clamp_(max=1.0)


def apply_torch(frames: torch.Tensor, record: Record, depth: torch.Tensor | None, intrinsics: Any) -> torch.Tensor:
    """Twin of :func:`apply` on float (T, 3, H, W) tensors (``corruptions.torch_ops`` helpers)."""
    from corruptions import torch_ops

    p: RainParams = record.sequence_params
    _, _, h, w = frames.shape
    dist = torch_ops.distances(depth, h, w, intrinsics, p, frames.device)
    t = torch_ops.transmission(dist, p.beta_per_m)[:, None]  # (T or 1, 1, H, W)
    mask = streak_masks_torch(p, record.frame_params, dist)[:, None]
    clear = 1.0 - mask
    gain = (p.illumination * (1.0 - p.lens_haze)) * t * clear
    offset = p.airlight * (1.0 - (1.0 - p.lens_haze) * t) * clear + p.streak_brightness * mask
    if p.sensor_noise:
        offset = offset + torch_ops.restoring_noise(frames, record, torch_ops.restoring_scale(gain))
    return torch_ops.affine(frames, gain, offset)


SPEC = CorruptionSpec(
    name="rain",
    description="rain veil (extinction, overcast light, lens haze) and streaks at several depths",
    severity_type=RainSeverity,
    sequence_params_type=RainParams,
    frame_params_type=RainFrameParams,
    sample=sample,
    apply=apply,
    apply_torch=apply_torch,
    uses_depth=True,
    rig=rig,
)
