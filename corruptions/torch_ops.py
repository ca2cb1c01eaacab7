"""Shared helpers of the torch backend (tensors, devices, distances, the sensor-noise twin); no corruption here.

Each corruption's torch ``apply_torch`` lives in its own module (``corruptions.fog`` ...) and
imports this module when called, so this module imports no corruption (no import cycle) and numpy
users never load torch. The torch backend replays the same numpy-sampled
:class:`~corruptions.base.Record` as the OpenCV/numpy reference and draws nothing itself (rain
streak pixels come from the shared integer rasteriser; the sensor-noise field is the numpy array of
:func:`corruptions.sensor.standard_normal_field`, moved to the device), so the two backends agree
within ``PARITY_TOLERANCE`` grey levels after quantisation. Only functional torch and kornia ops are
used (``kornia.filters.filter2d_separable`` for the rain streaks' blur, tensor slicing for the noise
estimator), never kornia augmentation modules, whose randomness is global. The device and dtype follow the input
frames; maps are computed in float32.

:func:`apply_uint8` is the ``backend="kornia"`` path of :func:`corruptions.apply`: uint8 numpy in,
uint8 numpy out, the work on the caller's device.
"""

from __future__ import annotations

import math
from collections.abc import Callable
from typing import Any

import numpy as np
import torch

from corruptions import sensor
from corruptions.base import MIN_SIDE_PX, Record
from corruptions.errors import BadImage, BadParameter
from corruptions.geometry import default_intrinsics

PARITY_TOLERANCE = 2  # grey levels (of 255): max |torch - numpy| after quantisation


def to_tensor(frames: np.ndarray, device: str | torch.device = "cpu") -> torch.Tensor:
    """(T, H, W, 3) uint8 -> (T, 3, H, W) float32 in [0, 1] on ``device``."""
    return torch.from_numpy(np.ascontiguousarray(frames)).to(device).permute(0, 3, 1, 2).float().div_(255.0)


def to_uint8(frames: torch.Tensor) -> np.ndarray:
    """(T, 3, H, W) float in [0, 1] -> (T, H, W, 3) uint8, rounded to nearest (ties to even) like the reference."""
    q = torch.round(frames.detach().float().clamp(0.0, 1.0) * 255.0).to(torch.uint8)
    return q.permute(0, 2, 3, 1).cpu().numpy()


def check_frames(frames: Any) -> tuple[int, int, int]:
    """Validate float (T, 3, H, W) frames; return (T, H, W)."""
    if not isinstance(frames, torch.Tensor):
        raise BadImage(f"frames must be a torch tensor (T, 3, H, W); got {type(frames).__name__}")
    if not frames.is_floating_point():
        raise BadImage(f"torch frames must be floating point in [0, 1]; got dtype {frames.dtype}")
    if frames.ndim != 4 or frames.shape[1] != 3:
        raise BadImage(f"torch frames must have shape (T, 3, H, W); got {tuple(frames.shape)}")
    t, _, h, w = frames.shape
    if t < 1 or h < MIN_SIDE_PX or w < MIN_SIDE_PX:
        raise BadImage(f"frames need T >= 1 and H, W >= {MIN_SIDE_PX} px; got {tuple(frames.shape)}")
    return int(t), int(h), int(w)


def check_depth(depth: Any, shape: tuple[int, int, int], device: torch.device) -> torch.Tensor | None:
    """Validate (T, H, W) depth (metres, inf = sky), as float32 on the frames' device."""
    if depth is None:
        return None
    if isinstance(depth, np.ndarray):
        depth = torch.from_numpy(depth)
    if not isinstance(depth, torch.Tensor) or not depth.is_floating_point():
        raise BadImage("depth must be a floating point tensor (T, H, W) of metres")
    if tuple(depth.shape) != shape:
        raise BadImage(f"depth must have shape {shape} (T, H, W) like the frames; got {tuple(depth.shape)}")
    depth = depth.to(device=device, dtype=torch.float32)
    if not bool((depth >= 0).all()):  # NaN fails the comparison too
        raise BadImage("depth must be >= 0 metres (inf for sky); found NaN or negative values")
    return depth


def ground_plane_distance(
    height: int, width: int, intrinsics: np.ndarray | None, camera_height_m: float, max_distance_m: float,
    device: torch.device,
) -> torch.Tensor:
    """Twin of :func:`corruptions.geometry.ground_plane_distance`, (H, W) float32 metres."""
    k = default_intrinsics(height, width) if intrinsics is None else np.asarray(intrinsics, dtype=np.float64)
    fx, cx, fy, cy = (float(v) for v in (k[0, 0], k[0, 2], k[1, 1], k[1, 2]))
    x = (torch.arange(width, dtype=torch.float64, device=device) - cx) / fx
    y = (torch.arange(height, dtype=torch.float64, device=device) - cy) / fy
    below = y > 0
    z = torch.where(below, camera_height_m / torch.where(below, y, torch.ones_like(y)), torch.full_like(y, math.inf))
    dist = z[:, None] * torch.sqrt(1.0 + x[None, :] ** 2 + y[:, None] ** 2)
    return torch.clamp(dist, max=max_distance_m).to(torch.float32)


def distances(depth: torch.Tensor | None, h: int, w: int, intrinsics: Any, p: Any, device: torch.device) -> torch.Tensor:
    """(T, H, W) depth, or the (1, H, W) fallback distance along the ray, metres (inf = sky)."""
    if depth is None:
        return ground_plane_distance(h, w, intrinsics, p.fallback_camera_height_m, p.fallback_max_distance_m, device)[None]
    return depth


def transmission(distance: torch.Tensor, beta_per_m: float) -> torch.Tensor:
    """Twin of :func:`corruptions.geometry.transmission`."""
    if beta_per_m == 0.0:
        return torch.ones_like(distance)
    return torch.exp(distance * -beta_per_m)


def affine(frames: torch.Tensor, gain: torch.Tensor, offset: torch.Tensor) -> torch.Tensor:
    """``frames * gain + offset`` clamped to [0, 1]; offset in [0, 1] units; back to the frames' dtype."""
    return torch.addcmul(offset, frames.float(), gain).clamp_(0.0, 1.0).to(frames.dtype)


def resolve_device(device: str | torch.device | None) -> torch.device:
    """``device`` as a torch device (None: cpu); BadParameter for a name torch does not know or CUDA that is absent."""
    try:
        d = torch.device("cpu" if device is None else device)
    except (RuntimeError, TypeError) as exc:
        raise BadParameter(f"device must be a torch device such as 'cpu' or 'cuda'; got {device!r} ({exc})".splitlines()[0]) from None
    if d.type == "cuda" and not torch.cuda.is_available():
        raise BadParameter(f"device {str(d)!r} was asked for but torch sees no CUDA device; use device='cpu'")
    return d


def _window_extremes(x: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Min and max of (T, C, H, W) over each 3 x 3 window and the channels: (T, H - 2, W - 2) each (interior)."""
    low, high = x.amin(dim=1), x.amax(dim=1)
    low = torch.minimum(torch.minimum(low[:, :, :-2], low[:, :, 1:-1]), low[:, :, 2:])
    high = torch.maximum(torch.maximum(high[:, :, :-2], high[:, :, 1:-1]), high[:, :, 2:])
    low = torch.minimum(torch.minimum(low[:, :-2], low[:, 1:-1]), low[:, 2:])
    high = torch.maximum(torch.maximum(high[:, :-2], high[:, 1:-1]), high[:, 2:])
    return low, high


def estimate_sigma(frames: torch.Tensor) -> torch.Tensor:
    """Twin of :func:`corruptions.sensor.estimate_sigma` for a batch: (T, 3) float32 in [0, 1] units.

    The same bands, integer luma, Sobel gradient, order statistic and Immerkaer response, on grey
    levels held exactly in float32 (every value an integer below 2^13).

    Args:
        frames: (T, 3, H, W) float in [0, 1] (any float dtype).
    """
    t, _, h, w = frames.shape
    sigma = torch.zeros((t, 3), dtype=torch.float64, device=frames.device)
    rows = sensor.estimator_rows(h, w)
    if not rows or w < 3:
        return sigma.float()
    x = torch.round(frames.float() * 255.0)
    x = torch.cat([x[:, :, y0 - 1 : y1 + 1] for y0, y1 in rows], dim=2)
    centre = torch.zeros(x.shape[2] - 2, dtype=torch.bool, device=x.device)
    start = 0
    for y0, y1 in rows:
        centre[start : start + (y1 - y0)] = True
        start += y1 - y0 + 2
    low, high = _window_extremes(x)
    usable = (low > 0.0) & (high < 255.0) & centre[None, :, None]
    luma = x[:, 0] + 2.0 * x[:, 1] + x[:, 2]
    dx, dy = luma[:, :, 2:] - luma[:, :, :-2], luma[:, 2:] - luma[:, :-2]
    gradient = (dx[:, :-2] + 2.0 * dx[:, 1:-1] + dx[:, 2:]).abs() + (dy[:, :, :-2] + 2.0 * dy[:, :, 1:-1] + dy[:, :, 2:]).abs()
    along_x = x[..., :-2] - 2.0 * x[..., 1:-1] + x[..., 2:]
    response = (along_x[:, :, :-2] - 2.0 * along_x[:, :, 1:-1] + along_x[:, :, 2:]).abs()
    for i in range(t):  # the order statistic is per frame, over its usable pixels
        candidates = gradient[i][usable[i]]
        if candidates.numel() == 0:
            continue
        threshold = torch.kthvalue(candidates, sensor.flat_rank(candidates.numel()) + 1).values
        keep = usable[i] & (gradient[i] <= threshold)
        picked = response[i][:, keep].double()  # (3, n)
        sigma[i] = sensor.MEAN_ABS_TO_SIGMA * picked.sum(dim=1) / picked.shape[1]
    return (sigma / 255.0).float()


def noise_fields(record: Record, height: int, width: int, device: torch.device) -> torch.Tensor:
    """The record's unit Gaussian sensor-noise fields, (T, 3, H, W) float32 on ``device`` (drawn by numpy)."""
    fields = np.stack([sensor.standard_normal_field(fp.sensor_seed, height, width) for fp in record.frame_params])
    return torch.from_numpy(fields).to(device)


def restoring_noise(frames: torch.Tensor, record: Record, scale: torch.Tensor) -> torch.Tensor:
    """Twin of :func:`corruptions.sensor.restoring_noise`: ``sigma_c * scale * z``, (T, 3, H, W) in [0, 1] units.

    ``scale`` is ``sqrt(1 - g^2)`` (sunlight: times ``1 - a``), broadcastable to (T, 3, H, W).
    """
    _, _, h, w = frames.shape
    sigma = estimate_sigma(frames)[:, :, None, None]
    return noise_fields(record, h, w, frames.device) * (scale * sigma)


def restoring_scale(gain: torch.Tensor) -> torch.Tensor:
    return torch.sqrt(torch.clamp(1.0 - gain * gain, min=0.0))


def apply_uint8(
    frames: np.ndarray,
    record: Record,
    depth: np.ndarray | None,
    intrinsics: np.ndarray | None,
    device: str | torch.device | None,
    apply_torch: Callable[..., torch.Tensor],
) -> np.ndarray:
    """A corruption's ``apply_torch`` on uint8 frames: (T, H, W, 3) uint8 numpy in and out, the work on ``device``.

    Inputs are validated by :func:`corruptions.apply`; the result is quantised once, like the reference.
    """
    d = resolve_device(device)
    x = to_tensor(frames, d)
    depth_t = None if depth is None else torch.from_numpy(np.ascontiguousarray(depth)).to(d)
    return to_uint8(apply_torch(x, record, depth_t, intrinsics))
