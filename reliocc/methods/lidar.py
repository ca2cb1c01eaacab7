"""The LiDAR reference: the scan's voxelised occupancy through a bird's-eye-view network, trained with L_occ.

Not a camera method: it is the paper's Table 1 counterpart (LMSCNet-style semantic scene completion
from the velodyne scan), trained by the same objective and engine as the camera baseline and
evaluated on clean val only (camera corruptions do not reach it). Its network is
``reliocc.models.lidar.LidarOccupancyNet``, whose sizes are these settings (no
``models.architecture``: the camera network's settings never retrain it).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

from reliocc.errors import ConfigError
from reliocc.methods.base import Method, non_negative, positive


@dataclass(frozen=True, kw_only=True)
class LidarMethod(Method):
    """L_occ only, on the LiDAR network: per-voxel embedding of the scan occupancy -> BEV net -> v -> head.

    Attributes:
        voxel_channels: per-voxel channels u of the scan embedding (times Z = the BEV input channels).
        bev_channels: channels of the 2D bird's-eye-view network (full, 1/2, 1/4 resolution).
        bev_blocks: residual 3x3 blocks at 1/2 resolution.
        column_channels: per-height channels the BEV network returns (times Z).
        feature_dim: learned channels of v (plus C location-prior channels with ``location_prior``).
        norm_groups: GroupNorm groups.
        location_prior: v also holds the train split's per-voxel class log-frequencies; the net starts as the prior.
    """

    sensor: ClassVar[str] = "lidar"
    method: Literal["lidar"]
    voxel_channels: int
    bev_channels: int
    bev_blocks: int
    column_channels: int
    feature_dim: int
    norm_groups: int
    location_prior: bool

    def __post_init__(self) -> None:
        positive("lidar", voxel_channels=self.voxel_channels, bev_channels=self.bev_channels,
                 column_channels=self.column_channels, feature_dim=self.feature_dim, norm_groups=self.norm_groups)
        non_negative("lidar", bev_blocks=self.bev_blocks)
        if self.bev_channels % self.norm_groups:
            raise ConfigError(f"lidar.bev_channels ({self.bev_channels}) must be a multiple of norm_groups ({self.norm_groups})")
