"""Small camera batches with KITTI-like geometry, built in the tests (no dataset needed).

Shared by tests/reliocc/test_models*.py, test_losses*.py and test_engine*.py.
"""

from __future__ import annotations

from dataclasses import dataclass, replace

import torch

from reliocc.classes import IGNORE
from reliocc.data.grid import VoxelGrid

GRID = VoxelGrid(shape=(128, 128, 16), voxel_size=0.4).downsampled(8)  # (16, 16, 2) voxels of 3.2 m
IMAGE_W, IMAGE_H = 80, 24
SMALL_ARCH = {
    "encoder_channels": [8, 8, 16],
    "image_features": 8,
    "fusion": "surface",
    "min_depth_m": 0.5,
    "voxel_channels": 4,
    "bev_channels": 8,
    "bev_blocks": 1,
    "column_channels": 4,
    "feature_dim": 8,
    "norm_groups": 4,
    "location_prior": True,
    "history_grad": False,
    "geometry": True,
}
METHODS = {
    "baseline": {"method": "baseline"},
    "reliocc": {"method": "reliocc", "alpha": 4.0, "beta": 6.0, "sigma_hidden": 8},
    "reliocc_abs": {"method": "reliocc", "alpha": 4.0, "beta": 0.0, "sigma_hidden": 8},
    "reliocc_rel": {"method": "reliocc", "alpha": 0.0, "beta": 6.0, "sigma_hidden": 8},
    "hau": {"method": "hau", "weight": 1.0, "samples": 10},
    "dul": {"method": "dul", "weight": 1.0, "kl_weight": 0.01},
    "mcd": {"method": "mcd", "dropout": 0.2, "test_samples": 40},
}
"""Every online model with the paper's settings (params.yaml's values, smaller sigma heads)."""


def small_model(name: str, *, seed: int = 0, arch: dict | None = None, method: dict | None = None,
                grid: VoxelGrid = GRID) -> torch.nn.Module:
    """``build_model`` with ``SMALL_ARCH`` and ``METHODS[name]`` unless given (trivial names take neither)."""
    from reliocc.methods.references import is_reference
    from reliocc.models.factory import build_model

    if is_reference(name):
        return build_model(name, grid)
    return build_model(name, grid, architecture=arch or SMALL_ARCH, method=method or METHODS[name], seed=seed)


# KITTI velodyne -> camera (REFERENCES.md section 1), rows of Tr plus [0, 0, 0, 1].
TR = torch.tensor(
    [
        [-0.001858, -0.999966, -0.008040, -0.004784],
        [-0.006481, 0.008052, -0.999947, -0.073374],
        [0.999977, -0.001806, -0.006496, -0.333997],
        [0.0, 0.0, 0.0, 1.0],
    ]
)


def kitti_intrinsics(width: int = IMAGE_W, height: int = IMAGE_H) -> torch.Tensor:
    """KITTI's P2 intrinsics (1241 x 376) scaled to width x height, pixel centres at integers."""
    sx, sy = width / 1241.0, height / 376.0
    return torch.tensor(
        [[707.09 * sx, 0.0, (601.89 + 0.5) * sx - 0.5], [0.0, 707.09 * sy, (183.11 + 0.5) * sy - 0.5], [0.0, 0.0, 1.0]]
    )


def velo_to_cam_window(frames: int, step_m: float = 1.0) -> torch.Tensor:
    """(T, 4, 4): the car drove ``step_m`` metres forward per frame; frame T-1 is the current one."""
    out = []
    for t in range(frames):
        back = (frames - 1 - t) * step_m  # current velodyne point seen from a camera `back` m behind
        shift = torch.eye(4)
        shift[0, 3] = back
        out.append(TR @ shift)
    return torch.stack(out)


@dataclass(frozen=True)
class FakeBatch:
    images: torch.Tensor
    intrinsics: torch.Tensor
    velo_to_cam: torch.Tensor
    labels: torch.Tensor
    sequence: list[str]
    frame: torch.Tensor
    stereo: torch.Tensor

    def to(self, device: torch.device | str) -> "FakeBatch":
        return replace(
            self,
            images=self.images.to(device),
            intrinsics=self.intrinsics.to(device),
            velo_to_cam=self.velo_to_cam.to(device),
            labels=self.labels.to(device),
            stereo=self.stereo.to(device),
        )


def make_batch(batch: int = 2, frames: int = 3, *, seed: int = 0, grid: VoxelGrid = GRID, ignore_fraction: float = 0.2) -> FakeBatch:
    """Random images, labels (some 255) and stereo depth (3..50 m, a fifth unknown) with KITTI geometry."""
    g = torch.Generator().manual_seed(seed)
    labels = torch.randint(0, 20, (batch, *grid.shape), generator=g)
    labels[torch.rand(labels.shape, generator=g) < ignore_fraction] = IGNORE
    stereo = 3.0 + 47.0 * torch.rand(batch, frames, IMAGE_H, IMAGE_W, generator=g)
    stereo[torch.rand(stereo.shape, generator=g) < 0.2] = float("inf")
    return FakeBatch(
        images=torch.rand(batch, frames, 3, IMAGE_H, IMAGE_W, generator=g),
        intrinsics=kitti_intrinsics().expand(batch, 3, 3).clone(),
        velo_to_cam=velo_to_cam_window(frames).expand(batch, frames, 4, 4).clone(),
        labels=labels,
        sequence=[f"{seed:02d}"] * batch,
        frame=torch.arange(batch) + 5 * seed,
        stereo=stereo,
    )


class FakeDataset(torch.utils.data.Dataset):
    """``size`` single-sample FakeBatches; ``collate`` stacks them like ``collate_samples``."""

    def __init__(self, size: int, frames: int = 3, grid: VoxelGrid = GRID) -> None:
        self.items = [make_batch(1, frames, seed=i, grid=grid) for i in range(size)]

    def __len__(self) -> int:
        return len(self.items)

    def __getitem__(self, index: int) -> FakeBatch:
        return self.items[index]


def collate(items: list[FakeBatch]) -> FakeBatch:
    return FakeBatch(
        images=torch.cat([i.images for i in items]),
        intrinsics=torch.cat([i.intrinsics for i in items]),
        velo_to_cam=torch.cat([i.velo_to_cam for i in items]),
        labels=torch.cat([i.labels for i in items]),
        sequence=[s for i in items for s in i.sequence],
        frame=torch.cat([i.frame for i in items]),
        stereo=torch.cat([i.stereo for i in items]),
    )
