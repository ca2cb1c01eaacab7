"""Snow: a bright snowfall veil with flat light, plus falling flakes at several depths.

Veil, fixed along a sequence (Koschmieder, as fog, with the extinction of the snowfall):

    x1 = c x + A (1 - c)                  (flat light under the snow cloud: contrast kept c)
    x2 = x1 t + A (1 - t),  t = exp(-beta l),  beta = 3 / V   (V the visibility in the snowfall, m)

``A`` the veil grey (drawn per sequence), ``l`` the distance along the ray (depth, or the flat-road
fallback). Flakes, per frame: ``flake_density`` flakes per megapixel shared equally by depth layers
at ``layer_distances_m``. A flake of diameter ``D`` at distance ``d`` seen through a lens of focal
length ``fx`` pixels and aperture (entrance pupil) ``a``, focused at infinity, covers a disc of radius
``fx D / 2d`` that defocus spreads to ``R = fx (D + a) / 2d`` pixels (blur circle ``fx a / d``),
so its peak opacity is ``alpha (D / (D + a))^2`` (the same light over a larger disc); below half a
pixel it covers one pixel with opacity ``alpha (fx D / 2d / 0.5)^2``. During the exposure it falls
``v tau`` metres, ``fx v tau / d`` pixels, at one angle from vertical per sequence (wind drift): its
footprint is that disc averaged along the path. Far layers are small and sharp, near ones large,
soft and faint. A flake pixel is hidden where the scene is nearer than the flake's layer;
overlapping flakes take the largest opacity ``S`` (as rain's streaks), and the flakes (grey ``b``)
are blended in: ``out = x2 (1 - S) + b S``.

Rig: one snowfall for the scene (veil extinction, grey, flat light, fall angle and flake look),
drawn from the camera-less key; the flakes are drawn per lens (``flake_seed`` keyed by the camera:
at 0.5-5 m a flake's two images lie 75-750 px apart on KITTI's 0.54 m baseline, so the near-field
flakes of the two cameras are unrelated draws, as for rain's streaks). With ``sensor_noise`` the
sensor's noise is restored after the optics with the combined gain ``c t (1 - S)``
(:mod:`corruptions.sensor`), from a field drawn per camera and per frame. Parameter choices and
their sources: ``docs/corruptions.md``.
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import cv2
import numpy as np

from corruptions import exact, sensor
from corruptions.base import (
    PER_CAMERA, SHARED, CorruptionSpec, Record, RigGroup, Window, check_flag, check_interval, check_number,
)
from corruptions.blend import affine_frame
from corruptions.errors import BadParameter
from corruptions.geometry import KITTI_FX_PER_WIDTH, distance_maps, transmission
from corruptions.keys import Keys, Stream, noise_rng
from corruptions.scratch import scratch

if TYPE_CHECKING:
    import torch

VISIBILITY_CONTRAST = 3.0  # visibility V = 3 / beta: the 5 % contrast threshold (WMO's MOR, as fog's)
MIN_SPRITE_OPACITY = 1.0 / 512.0  # flake pixels fainter than this (a quarter grey level) are not drawn


@dataclass(frozen=True, slots=True, kw_only=True)
class SnowSeverity:
    """One snow level.

    Attributes:
        visibility_m: meteorological visibility in the snowfall, m; extinction beta = 3 / V.
        airlight: [low, high] grey level (0..1) of the snow veil and the overcast sky, drawn per sequence.
        contrast: share (0..1) of the scene's contrast kept under the flat light of the snow cloud (1: none lost).
        flake_density: flakes per megapixel of frame, all layers together.
        flake_diameter_mm: diameter of a flake (an aggregate of crystals), mm.
        aperture_mm: the lens's entrance pupil, mm: it defocuses near flakes (focus at infinity).
        flake_alpha: opacity (0..1) of an in-focus flake of at least a pixel.
        flake_brightness: grey level (0..1) of a flake.
        fall_speed_m_s: fall speed of a flake, m/s (with the exposure: its motion blur).
        exposure_ms: the camera's exposure time, ms.
        angle_deg: flakes fall within +-angle of vertical (one angle per sequence: the wind), degrees.
        layer_distances_m: distances of the flake layers, metres, nearest first.
        fallback_camera_height_m, fallback_max_distance_m: depth-free fallback (see geometry).
        sensor_noise: restore the frame's sensor noise after the optics (``corruptions.sensor``).
    """

    visibility_m: float
    airlight: tuple[float, float]
    contrast: float
    flake_density: float
    flake_diameter_mm: float
    aperture_mm: float
    flake_alpha: float
    flake_brightness: float
    fall_speed_m_s: float
    exposure_ms: float
    angle_deg: float
    layer_distances_m: tuple[float, ...]
    fallback_camera_height_m: float
    fallback_max_distance_m: float
    sensor_noise: bool = True

    def __post_init__(self) -> None:
        check_number("snow.visibility_m", self.visibility_m, 1.0, 1.0e6)
        check_interval("snow.airlight", self.airlight, 0.0, 1.0)
        check_number("snow.contrast", self.contrast, 0.0, 1.0)
        check_number("snow.flake_density", self.flake_density, 0.0, 1.0e5)
        check_number("snow.flake_diameter_mm", self.flake_diameter_mm, 0.05, 50.0)
        check_number("snow.aperture_mm", self.aperture_mm, 0.0, 100.0)
        check_number("snow.flake_alpha", self.flake_alpha, 0.0, 1.0)
        check_number("snow.flake_brightness", self.flake_brightness, 0.0, 1.0)
        check_number("snow.fall_speed_m_s", self.fall_speed_m_s, 0.0, 20.0)
        check_number("snow.exposure_ms", self.exposure_ms, 0.0, 1000.0)
        check_number("snow.angle_deg", self.angle_deg, 0.0, 80.0)
        layers = self.layer_distances_m
        if not isinstance(layers, tuple) or not 1 <= len(layers) <= 8:
            raise BadParameter(f"snow.layer_distances_m must list 1 to 8 distances; got {layers!r}")
        for i, d in enumerate(layers):
            check_number(f"snow.layer_distances_m[{i}]", d, 0.05, 1000.0)
        if list(layers) != sorted(layers):
            raise BadParameter(f"snow.layer_distances_m must be nearest first (increasing); got {list(layers)}")
        check_number("snow.fallback_camera_height_m", self.fallback_camera_height_m, 0.01, 100.0)
        check_number("snow.fallback_max_distance_m", self.fallback_max_distance_m, 1.0, 1.0e6)
        check_flag("snow.sensor_noise", self.sensor_noise)


@dataclass(frozen=True, slots=True, kw_only=True)
class SnowParams:
    """Sampled snow of one sequence (see SnowSeverity); ``angle_rad`` from vertical, + to the right."""

    beta_per_m: float
    airlight: float
    contrast: float
    flake_density: float
    flake_diameter_mm: float
    aperture_mm: float
    flake_alpha: float
    flake_brightness: float
    fall_speed_m_s: float
    exposure_ms: float
    angle_rad: float
    layer_distances_m: tuple[float, ...]
    fallback_camera_height_m: float
    fallback_max_distance_m: float
    sensor_noise: bool


@dataclass(frozen=True, slots=True, kw_only=True)
class SnowFrameParams:
    """One frame of one camera: the seeds of its flake positions and of its sensor-noise field."""

    flake_seed: int
    sensor_seed: int


def rig(params: SnowParams) -> tuple[RigGroup, ...]:
    """One snowfall for the scene (veil, flat light, fall angle, flake look); flakes and sensor noise per lens."""
    return (
        RigGroup(name="veil", sharing=SHARED, sequence_fields=(
            "beta_per_m", "airlight", "contrast", "fallback_camera_height_m", "fallback_max_distance_m")),
        RigGroup(name="fall", sharing=SHARED, sequence_fields=(
            "angle_rad", "flake_density", "flake_diameter_mm", "aperture_mm", "flake_alpha", "flake_brightness",
            "fall_speed_m_s", "exposure_ms", "layer_distances_m")),
        RigGroup(name="flakes", sharing=PER_CAMERA, frame_fields=("flake_seed",)),
        RigGroup(name="sensor_model", sharing=SHARED, sequence_fields=("sensor_noise",)),
        RigGroup(name="sensor_noise", sharing=PER_CAMERA, frame_fields=("sensor_seed",)),
    )


def sample(keys: Keys, window: Window, severity: SnowSeverity) -> tuple[SnowParams, tuple[SnowFrameParams, ...]]:
    """Draw the scene's veil grey and fall angle (shared), each frame's flake and sensor seeds (per camera)."""
    u_air, u_angle = (float(x) for x in keys.sequence_rng().random(2))
    lo, hi = severity.airlight
    params = SnowParams(
        beta_per_m=VISIBILITY_CONTRAST / float(severity.visibility_m),
        airlight=lo + (hi - lo) * u_air,
        contrast=float(severity.contrast),
        flake_density=float(severity.flake_density),
        flake_diameter_mm=float(severity.flake_diameter_mm),
        aperture_mm=float(severity.aperture_mm),
        flake_alpha=float(severity.flake_alpha),
        flake_brightness=float(severity.flake_brightness),
        fall_speed_m_s=float(severity.fall_speed_m_s),
        exposure_ms=float(severity.exposure_ms),
        angle_rad=math.radians(severity.angle_deg) * (2.0 * u_angle - 1.0),
        layer_distances_m=tuple(float(d) for d in severity.layer_distances_m),
        fallback_camera_height_m=float(severity.fallback_camera_height_m),
        fallback_max_distance_m=float(severity.fallback_max_distance_m),
        sensor_noise=bool(severity.sensor_noise),
    )
    frames = tuple(
        SnowFrameParams(flake_seed=keys.camera_noise_seed(f, Stream.STREAKS), sensor_seed=keys.camera_noise_seed(f, Stream.SENSOR))
        for f in window.frames
    )
    return params, frames


@dataclass(frozen=True, slots=True)
class Sprite:
    """The footprint of one flake of a layer: pixel offsets from its centre and opacity there (read-only)."""

    dy: np.ndarray  # (n,) int64 rows
    dx: np.ndarray  # (n,) int64 columns
    alpha: np.ndarray  # (n,) float32 in (0, 1]
    reach: int  # max |offset|, pixels


def focal_px(intrinsics: np.ndarray | None, width: int) -> float:
    """Horizontal focal length in pixels: the intrinsics', else KITTI's scaled to the width."""
    return float(intrinsics[0, 0]) if intrinsics is not None else KITTI_FX_PER_WIDTH * width


@functools.lru_cache(maxsize=64)
def flake_sprite(p: SnowParams, distance_m: float, fx: float) -> Sprite:
    """One layer's flake footprint: a defocused disc of radius R averaged along its fall during the exposure.

    The coverage of a disc of radius ``R`` at a pixel whose centre is ``r`` from the disc's centre
    is ``clip(R + 1/2 - r, 0, 1)`` (a one-pixel anti-aliased edge); the footprint is its mean over
    ``K`` positions spread evenly along the fall path, times the peak opacity.
    """
    d_m, a_m = p.flake_diameter_mm / 1000.0, p.aperture_mm / 1000.0
    flake_r = fx * d_m / (2.0 * distance_m)
    radius = max(0.5, fx * (d_m + a_m) / (2.0 * distance_m))
    peak = p.flake_alpha * min(1.0, (flake_r / radius) ** 2)
    path = fx * p.fall_speed_m_s * p.exposure_ms / 1000.0 / distance_m  # pixels fallen during the exposure
    sin_a, cos_a = exact.sin_scalar(p.angle_rad), exact.cos_scalar(p.angle_rad)
    steps = max(1, int(math.ceil(path)) + 1)
    offsets = (np.arange(steps, dtype=np.float64) / max(1, steps - 1) - 0.5) * path if steps > 1 else np.zeros(1)
    reach = int(math.ceil(radius + 0.5 + path / 2.0))
    grid = np.arange(-reach, reach + 1, dtype=np.float64)
    yy, xx = np.meshgrid(grid, grid, indexing="ij")
    cover = np.zeros_like(yy)
    for s in offsets:
        r = np.sqrt((yy - s * cos_a) ** 2 + (xx - s * sin_a) ** 2)
        cover += np.clip(radius + 0.5 - r, 0.0, 1.0)
    alpha = (peak * cover / len(offsets)).astype(np.float32)
    keep = alpha >= MIN_SPRITE_OPACITY
    dy, dx = (v[keep].astype(np.int64) for v in (yy, xx))
    values = alpha[keep]
    for v in (dy, dx, values):
        v.setflags(write=False)
    return Sprite(dy=dy, dx=dx, alpha=values, reach=reach)


@dataclass(frozen=True, slots=True)
class FlakeLayer:
    """The flakes of one depth layer on a canvas padded by ``pad`` pixels on every side.

    ``index`` (n, k) int64: flat indices ``(row + pad) * (W + 2 pad) + col + pad`` of the ``k``
    sprite pixels of each of the ``n`` flakes (a flake near the border reaches into the padding,
    which is cut off at the end); ``alpha`` (k,) float32, the sprite's opacities; ``distance_m``.
    """

    index: np.ndarray
    alpha: np.ndarray
    distance_m: float


def flake_layers(p: SnowParams, flake_seed: int, height: int, width: int, fx: float) -> tuple[int, list[FlakeLayer]]:
    """The flakes of one frame, far layer first, and the canvas padding; shared by both backends (integers).

    A flake's centre is uniform over the frame widened by its sprite's reach, rounded to a pixel.
    """
    rng = noise_rng(flake_seed)
    layers = p.layer_distances_m
    per_layer = int(round(p.flake_density * height * width / 1.0e6 / len(layers)))
    sprites = [flake_sprite(p, d, fx) for d in layers]
    pad = 2 * max(sprite.reach for sprite in sprites)  # a centre up to a reach outside, its sprite a reach further
    stride = width + 2 * pad
    out = []
    for index in range(len(layers) - 1, -1, -1):
        draws = rng.random((per_layer, 2))
        if per_layer == 0:
            continue
        sprite = sprites[index]
        m = sprite.reach
        cols = np.floor(-m + (width + 2 * m) * draws[:, 0] + 0.5).astype(np.int64)
        rows = np.floor(-m + (height + 2 * m) * draws[:, 1] + 0.5).astype(np.int64)
        centres = (rows + pad) * stride + (cols + pad)
        offsets = sprite.dy * stride + sprite.dx
        out.append(FlakeLayer(index=centres[:, None] + offsets[None, :], alpha=sprite.alpha, distance_m=float(layers[index])))
    return pad, out


def flake_mask(p: SnowParams, frame: SnowFrameParams, distance: np.ndarray, fx: float) -> np.ndarray:
    """Opacity ``S`` of the flakes of one frame, (H, W) float32 in [0, 1]; ``distance`` (H, W) metres.

    A flake pixel counts where the scene is farther than its layer; overlapping flakes, of one layer
    or of several, take the largest opacity (as rain's streaks), an order-free exact maximum.
    """
    height, width = distance.shape
    pad, layers = flake_layers(p, frame.flake_seed, height, width, fx)
    shape = (height + 2 * pad, width + 2 * pad)
    far = cv2.copyMakeBorder(distance, pad, pad, pad, pad, cv2.BORDER_CONSTANT, value=0.0,  # 0: no flake there
                             dst=scratch("snow.far", shape, np.float32)).reshape(-1)
    mask = scratch("snow.mask", (far.size,), np.float32)
    mask.fill(0.0)
    for fl in layers:
        alpha = np.where(far[fl.index] > fl.distance_m, fl.alpha[None, :], np.float32(0.0))
        np.maximum.at(mask, fl.index.reshape(-1), alpha.reshape(-1))
    return mask.reshape(height + 2 * pad, width + 2 * pad)[pad : pad + height, pad : pad + width].copy()


def snow_maps(p: SnowParams, t: np.ndarray, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Gain and offset (H, W) float32 of veil + flakes, from t (H, W) and flake opacity S (H, W).

    ``gain = c t (1 - S)``; ``offset = A (1 - c t)(1 - S) + b S``, evaluated as
    ``255 (A + (b - A) S - A c t (1 - S))`` (grey levels).
    """
    veiled = np.subtract(np.float32(1.0), mask)
    veiled *= t  # t (1 - S)
    gain = np.multiply(veiled, np.float32(p.contrast))
    offset = np.multiply(veiled, np.float32(-255.0 * p.airlight * p.contrast))
    offset += mask * np.float32(255.0 * (p.flake_brightness - p.airlight))
    offset += np.float32(255.0 * p.airlight)
    return gain, offset


def apply(
    frames: np.ndarray, record: Record, depth: np.ndarray | None, intrinsics: np.ndarray | None
) -> np.ndarray:
    """Snow on (T, H, W, 3) uint8 frames; inputs already validated."""
    p: SnowParams = record.sequence_params
    n, h, w = frames.shape[:3]
    dists = distance_maps(depth, n, h, w, intrinsics, p.fallback_camera_height_m, p.fallback_max_distance_m)
    fx = focal_px(intrinsics, w)
    out = np.empty_like(frames)
    for i in range(n):
        mask = flake_mask(p, record.frame_params[i], dists[i], fx)
        noise = sensor.frame_noise(frames[i], record.frame_params[i].sensor_seed, p.sensor_noise)
        maps = lambda rows, d=dists[i], m=mask: snow_maps(p, transmission(d[rows], p.beta_per_m), m[rows])  # noqa: E731
        affine_frame(frames[i], maps, noise, out=out[i])
    return out


def flake_masks_torch(
    p: SnowParams, frames: tuple[SnowFrameParams, ...], distance: torch.Tensor, fx: float
) -> torch.Tensor:
    """Twin of :func:`flake_mask` for every frame: (T, H, W) float32; ``distance`` (T, H, W) or (1, H, W) metres."""
    import torch

    n = len(frames)
    height, width = distance.shape[-2:]
    device = distance.device
    masks = torch.empty((n, height, width), dtype=torch.float32, device=device)
    for i, frame in enumerate(frames):
        pad, layers = flake_layers(p, frame.flake_seed, height, width, fx)
        far = torch.nn.functional.pad(distance[i if distance.shape[0] == n else 0], (pad, pad, pad, pad)).reshape(-1)
        mask = torch.zeros_like(far)
        for fl in layers:
            index = torch.from_numpy(fl.index.reshape(-1)).to(device)
            alpha = torch.from_numpy(np.ascontiguousarray(np.broadcast_to(fl.alpha, fl.index.shape)).reshape(-1)).to(device)
            mask.scatter_reduce_(0, index, torch.where(far[index] > fl.distance_m, alpha, torch.zeros_like(alpha)), reduce="amax")
        masks[i] = mask.reshape(height + 2 * pad, width + 2 * pad)[pad : pad + height, pad : pad + width]
    return masks


def apply_torch(frames: torch.Tensor, record: Record, depth: torch.Tensor | None, intrinsics: Any) -> torch.Tensor:
    """Twin of :func:`apply` on float (T, 3, H, W) tensors (``corruptions.torch_ops`` helpers)."""
    from corruptions import torch_ops

    p: SnowParams = record.sequence_params
    _, _, h, w = frames.shape
    dist = torch_ops.distances(depth, h, w, intrinsics, p, frames.device)
    t = torch_ops.transmission(dist, p.beta_per_m)[:, None]  # (T or 1, 1, H, W)
    mask = flake_masks_torch(p, record.frame_params, dist, focal_px(intrinsics, w))[:, None]
    clear = 1.0 - mask
    ct = p.contrast * t
    gain = ct * clear
    offset = p.airlight * (1.0 - ct) * clear + p.flake_brightness * mask
    if p.sensor_noise:
        offset = offset + torch_ops.restoring_noise(frames, record, torch_ops.restoring_scale(gain))
    return torch_ops.affine(frames, gain, offset)


SPEC = CorruptionSpec(
    name="snow",
    description="snowfall veil (extinction, flat light) and defocused flakes falling at several depths",
    severity_type=SnowSeverity,
    sequence_params_type=SnowParams,
    frame_params_type=SnowFrameParams,
    sample=sample,
    apply=apply,
    apply_torch=apply_torch,
    uses_depth=True,
    rig=rig,
)
