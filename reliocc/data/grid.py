"""The voxel grid of a scan: shape, voxel size, origin, voxel centres, downsampled grids.

SemanticKITTI's grid is 256 x 256 x 32 voxels of 0.2 m in the velodyne frame of the current
frame: x in [0, 51.2] m forward, y in [-25.6, 25.6] m left, z in [-2, 4.4] m up; files are flat
C order over (x, y, z), z fastest.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reliocc.errors import ConfigError

SEMANTICKITTI_SHAPE = (256, 256, 32)
SEMANTICKITTI_VOXEL_M = 0.2
SEMANTICKITTI_ORIGIN_M = (0.0, -25.6, -2.0)


@dataclass(frozen=True, slots=True, kw_only=True)
class VoxelGrid:
    """A regular grid: ``shape`` voxels (X, Y, Z) of ``voxel_size`` metres from ``origin`` (metres, velodyne frame)."""

    shape: tuple[int, int, int] = SEMANTICKITTI_SHAPE
    voxel_size: float = SEMANTICKITTI_VOXEL_M
    origin: tuple[float, float, float] = SEMANTICKITTI_ORIGIN_M

    @property
    def num_voxels(self) -> int:
        return int(np.prod(self.shape))

    @property
    def extent(self) -> tuple[float, float, float]:
        """Size of the grid in metres along x, y, z."""
        return tuple(float(n * self.voxel_size) for n in self.shape)  # type: ignore[return-value]

    def downsampled(self, factor: int) -> VoxelGrid:
        """The 1:factor grid of the same extent (factor 1, 2, 4 or 8; each dim must divide)."""
        if factor < 1 or any(n % factor for n in self.shape):
            raise ConfigError(f"grid downsample factor {factor} does not divide grid shape {self.shape}")
        return VoxelGrid(
            shape=tuple(n // factor for n in self.shape),  # type: ignore[arg-type]
            voxel_size=self.voxel_size * factor,
            origin=self.origin,
        )

    def centres(self) -> np.ndarray:
        """Voxel centres in metres, shape (X, Y, Z, 3) float32, velodyne frame."""
        axes = [
            self.origin[d] + (np.arange(self.shape[d], dtype=np.float64) + 0.5) * self.voxel_size
            for d in range(3)
        ]
        grid = np.stack(np.meshgrid(*axes, indexing="ij"), axis=-1)
        return grid.astype(np.float32)

    def centre_range(self) -> np.ndarray:
        """Euclidean distance of each voxel centre from the velodyne origin, (X, Y, Z) float32 metres."""
        return np.linalg.norm(self.centres(), axis=-1).astype(np.float32)
