"""Fog: Koschmieder's homogeneous scattering model, depth-aware.

    I = J * t + A * (1 - t),    t = exp(-beta * l)

``J`` the clean image, ``A`` the airlight (grey level, drawn once per sequence), ``l`` the distance
along the ray in metres (the per-pixel depth when given, sky = inf -> pure airlight; otherwise the
flat-road fallback of :mod:`corruptions.geometry`). Meteorological visibility is about 3 / beta.
The same ``beta`` and ``A`` hold for every frame of a sequence.

Rig: one medium and one airlight for the scene, drawn from the camera-less key, so every camera
of a rig sees the same fog; each camera passes its own depth map. With ``sensor_noise`` the
sensor's noise is restored after the optics (:mod:`corruptions.sensor`, gain ``t``), from a
field drawn per camera and per frame.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from corruptions import sensor
from corruptions.base import (
    PER_CAMERA, SHARED, CorruptionSpec, Record, RigGroup, Window, check_flag, check_interval, check_number,
)
from corruptions.blend import affine_frame
from corruptions.geometry import distance_maps, transmission
from corruptions.keys import Keys, Stream

if TYPE_CHECKING:
    import torch


@dataclass(frozen=True, slots=True, kw_only=True)
class FogSeverity:
    """One fog level.

    Attributes:
        beta_per_m: extinction coefficient, 1/m (visibility ~ 3 / beta).
        airlight: [low, high] grey level of the airlight in [0, 1], drawn per sequence.
        fallback_camera_height_m: camera height above the road for the depth-free fallback.
        fallback_max_distance_m: distance given to the horizon and above when there is no depth.
        sensor_noise: restore the frame's sensor noise after the optics (``corruptions.sensor``).
    """

    beta_per_m: float
    airlight: tuple[float, float]
    fallback_camera_height_m: float
    fallback_max_distance_m: float
    sensor_noise: bool = True

    def __post_init__(self) -> None:
        check_number("fog.beta_per_m", self.beta_per_m, 0.0, 10.0)
        check_interval("fog.airlight", self.airlight, 0.0, 1.0)
        check_number("fog.fallback_camera_height_m", self.fallback_camera_height_m, 0.01, 100.0)
        check_number("fog.fallback_max_distance_m", self.fallback_max_distance_m, 1.0, 1.0e6)
        check_flag("fog.sensor_noise", self.sensor_noise)


@dataclass(frozen=True, slots=True, kw_only=True)
class FogParams:
    """Sampled fog of one sequence: extinction (1/m), airlight grey level in [0, 1], fallback geometry."""

    beta_per_m: float
    airlight: float
    fallback_camera_height_m: float
    fallback_max_distance_m: float
    sensor_noise: bool


@dataclass(frozen=True, slots=True, kw_only=True)
class FogFrameParams:
    """One frame of one camera: the seed of its sensor-noise field."""

    sensor_seed: int


def rig(params: FogParams) -> tuple[RigGroup, ...]:
    """The medium is the scene's (shared); the sensor noise is each camera's own."""
    return (
        RigGroup(name="medium", sharing=SHARED, sequence_fields=(
            "beta_per_m", "airlight", "fallback_camera_height_m", "fallback_max_distance_m")),
        RigGroup(name="sensor_model", sharing=SHARED, sequence_fields=("sensor_noise",)),
        RigGroup(name="sensor_noise", sharing=PER_CAMERA, frame_fields=("sensor_seed",)),
    )


def sample(keys: Keys, window: Window, severity: FogSeverity) -> tuple[FogParams, tuple[FogFrameParams, ...]]:
    """Draw the scene's airlight (shared by the cameras) and each frame's sensor-noise seed (per camera)."""
    u = float(keys.sequence_rng().random())
    lo, hi = severity.airlight
    params = FogParams(
        beta_per_m=float(severity.beta_per_m),
        airlight=lo + (hi - lo) * u,
        fallback_camera_height_m=float(severity.fallback_camera_height_m),
        fallback_max_distance_m=float(severity.fallback_max_distance_m),
        sensor_noise=bool(severity.sensor_noise),
    )
    frames = tuple(FogFrameParams(sensor_seed=keys.camera_noise_seed(f, Stream.SENSOR)) for f in window.frames)
    return params, frames


def fog_maps(distance_m: np.ndarray, p: FogParams) -> tuple[np.ndarray, np.ndarray]:
    """Gain ``t`` and offset ``255 A (1 - t)``, (H, W) float32 each, from distance (H, W) metres."""
    t = transmission(distance_m, p.beta_per_m)
    offset = np.subtract(np.float32(1.0), t)
    offset *= np.float32(255.0 * p.airlight)
    return t, offset


def apply(
    frames: np.ndarray, record: Record, depth: np.ndarray | None, intrinsics: np.ndarray | None
) -> np.ndarray:
    """Fog on (T, H, W, 3) uint8 frames; inputs already validated."""
    p: FogParams = record.sequence_params
    n, h, w = frames.shape[:3]
    dists = distance_maps(depth, n, h, w, intrinsics, p.fallback_camera_height_m, p.fallback_max_distance_m)
    out = np.empty_like(frames)
    for i in range(n):
        noise = sensor.frame_noise(frames[i], record.frame_params[i].sensor_seed, p.sensor_noise)
        affine_frame(frames[i], lambda rows, d=dists[i]: fog_maps(d[rows], p), noise, out=out[i])
    return out


def apply_torch(frames: torch.Tensor, record: Record, depth: torch.Tensor | None, intrinsics: Any) -> torch.Tensor:
    """Twin of :func:`apply` on float (T, 3, H, W) tensors (``corruptions.torch_ops`` helpers)."""
    from corruptions import torch_ops

    p: FogParams = record.sequence_params
    _, _, h, w = frames.shape
    t = torch_ops.transmission(torch_ops.distances(depth, h, w, intrinsics, p, frames.device), p.beta_per_m)[:, None]
    offset = p.airlight * (1.0 - t)
    if p.sensor_noise:
        offset = offset + torch_ops.restoring_noise(frames, record, torch_ops.restoring_scale(t))
    return torch_ops.affine(frames, t, offset)


SPEC = CorruptionSpec(
    name="fog",
    description="Koschmieder fog I = J t + A (1 - t), t = exp(-beta l), depth-aware",
    severity_type=FogSeverity,
    sequence_params_type=FogParams,
    frame_params_type=FogFrameParams,
    sample=sample,
    apply=apply,
    apply_torch=apply_torch,
    uses_depth=True,
    rig=rig,
)
