"""Stereo geometry evidence per voxel: a wall at a known distance is free in front, surface on it, hidden behind."""

from __future__ import annotations

import torch

from reliocc.data.grid import VoxelGrid
from reliocc.models.geometry import point_density, ray_evidence, signed_distances, surface_weights
from reliocc.models.lifting import project_points
from tests.reliocc.fake_camera_batch import IMAGE_H, IMAGE_W, kitti_intrinsics, velo_to_cam_window

GRID = VoxelGrid(shape=(128, 128, 16), voxel_size=0.4).downsampled(8)  # 3.2 m voxels
WALL_X = 20.8  # the centre of voxel column x = 6, which spans [19.2, 22.4] m


def wall_depth(frames: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """Depth along the rays of every frame to the plane x = WALL_X (current velodyne frame)."""
    K = kitti_intrinsics()
    velo_to_cam = velo_to_cam_window(frames, step_m=1.0)
    v, u = torch.meshgrid(torch.arange(IMAGE_H, dtype=torch.float32), torch.arange(IMAGE_W, dtype=torch.float32),
                          indexing="ij")
    rays = torch.stack([u, v, torch.ones_like(u)], -1) @ torch.linalg.inv(K).T  # camera rays, z = 1
    depths = []
    for t in range(frames):
        rotation, shift = velo_to_cam[t, :3, :3], velo_to_cam[t, :3, 3]
        centre = -rotation.T @ shift  # camera t's centre in the current velodyne frame
        direction = rays @ rotation  # = rotation.T @ ray
        length = (WALL_X - centre[0]) / direction[..., 0]
        depths.append(length * rays.norm(dim=-1))
    return torch.stack(depths)[None], K[None], velo_to_cam[None]


def test_a_wall_is_free_in_front_surface_on_it_hidden_behind() -> None:
    depth, K, velo_to_cam = wall_depth(frames=3)
    centres = torch.from_numpy(GRID.centres().reshape(-1, 3))
    grid, visible, _ = project_points(centres, K, velo_to_cam, (IMAGE_W, IMAGE_H), 0.5)
    s, observed = signed_distances(centres, velo_to_cam, grid, visible, depth, GRID.voxel_size)
    evidence = ray_evidence(s, observed)[0].reshape(8, *GRID.shape)  # [seen, mean, nearest, free, on, hidden, s_now, on_now]
    y, z = 8, 0  # the column straight ahead, just below the camera
    assert bool(visible[0, -1].reshape(GRID.shape)[3:12, y, z].all())
    assert evidence[0, 3, y, z] == 1.0 and evidence[3, 3, y, z] == 1.0  # 9.6 m: seen by every frame, free
    assert evidence[4, 6, y, z] == 1.0 and abs(float(evidence[6, 6, y, z])) < 0.3 / 4  # on the wall
    assert evidence[5, 9, y, z] == 1.0 and abs(float(evidence[6, 9, y, z]) - 3 / 4) < 0.1  # 30.4 m: 3 voxels behind
    assert evidence[6, 11, y, z] == 1.0  # 36.8 m: 5 voxels behind, clamped at +4
    weights = surface_weights(s, observed)[0, -1].reshape(GRID.shape)
    assert weights[6, y, z] > 0.9 and weights[3, y, z] < 0.02 and weights[9, y, z] < 0.02  # 3+ voxels off the surface


def test_unknown_depth_is_never_evidence() -> None:
    depth, K, velo_to_cam = wall_depth(frames=2)
    depth[:] = float("inf")  # the matcher found nothing
    centres = torch.from_numpy(GRID.centres().reshape(-1, 3))
    grid, visible, _ = project_points(centres, K, velo_to_cam, (IMAGE_W, IMAGE_H), 0.5)
    s, observed = signed_distances(centres, velo_to_cam, grid, visible, depth, GRID.voxel_size)
    evidence = ray_evidence(s, observed)
    assert not bool(observed.any())
    assert bool((evidence[:, 2] == 1).all())  # no surface known anywhere: as far as the clamp
    assert bool((evidence[:, [0, 1, 3, 4, 5, 6, 7]] == 0).all())
    assert bool((point_density(depth, K, velo_to_cam, GRID) == 0).all())


def test_points_of_every_frame_land_in_the_wall_voxels() -> None:
    depth, K, velo_to_cam = wall_depth(frames=3)
    density = point_density(depth, K, velo_to_cam, GRID)[0].reshape(3, *GRID.shape)
    columns = (density[0] > 0).nonzero()[:, 0]
    assert set(columns.tolist()) <= {6, 7}  # the wall plane at 20.8 m (within rounding of a voxel face)
    assert density[2, 6].max() == 1.0  # every frame hits the wall in the same voxels
    assert torch.isclose(density[1], torch.zeros_like(density[1])).sum() < density[1].numel()  # the current frame's own points
    total = torch.expm1(density[0]).sum()
    assert abs(float(total) - 3 * IMAGE_H * IMAGE_W * float((depth[0, 0] < 60).float().mean())) < 0.5 * 3 * IMAGE_H * IMAGE_W
