"""Depth-aware lifting (Lift-Splat-Shoot's idea): pixels splat into the voxels along their rays.

Each pixel of a frame's stride-s feature map has a predicted distribution over K depth bins
(uniform in depth along the optical axis, centres d_k from ``near`` to ``far``) plus one last
"no surface within range" bin. The point at depth d_k on pixel p's ray falls in voxel n(p, k).
Every voxel n then collects, over all pixels and bins that land in it:

    mass_n = sum p_k                               the ray's surface lies in n        (occupied)
    free_n = sum P(depth > d_k)                    the ray passes n and goes on       (free space)
    feat_n = sum p_k f_p / (mass_n + eps)          what the surfaces landing in n look like

so a voxel reads the pixels whose surfaces it holds, not just the pixel at its centre's
projection (which, at grazing angles or behind a surface, often shows something else).
"""

from __future__ import annotations

import torch

SPLAT_EPS = 1e-3
"""Added to the mass before normalising the splatted features."""


def depth_bin_centres(bins: int, near: float, far: float) -> torch.Tensor:
    """(bins,) depths in metres along the optical axis, uniform from ``near`` to ``far``."""
    return torch.linspace(near, far, bins)


def pixel_rays(intrinsics: torch.Tensor, map_size: tuple[int, int], image_size: tuple[int, int]) -> torch.Tensor:
    """Camera-frame rays (B, h*w, 3) with z = 1 through the centres of a map's pixels.

    Args:
        intrinsics: (B, 3, 3) pixels of the image.
        map_size: (h, w) of the feature map covering the image.
        image_size: (W, H) of the image, pixels (centres at integers).
    """
    h, w = map_size
    width, height = image_size
    dtype, device = intrinsics.dtype, intrinsics.device
    u = (torch.arange(w, dtype=dtype, device=device) + 0.5) * (width / w) - 0.5
    v = (torch.arange(h, dtype=dtype, device=device) + 0.5) * (height / h) - 0.5
    vv, uu = torch.meshgrid(v, u, indexing="ij")
    pixels = torch.stack([uu, vv, torch.ones_like(uu)], dim=-1).reshape(-1, 3)
    return torch.einsum("bij,nj->bni", torch.linalg.inv(intrinsics), pixels)


def voxel_index(points: torch.Tensor, origin: tuple[float, float, float], voxel_size: float, shape: tuple[int, int, int]) -> torch.Tensor:
    """Flat voxel index (C order) of (..., 3) velodyne points, -1 outside the grid."""
    lo = torch.tensor(origin, dtype=points.dtype, device=points.device)
    ijk = torch.floor((points - lo) / voxel_size).long()
    dims = torch.tensor(shape, device=points.device)
    inside = ((ijk >= 0) & (ijk < dims)).all(dim=-1)
    flat = (ijk[..., 0] * shape[1] + ijk[..., 1]) * shape[2] + ijk[..., 2]
    return torch.where(inside, flat, torch.full_like(flat, -1))


def splat(
    features: torch.Tensor,
    probs: torch.Tensor,
    rays: torch.Tensor,
    cam_to_velo: torch.Tensor,
    depths: torch.Tensor,
    *,
    origin: tuple[float, float, float],
    voxel_size: float,
    shape: tuple[int, int, int],
) -> torch.Tensor:
    """Splat one frame per sample into the grid.

    Args:
        features: (B, F, P) per-pixel features (P = h * w map pixels).
        probs: (B, K + 1, P) depth distribution; the last bin is "no surface within range".
        rays: (B, P, 3) camera rays with z = 1 (:func:`pixel_rays`).
        cam_to_velo: (B, 4, 4) this frame's camera -> the current velodyne frame.
        depths: (K,) bin centres, metres.

    Returns:
        (B, 2 + F, N) sums [mass, free, sum p_k f_p] per voxel (add frames, then :func:`normalise`).
    """
    b, f, p = features.shape
    k = depths.shape[0]
    n = shape[0] * shape[1] * shape[2]
    with torch.no_grad():
        cam_points = rays[:, :, None, :] * depths.to(rays.dtype)[None, None, :, None]  # (B, P, K, 3)
        velo = torch.einsum("bij,bpkj->bpki", cam_to_velo[:, :3, :3], cam_points) + cam_to_velo[:, None, None, :3, 3]
        index = voxel_index(velo, origin, voxel_size, shape)  # (B, P, K)
        inside = index >= 0
        flat = (index + torch.arange(b, device=index.device)[:, None, None] * n)[inside]  # (M,)
    surface = probs[:, :k].transpose(1, 2)  # (B, P, K)
    beyond = probs.flip(1).cumsum(1).flip(1)[:, 1:].transpose(1, 2)  # P(depth bin > k), incl. "none in range"
    weighted = surface[..., None] * features.transpose(1, 2)[:, :, None, :]  # (B, P, K, F)
    values = torch.cat([surface[..., None], beyond[..., None], weighted], dim=-1)[inside]  # (M, 2 + F)
    out = values.new_zeros(b * n, 2 + f).index_add(0, flat, values)
    return out.reshape(b, n, 2 + f).transpose(1, 2)


def normalise(sums: torch.Tensor) -> torch.Tensor:
    """(B, 2 + F, N) splat sums -> [log(1 + mass), log(1 + free), feat / (mass + eps)]."""
    mass, free, feat = sums[:, :1], sums[:, 1:2], sums[:, 2:]
    return torch.cat([torch.log1p(mass), torch.log1p(free), feat / (mass + SPLAT_EPS)], dim=1)
