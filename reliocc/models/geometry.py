"""Geometry of the scene from per-frame depth maps (stereo), as per-voxel evidence: no learned parameters.

For every voxel centre p (current velodyne frame) and every frame t of the window:

- ``r_t`` its distance from camera t along the ray through its projection (u, v), and ``d_t`` the
  depth map's distance along that ray (nearest pixel; ``inf`` = no depth there);
- the signed distance ``s_t = (r_t - d_t) / voxel`` (negative: in front of the observed surface,
  i.e. seen to be free; near 0: on it; positive: hidden behind it), clamped to +-``SIGNED_CLAMP``.

Pooled over the frames that observe the voxel (it projects into the image and the pixel has a
depth): the fraction of frames observing it, the mean clamped s, the smallest |s|, and the
fractions of observing frames that see it free (s < -1), on the surface (|s| <= 1) or hidden
(s > 1); the current frame's s and surface flag apart (the labels are the current frame's, moving
objects included). Beside these, the depth pixels of every frame back-projected into the current
frame and counted per voxel: log(1 + points), log(1 + points of the current frame), and the
fraction of frames with a point in the voxel (stereo's false surfaces rarely agree across frames).

``surface_weights`` (exp(-s_t^2 / 2) on observing frames) gate the image features sampled per
frame, so a voxel takes its appearance from the frames in which it is the visible surface, not
from whatever occludes it.

Shapes: depth (B, T, H, W) metres along the ray, inf where unknown; intrinsics (B, 3, 3) pixels of
those maps; velo_to_cam (B, T, 4, 4); centres (N, 3). Outputs are (B, C, N).
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from reliocc.data.grid import VoxelGrid

SIGNED_CLAMP = 4.0
"""Signed distances are clamped to +-this many voxels: farther than that, only the sign matters."""
RAY_CHANNELS = 8
DENSITY_CHANNELS = 3
GEOMETRY_CHANNELS = RAY_CHANNELS + DENSITY_CHANNELS


def sample_depth(depth: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
    """Depth at projected points, nearest pixel: depth (M, H, W), grid (M, N, 2) from
    ``lifting.project_points`` (outside points get inf) -> (M, N)."""
    m, n = grid.shape[:2]
    finite = torch.isfinite(depth)
    safe = torch.where(finite, depth, torch.zeros_like(depth))[:, None]
    values = F.grid_sample(safe, grid.reshape(m, 1, n, 2), mode="nearest", padding_mode="zeros", align_corners=False)
    known = F.grid_sample(finite[:, None].to(depth.dtype), grid.reshape(m, 1, n, 2), mode="nearest",
                          padding_mode="zeros", align_corners=False)
    values, known = values.reshape(m, n), known.reshape(m, n)
    return torch.where(known > 0.5, values, torch.full_like(values, float("inf")))


def signed_distances(
    centres: torch.Tensor, velo_to_cam: torch.Tensor, grid: torch.Tensor, visible: torch.Tensor, depth: torch.Tensor,
    voxel_size: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """(s (B, T, N) clamped voxels, observed (B, T, N) bool) from ``project_points``' grid/visible."""
    b, t, h, w = depth.shape
    cam = torch.einsum("btij,nj->btni", velo_to_cam[..., :3, :3], centres) + velo_to_cam[..., None, :3, 3]
    ray = cam.norm(dim=-1)  # (B, T, N) distance along the ray
    surface = sample_depth(depth.reshape(b * t, h, w), grid.reshape(b * t, -1, 2)).reshape(b, t, -1)
    observed = visible & torch.isfinite(surface)
    s = torch.where(observed, (ray - surface) / voxel_size, torch.zeros_like(ray))
    return s.clamp(-SIGNED_CLAMP, SIGNED_CLAMP), observed


def ray_evidence(s: torch.Tensor, observed: torch.Tensor) -> torch.Tensor:
    """Per-voxel ray channels (B, RAY_CHANNELS, N) from per-frame s and observed (B, T, N)."""
    frames = s.shape[1]
    obs = observed.to(s.dtype)
    count = obs.sum(dim=1)
    norm = count.clamp(min=1.0)
    mean = (s * obs).sum(dim=1) / norm
    nearest = torch.where(observed, s.abs(), torch.full_like(s, SIGNED_CLAMP)).amin(dim=1)
    free = ((s < -1.0).to(s.dtype) * obs).sum(dim=1) / norm
    on = ((s.abs() <= 1.0).to(s.dtype) * obs).sum(dim=1) / norm
    hidden = ((s > 1.0).to(s.dtype) * obs).sum(dim=1) / norm
    current, current_obs = s[:, -1], obs[:, -1]
    current_on = (current.abs() <= 1.0).to(s.dtype) * current_obs
    channels = [count / frames, mean / SIGNED_CLAMP, nearest / SIGNED_CLAMP, free, on, hidden,
                current * current_obs / SIGNED_CLAMP, current_on]
    return torch.stack(channels, dim=1)


def surface_weights(s: torch.Tensor, observed: torch.Tensor) -> torch.Tensor:
    """exp(-s^2 / 2) where a frame observes the voxel, 0 elsewhere: (B, T, N)."""
    return torch.exp(-0.5 * s.square()) * observed.to(s.dtype)


def point_density(depth: torch.Tensor, intrinsics: torch.Tensor, velo_to_cam: torch.Tensor, grid: VoxelGrid) -> torch.Tensor:
    """Depth pixels of every frame back-projected into the current velodyne frame, per voxel:
    (B, DENSITY_CHANNELS, N) = [log1p(points), log1p(points of the current frame), fraction of frames
    with a point in the voxel]."""
    b, t, h, w = depth.shape
    n = grid.num_voxels
    device, dtype = depth.device, depth.dtype
    v, u = torch.meshgrid(torch.arange(h, device=device, dtype=dtype), torch.arange(w, device=device, dtype=dtype),
                          indexing="ij")
    pixels = torch.stack([u, v, torch.ones_like(u)], dim=-1).reshape(-1, 3)  # (HW, 3)
    rays = pixels @ torch.linalg.inv(intrinsics).transpose(1, 2)  # (B, HW, 3) camera rays with z = 1
    directions = rays / rays.norm(dim=-1, keepdim=True)
    flat = depth.reshape(b, t, -1)
    valid = torch.isfinite(flat)
    points_cam = directions[:, None] * torch.where(valid, flat, torch.zeros_like(flat))[..., None]  # (B, T, HW, 3)
    cam_to_velo = torch.linalg.inv(velo_to_cam)
    points = torch.einsum("btij,btpj->btpi", cam_to_velo[..., :3, :3], points_cam) + cam_to_velo[..., None, :3, 3]
    origin = torch.tensor(grid.origin, device=device, dtype=dtype)
    index = torch.floor((points - origin) / grid.voxel_size).long()
    shape = torch.tensor(grid.shape, device=device)
    inside = valid & ((index >= 0) & (index < shape)).all(dim=-1)
    flat_index = (index[..., 0] * grid.shape[1] + index[..., 1]) * grid.shape[2] + index[..., 2]
    flat_index = torch.where(inside, flat_index, torch.zeros_like(flat_index))
    counts = torch.zeros(b, t, n, device=device, dtype=dtype)
    counts.scatter_add_(2, flat_index, inside.to(dtype))
    total = counts.sum(dim=1)
    return torch.stack([torch.log1p(total), torch.log1p(counts[:, -1]), (counts > 0).to(dtype).mean(dim=1)], dim=1)
