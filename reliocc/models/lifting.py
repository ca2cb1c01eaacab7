"""2D -> 3D lifting (MonoScene's FLoSP idea): sample image features at each voxel's projection.

Every voxel centre (current frame's velodyne coordinates, metres) is projected into every frame
t with ``K @ (velo_to_cam[t] @ p)[:3]``; the feature map of frame t is sampled bilinearly there.
A voxel sees frame t when its centre lies more than ``min_depth`` metres in front of camera t and
projects inside the image. Samples are pooled over the frames that see the voxel.

Pixel convention: K maps to OpenCV pixel coordinates (pixel (0, 0) centred at u = v = 0), so the
image spans u in [-0.5, W - 0.5]; ``grid_sample(align_corners=False)`` then reads any stride's
feature map covering the same image at the right place.

Feature maps are expected to be non-negative (the encoder ends with a ReLU): points a frame does
not see are sent outside the map, where zero padding returns exactly 0, so the max over frames
needs no mask and the mean divides the sum by the number of frames that see the voxel.
"""

from __future__ import annotations

import torch
import torch.nn.functional as F

SURFACE_WEIGHT_FLOOR = 1e-3
"""A voxel whose frames' surface weights sum to less than this gets a surface-weighted mean near 0."""
OUTSIDE = 3.0
"""Normalised coordinate of points a frame does not see: all four bilinear taps fall in the padding."""


def project_points(
    points: torch.Tensor,
    intrinsics: torch.Tensor,
    velo_to_cam: torch.Tensor,
    image_size: tuple[int, int],
    min_depth: float,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Project velodyne points into every frame.

    Args:
        points: (N, 3) metres, current frame's velodyne coordinates.
        intrinsics: (B, 3, 3) pixels of the (resized) image.
        velo_to_cam: (B, T, 4, 4) current velodyne -> camera of frame t.
        image_size: (W, H) pixels.
        min_depth: metres; points closer to (or behind) the camera are not visible.

    Returns:
        grid (B, T, N, 2) normalised coordinates for ``grid_sample`` (x then y, in [-1, 1] inside the
        image, ``OUTSIDE`` where not visible), visible (B, T, N) bool, and depth (B, T, N) metres
        along each camera's optical axis.
    """
    width, height = image_size
    cam = torch.einsum("btij,nj->btni", velo_to_cam[..., :3, :3], points) + velo_to_cam[..., None, :3, 3]
    pix = torch.einsum("bij,btnj->btni", intrinsics, cam)
    depth = cam[..., 2]
    in_front = depth > min_depth
    safe = torch.where(in_front, depth, torch.ones_like(depth))
    gx = (pix[..., 0] / safe + 0.5) / width * 2.0 - 1.0
    gy = (pix[..., 1] / safe + 0.5) / height * 2.0 - 1.0
    visible = in_front & (gx.abs() <= 1.0) & (gy.abs() <= 1.0)
    grid = torch.stack([gx, gy], dim=-1)
    grid = torch.where(visible[..., None], grid, torch.full_like(grid, OUTSIDE))
    return grid, visible, depth


def sample_features(features: torch.Tensor, grid: torch.Tensor) -> torch.Tensor:
    """Bilinear samples of each map at the projected points (zero outside the image).

    Args:
        features: (M, F, h, w) feature maps (M = B * T frames, or B for one frame per sample).
        grid: (M, N, 2) from :func:`project_points` (flattened the same way).

    Returns:
        (M, F, N).
    """
    m, c = features.shape[:2]
    n = grid.shape[1]
    sampled = F.grid_sample(features, grid.reshape(m, 1, n, 2), mode="bilinear", padding_mode="zeros", align_corners=False)
    return sampled.reshape(m, c, n)


def pool_frames(samples: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Sum, max and sum of squares over frames of (B, T, F, N) samples -> three (B, F, N) tensors."""
    return samples.sum(dim=1), samples.amax(dim=1), samples.square().sum(dim=1)


def combine_pooled(
    total: torch.Tensor, peak: torch.Tensor, squares: torch.Tensor, count: torch.Tensor, frames: int, mode: str
) -> torch.Tensor:
    """Fused voxel features from pooled samples.

    Args:
        total, peak, squares: (B, F, N) sum, max and sum of squares over frames of non-negative
            samples (0 where unseen); for ``surface``, ``total`` is the sum of the samples weighted
            by the frames' surface weights and ``squares`` (B, 1, N) the sum of those weights.
        count: (B, N) number of frames that see each voxel.
        frames: T.
        mode: ``mean`` -> [mean, seen]; ``mean_max`` -> [mean, max, seen]; ``mean_max_var`` ->
            [mean, max, var, seen], with ``var`` the variance over the frames that see the voxel
            (low where the views agree: the multi-view consistency cue of stereo cost volumes);
            ``surface`` -> [surface-weighted mean, max, seen]; ``seen`` = count / T.

    Returns:
        (B, F + 1, N), (B, 2F + 1, N) or (B, 3F + 1, N); a voxel no frame sees gets zeros.
    """
    count = count.to(total.dtype)[:, None]
    norm = count.clamp(min=1.0)
    seen = count / frames
    if mode == "surface":
        return torch.cat([total / squares.clamp(min=SURFACE_WEIGHT_FLOOR), peak, seen], dim=1)
    mean = total / norm
    if mode == "mean":
        return torch.cat([mean, seen], dim=1)
    if mode == "mean_max":
        return torch.cat([mean, peak, seen], dim=1)
    if mode == "mean_max_var":
        var = (squares / norm - mean.square()).clamp(min=0.0)
        return torch.cat([mean, peak, var, seen], dim=1)
    raise ValueError(f"unknown fusion {mode!r}")


def pool_weighted(samples: torch.Tensor, weights: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Weighted sum, max and sum of weights over frames: samples (B, T, F, N), weights (B, T, N) ->
    (B, F, N), (B, F, N), (B, 1, N) (``combine_pooled``'s ``surface`` inputs)."""
    w = weights[:, :, None]
    return (samples * w).sum(dim=1), samples.amax(dim=1), w.sum(dim=1)


def fuse_frames(samples: torch.Tensor, visible: torch.Tensor, mode: str) -> torch.Tensor:
    """Pool (B, T, F, N) samples (non-negative, exactly 0 where not visible) over the frames that
    see each voxel; ``visible`` (B, T, N). See :func:`combine_pooled` for the channels."""
    total, peak, squares = pool_frames(samples)
    return combine_pooled(total, peak, squares, visible.sum(dim=1), samples.shape[1], mode)


def fused_channels(image_features: int, mode: str) -> int:
    """Channels :func:`fuse_frames` returns for ``image_features`` input channels."""
    return {"mean": 1, "mean_max": 2, "mean_max_var": 3, "surface": 2}[mode] * image_features + 1


def positional_encoding(centres: torch.Tensor, origin: tuple[float, float, float], extent: tuple[float, float, float]) -> torch.Tensor:
    """Per-voxel position features (4, N): x, y, z scaled to [-1, 1] over the grid, and range / diagonal."""
    lo = torch.tensor(origin, dtype=centres.dtype)
    size = torch.tensor(extent, dtype=centres.dtype)
    scaled = (centres - lo) / size * 2.0 - 1.0
    rng = centres.norm(dim=1, keepdim=True) / size.norm()
    return torch.cat([scaled, rng], dim=1).T.contiguous()
