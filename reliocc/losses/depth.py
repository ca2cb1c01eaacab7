"""Depth supervision of the encoder's per-pixel depth distribution (training only).

The dataset's depth maps hold metres along each pixel's ray (inf = sky). The network's depth bins
are along the optical axis, uniform from ``near`` to ``far`` (``reliocc.models.splat``), plus a
last bin for "no surface within range":

    z = d / ||K^-1 (u, v, 1)||            (ray length -> depth along the axis)
    target = round((z - near) / (far - near) * (K - 1)) clamped to 0..K-1, or K when z > far (sky)

computed at the depth map's stride: each map pixel takes the nearest surface (the minimum depth)
of the image pixels it covers. L_depth = mean over map pixels of the cross entropy.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

from reliocc.errors import ConfigError


def axis_depth(ray_depth: torch.Tensor, intrinsics: torch.Tensor) -> torch.Tensor:
    """(B, H, W) metres along the ray -> metres along the optical axis (inf stays inf)."""
    b, h, w = ray_depth.shape
    v, u = torch.meshgrid(
        torch.arange(h, dtype=ray_depth.dtype, device=ray_depth.device),
        torch.arange(w, dtype=ray_depth.dtype, device=ray_depth.device),
        indexing="ij",
    )
    pixels = torch.stack([u, v, torch.ones_like(u)], dim=-1).reshape(-1, 3)
    rays = torch.einsum("bij,nj->bni", torch.linalg.inv(intrinsics.to(ray_depth.dtype)), pixels)  # z = 1
    return ray_depth / rays.norm(dim=-1).reshape(b, h, w)


def depth_bin_targets(
    ray_depth: torch.Tensor, intrinsics: torch.Tensor, map_size: tuple[int, int], bins: int, near: float, far: float
) -> torch.Tensor:
    """Target bin (B, h, w) int64 in 0..bins of each depth-map pixel (see the module docstring)."""
    z = axis_depth(ray_depth, intrinsics).nan_to_num(nan=float("inf"))
    nearest = -F.adaptive_max_pool2d(-z[:, None], map_size)[:, 0]  # min over the covered image pixels
    step = (far - near) / (bins - 1)
    index = ((nearest.clamp(min=near, max=far + step) - near) / step).round().long().clamp(0, bins - 1)
    return torch.where(nearest > far + 0.5 * step, torch.full_like(index, bins), index)


def depth_loss(logits: torch.Tensor, targets: torch.Tensor) -> torch.Tensor:
    """Cross entropy of (B, K + 1, h, w) depth logits against (B, h, w) bins."""
    if logits.shape[0] != targets.shape[0] or logits.shape[2:] != targets.shape[1:]:
        raise ConfigError(f"depth targets {tuple(targets.shape)} do not match the depth map {tuple(logits.shape)}")
    return F.cross_entropy(logits, targets)
