"""Strong sunlight: a low sun in the frame with its glare, drawn as light added to the image.

Four parts, all fixed along a sequence (the sun stays put):

- core: a Gaussian of sigma ``sun_sigma * W`` at the sun, scaled to ``core_gain`` and clipped to
  1, blended towards white (3D_Corruptions_AD's sun; gain 1.5 saturates it inside ~0.9 sigma);
- halo (bloom): light ``halo_strength / (1 + (r / (halo_radius * sigma))^2)``, the inverse-square
  fall-off of disability glare (Stiles-Holladay: veiling luminance ~ E / theta^2);
- veil: uniform veiling glare ``veil`` over the whole frame (lens scatter), which lowers contrast;
- ghosts: soft discs of tinted light on the line from the sun through the image centre.

Light is added by a screen blend ``x + L (1 - x)`` (never darkens), then the core by
``x (1 - a) + a``; together ``1 - out = (1 - x)(1 - L)(1 - a)``, one gain map computed once per
sequence. Positions and sizes are fractions of the frame, so a record applies to
any frame size.

Rig: the sun is a direction at infinity. Rectified cameras with the same intrinsics and rotation
(KITTI P2 / P3) project it to the same pixel, so the sun position (a fraction of the frame) is
drawn once for the rig; the ghosts are internal reflections of identical lenses for that sun
position, so their geometry and tint are shared too; the veil is the lens's scatter of the same
sun at the same angle to the same optical axis, a table value, shared. Per camera: only the
sensor noise (:mod:`corruptions.sensor`), restored with the gain on ``255 - x`` and faded out by
``1 - a`` in the white core, where the sensor is saturated (a full well carries no noise).
"""

from __future__ import annotations

import colorsys
import dataclasses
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
from corruptions.blend import row_strips, screen_frame
from corruptions.errors import BadParameter
from corruptions.keys import Keys, Stream

if TYPE_CHECKING:
    import torch

GHOST_SOFT_EDGE = 0.35  # fraction of a ghost's radius over which it fades to 0


@dataclass(frozen=True, slots=True, kw_only=True)
class SunlightSeverity:
    """One sunlight level (fractions of the frame width / height unless said otherwise).

    Attributes:
        centre_u: [low, high] sun x / W, drawn per sequence.
        centre_v: [low, high] sun y / H, drawn per sequence.
        sun_sigma: Gaussian sigma of the sun / W.
        core_gain: peak of the scaled Gaussian before clipping to 1.
        halo_strength: light (0..1) of the halo at the sun.
        halo_radius: half-intensity radius of the halo, in sun sigmas.
        veil: uniform veiling glare (0..1) added over the frame.
        ghosts: [low, high] number of ghost flares.
        ghost_radius: [low, high] ghost radius / W.
        ghost_alpha: [low, high] ghost light (0..1).
        colour: RGB (0..1) of the sunlight in halo and veil.
        sensor_noise: restore the frame's sensor noise after the optics (``corruptions.sensor``).
    """

    centre_u: tuple[float, float]
    centre_v: tuple[float, float]
    sun_sigma: float
    core_gain: float
    halo_strength: float
    halo_radius: float
    veil: float
    ghosts: tuple[int, int]
    ghost_radius: tuple[float, float]
    ghost_alpha: tuple[float, float]
    colour: tuple[float, float, float]
    sensor_noise: bool = True

    def __post_init__(self) -> None:
        check_interval("sunlight.centre_u", self.centre_u, -1.0, 2.0)
        check_interval("sunlight.centre_v", self.centre_v, -1.0, 2.0)
        check_number("sunlight.sun_sigma", self.sun_sigma, 1e-4, 1.0)
        check_number("sunlight.core_gain", self.core_gain, 0.0, 100.0)
        check_number("sunlight.halo_strength", self.halo_strength, 0.0, 1.0)
        check_number("sunlight.halo_radius", self.halo_radius, 1e-3, 1000.0)
        check_number("sunlight.veil", self.veil, 0.0, 1.0)
        check_interval("sunlight.ghosts", self.ghosts, 0, 64, integer=True)
        check_interval("sunlight.ghost_radius", self.ghost_radius, 1e-4, 1.0)
        check_interval("sunlight.ghost_alpha", self.ghost_alpha, 0.0, 1.0)
        if not isinstance(self.colour, tuple) or len(self.colour) != 3:
            raise BadParameter(f"sunlight.colour must be [r, g, b] in [0, 1]; got {self.colour!r}")
        for i, c in enumerate(self.colour):
            check_number(f"sunlight.colour[{i}]", c, 0.0, 1.0)
        check_flag("sunlight.sensor_noise", self.sensor_noise)


@dataclass(frozen=True, slots=True, kw_only=True)
class SunlightParams:
    """Sampled sun of one sequence; ``ghost_*`` are parallel tuples, one entry per ghost."""

    centre_u: float
    centre_v: float
    sun_sigma: float
    core_gain: float
    halo_strength: float
    halo_radius: float
    veil: float
    colour: tuple[float, float, float]
    ghost_u: tuple[float, ...]
    ghost_v: tuple[float, ...]
    ghost_radius: tuple[float, ...]
    ghost_alpha: tuple[float, ...]
    ghost_rgb: tuple[tuple[float, float, float], ...]
    sensor_noise: bool


@dataclass(frozen=True, slots=True, kw_only=True)
class SunlightFrameParams:
    """One frame of one camera: the seed of its sensor-noise field."""

    sensor_seed: int


def rig(params: SunlightParams) -> tuple[RigGroup, ...]:
    """Sun, veil and ghosts are shared by rectified cameras with the same K; the sensor noise is each camera's."""
    return (
        RigGroup(name="sun", sharing=SHARED, sequence_fields=(
            "centre_u", "centre_v", "sun_sigma", "core_gain", "halo_strength", "halo_radius", "colour")),
        RigGroup(name="veil", sharing=SHARED, sequence_fields=("veil",)),
        RigGroup(name="ghosts", sharing=SHARED, sequence_fields=(
            "ghost_u", "ghost_v", "ghost_radius", "ghost_alpha", "ghost_rgb")),
        RigGroup(name="sensor_model", sharing=SHARED, sequence_fields=("sensor_noise",)),
        RigGroup(name="sensor_noise", sharing=PER_CAMERA, frame_fields=("sensor_seed",)),
    )


def _lerp(pair: tuple[float, float], u: float) -> float:
    return float(pair[0] + (pair[1] - pair[0]) * u)


def sample(
    keys: Keys, window: Window, severity: SunlightSeverity
) -> tuple[SunlightParams, tuple[SunlightFrameParams, ...]]:
    """Draw the sun position and the ghosts once per sequence (shared), each frame's sensor seed per camera."""
    rng = keys.sequence_rng()
    u, v, count_u = (float(x) for x in rng.random(3))
    cu, cv = _lerp(severity.centre_u, u), _lerp(severity.centre_v, v)
    lo, hi = severity.ghosts
    count = min(hi, lo + int(math.floor(count_u * (hi - lo + 1))))
    gu, gv, radius, alpha, rgb = [], [], [], [], []
    for draw in rng.random((count, 5)):
        t = 0.4 + 1.5 * float(draw[0])  # along sun -> centre: 1 at the centre, 2 at the mirror point
        gu.append(cu + t * (0.5 - cu))
        gv.append(cv + t * (0.5 - cv))
        radius.append(_lerp(severity.ghost_radius, float(draw[1])))
        alpha.append(_lerp(severity.ghost_alpha, float(draw[2])))
        r, g, b = colorsys.hsv_to_rgb(float(draw[3]), 0.25 + 0.35 * float(draw[4]), 1.0)
        rgb.append((float(r), float(g), float(b)))
    params = SunlightParams(
        centre_u=cu,
        centre_v=cv,
        sun_sigma=float(severity.sun_sigma),
        core_gain=float(severity.core_gain),
        halo_strength=float(severity.halo_strength),
        halo_radius=float(severity.halo_radius),
        veil=float(severity.veil),
        colour=tuple(float(c) for c in severity.colour),  # type: ignore[arg-type]
        ghost_u=tuple(gu),
        ghost_v=tuple(gv),
        ghost_radius=tuple(radius),
        ghost_alpha=tuple(alpha),
        ghost_rgb=tuple(rgb),
        sensor_noise=bool(severity.sensor_noise),
    )
    return params, tuple(SunlightFrameParams(sensor_seed=keys.camera_noise_seed(f, Stream.SENSOR)) for f in window.frames)


CORE_REACH_SIGMAS = 4.5  # the core is computed within 4.5 sigma of the sun (1.5 exp(-10.1) < 1e-4 beyond)


def glare_gain(p: SunlightParams, height: int, width: int) -> np.ndarray:
    """The sunlight's gain on ``255 - x``: (H, W, 3) float32 in [0, 1], read-only and cached.

    With light ``L`` (halo + veil + ghosts, per channel, clipped to 1) and core opacity ``a``,
    ``out = 255 - (255 - x) * (1 - L) (1 - a)``, which is the screen blend of ``L`` followed by
    the blend towards white. Pixel (row y, column x) has centre (x, y); the sun is at (u W, v H).
    The gain depends on the sequence's parameters only, so a sequence pays for it once.
    """
    return _glare_maps(_without_noise_switch(p), int(height), int(width))[0]


def noise_scale(p: SunlightParams, height: int, width: int) -> np.ndarray:
    """``sqrt(1 - G^2) (1 - a)``: the sensor-noise scale under the glare, (H, W, 3) float32, read-only and cached.

    ``G`` is :func:`glare_gain`; ``1 - a`` fades the restored noise out in the saturated core.
    """
    return _glare_maps(_without_noise_switch(p), int(height), int(width))[1]


def _without_noise_switch(p: SunlightParams) -> SunlightParams:
    """The glare does not depend on ``sensor_noise``: one cache entry for both settings."""
    return p if p.sensor_noise else dataclasses.replace(p, sensor_noise=True)


@functools.lru_cache(maxsize=8)
def _glare_maps(p: SunlightParams, height: int, width: int) -> tuple[np.ndarray, np.ndarray]:
    xs = np.arange(width, dtype=np.float64)
    ys = np.arange(height, dtype=np.float64)
    sigma = p.sun_sigma * width
    sx, sy = p.centre_u * width, p.centre_v * height
    dx2 = (xs - sx) ** 2
    dy2 = (ys - sy) ** 2
    inv_r2 = 1.0 / (p.halo_radius * sigma) ** 2
    gain = np.empty((height, width, 3), dtype=np.float32)
    scaled_dx2 = (dx2 * inv_r2).astype(np.float32)[None, :]
    for rows in row_strips(height, width):
        # halo: strength / (1 + r^2 / R^2); per channel 1 - L = 1 - c (halo + veil), L clipped to 1
        halo = np.divide(np.float32(p.halo_strength), (dy2[rows] * inv_r2 + 1.0).astype(np.float32)[:, None] + scaled_dx2)
        planes = []
        for c in p.colour:
            plane = np.multiply(halo, np.float32(-float(c)))
            plane += np.float32(1.0 - float(c) * p.veil)
            planes.append(plane)
        gain[rows] = np.maximum(cv2.merge(planes), np.float32(0.0))
    for gu, gv, gr, ga, rgb in zip(p.ghost_u, p.ghost_v, p.ghost_radius, p.ghost_alpha, p.ghost_rgb):
        radius = gr * width
        x0, x1, y0, y1 = pixel_box(gu * width, gv * height, radius, width, height)
        if x0 >= x1 or y0 >= y1:
            continue
        d = np.sqrt((ys[y0:y1, None] - gv * height) ** 2 + (xs[None, x0:x1] - gu * width) ** 2) / radius
        profile = np.clip((1.0 - d) / GHOST_SOFT_EDGE, 0.0, 1.0).astype(np.float32) * np.float32(ga)
        box = gain[y0:y1, x0:x1]
        box -= cv2.merge([profile * np.float32(c) for c in rgb])
        np.maximum(box, 0.0, out=box)
    scale = sensor.restoring_scale(gain)  # before the core: its (1 - a) enters once below
    x0, x1, y0, y1 = pixel_box(sx, sy, CORE_REACH_SIGMAS * sigma, width, height)
    if x0 < x1 and y0 < y1:
        gy = (p.core_gain * exact.exp_neg(dy2[y0:y1], 1.0 / (2 * sigma**2), np.float64)).astype(np.float32)
        gx = exact.exp_neg(dx2[x0:x1], 1.0 / (2 * sigma**2), np.float64).astype(np.float32)
        keep = cv2.merge([1.0 - np.minimum(np.outer(gy, gx), np.float32(1.0))] * 3)
        box = gain[y0:y1, x0:x1]
        box *= keep
        scale[y0:y1, x0:x1] = sensor.restoring_scale(np.ascontiguousarray(box)) * keep
    gain.setflags(write=False)
    scale.setflags(write=False)
    return gain, scale


def pixel_box(cx: float, cy: float, reach: float, width: int, height: int) -> tuple[int, int, int, int]:
    """Pixel bounds [x0, x1) x [y0, y1) of the square of half-side ``reach`` around (cx, cy), clipped."""
    x0, x1 = max(0, int(math.floor(cx - reach))), min(width, int(math.ceil(cx + reach)) + 1)
    y0, y1 = max(0, int(math.floor(cy - reach))), min(height, int(math.ceil(cy + reach)) + 1)
    return x0, x1, y0, y1


@functools.lru_cache(maxsize=8)
def glare_planes(p: SunlightParams, height: int, width: int) -> tuple[tuple[np.ndarray, ...], tuple[np.ndarray, ...]]:
    """:func:`glare_gain` and :func:`noise_scale` as three contiguous (H, W) channel planes each (cached)."""
    gain, scale = _glare_maps(_without_noise_switch(p), int(height), int(width))
    return tuple(cv2.split(gain)), tuple(cv2.split(scale))


def apply(
    frames: np.ndarray, record: Record, depth: np.ndarray | None, intrinsics: np.ndarray | None
) -> np.ndarray:
    """Sunlight on (T, H, W, 3) uint8 frames; the gain is built once for the sequence."""
    p: SunlightParams = record.sequence_params
    n, h, w = frames.shape[:3]
    gains, scales = glare_planes(_without_noise_switch(p), h, w)
    out = np.empty_like(frames)
    for i in range(n):
        noise = sensor.frame_noise(frames[i], record.frame_params[i].sensor_seed, p.sensor_noise)
        screen_frame(frames[i], gains, scales if p.sensor_noise else None, noise, out=out[i])
    return out


def glare_maps_torch(p: SunlightParams, height: int, width: int, device: torch.device) -> tuple[torch.Tensor, torch.Tensor]:
    """Twin of :func:`glare_gain` and :func:`noise_scale` on ``device``: (3, H, W) float32 each."""
    import torch

    from corruptions.torch_ops import restoring_scale

    xs = torch.arange(width, dtype=torch.float64, device=device)
    ys = torch.arange(height, dtype=torch.float64, device=device)
    sigma = p.sun_sigma * width
    sx, sy = p.centre_u * width, p.centre_v * height
    dx2, dy2 = (xs - sx) ** 2, (ys - sy) ** 2
    inv_r2 = 1.0 / (p.halo_radius * sigma) ** 2
    denominator = (dy2 * inv_r2 + 1.0).float()[:, None] + (dx2 * inv_r2).float()[None, :]
    halo = p.halo_strength / denominator
    colour = torch.tensor(p.colour, dtype=torch.float32, device=device)[:, None, None]
    planes = 1.0 - colour * (halo[None] + p.veil)
    for gu, gv, gr, ga, rgb in zip(p.ghost_u, p.ghost_v, p.ghost_radius, p.ghost_alpha, p.ghost_rgb):
        radius = gr * width
        x0, x1, y0, y1 = pixel_box(gu * width, gv * height, radius, width, height)
        if x0 >= x1 or y0 >= y1:
            continue
        d = torch.sqrt((ys[y0:y1, None] - gv * height) ** 2 + (xs[None, x0:x1] - gu * width) ** 2) / radius
        profile = torch.clamp((1.0 - d) / GHOST_SOFT_EDGE, 0.0, 1.0).float() * ga
        tint = torch.tensor(rgb, dtype=torch.float32, device=device)[:, None, None]
        planes[:, y0:y1, x0:x1] -= tint * profile[None]
    planes = planes.clamp_(min=0.0)
    scale = restoring_scale(planes)
    x0, x1, y0, y1 = pixel_box(sx, sy, CORE_REACH_SIGMAS * sigma, width, height)
    if x0 < x1 and y0 < y1:
        core = (p.core_gain * torch.exp(-dy2[y0:y1] / (2 * sigma**2)))[:, None] * torch.exp(-dx2[x0:x1] / (2 * sigma**2))[None, :]
        keep = (1.0 - torch.clamp(core, max=1.0)).float()[None]
        planes[:, y0:y1, x0:x1] *= keep
        scale[:, y0:y1, x0:x1] = restoring_scale(planes[:, y0:y1, x0:x1]) * keep
    return planes, scale


def apply_torch(frames: torch.Tensor, record: Record, depth: Any, intrinsics: Any) -> torch.Tensor:
    """Twin of :func:`apply` on float (T, 3, H, W) tensors."""
    from corruptions import torch_ops

    p: SunlightParams = record.sequence_params
    _, _, h, w = frames.shape
    gain, scale = glare_maps_torch(p, h, w, frames.device)
    offset = 1.0 - gain[None]  # 1 - (1 - x) g = x g + (1 - g)
    if p.sensor_noise:
        offset = offset + torch_ops.restoring_noise(frames, record, scale[None])
    return torch_ops.affine(frames, gain[None], offset)


SPEC = CorruptionSpec(
    name="sunlight",
    description="a low sun in the frame: white core, glare halo, veiling glare, ghost flares",
    severity_type=SunlightSeverity,
    sequence_params_type=SunlightParams,
    frame_params_type=SunlightFrameParams,
    sample=sample,
    apply=apply,
    apply_torch=apply_torch,
    uses_depth=False,
    rig=rig,
)
