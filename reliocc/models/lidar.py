"""The LiDAR occupancy network: the scan's voxelised occupancy -> per-voxel embedding -> BEV with height -> z = W v + b.

    scan (B, X, Y, Z) in [0, 1]: fraction of the stored voxels of each model voxel the scan hits
      --[occupied (> 0), fraction, position]--per-voxel MLP--> u (B, Cv, N)
      --stack heights--> (B, Cv*Z, X, Y) --BevNet (the camera network's 2D trunk)--> (B, Cc*Z, X, Y)
      --split heights--> c (B, Cc, N) --v = [ReLU(W_f [u; c] + b_f) ; location log-prior]--> v --head--> z (B, C, N)

LMSCNet's idea (Roldao et al. 2020: a 2D UNet over the bird's-eye view with the heights as channels)
on our grid: the same BEV network, fusion and completion head as the camera ``OccupancyNet``, with
the image lifting replaced by the scan. SemanticKITTI's ``voxels/FFFFFF.bin`` is the input, on the
stored grid; the dataset (``reliocc.data.dataset``, ``with_scan``) downsamples it to the model grid as
the fraction of occupied voxels of each block (any-occupied = fraction > 0, LMSCNet's rule when it
coarsens its input; the fraction keeps what the finer grid saw). No dropout, no sigma head: its
reliability is the plain softmax's, as the camera baseline's.
"""

from __future__ import annotations

import math
from typing import Protocol

import torch
import torch.nn.functional as F
from torch import nn

from reliocc.data.grid import VoxelGrid
from reliocc.errors import ConfigError
from reliocc.methods.lidar import LidarMethod
from reliocc.models.bev import BevNet
from reliocc.models.initialisation import init_parameters
from reliocc.models.lifting import positional_encoding
from reliocc.models.occnet import HEAD_INIT_SCALE, POSITION_CHANNELS, channel_matmul, pointwise
from reliocc.models.outputs import OccOutput

SCAN_CHANNELS = 2
"""Per-voxel scan inputs: occupied (fraction > 0) and the occupied fraction of the block."""


class ScanInputs(Protocol):
    """What the LiDAR network reads from a ``reliocc.data.dataset.Batch`` (built ``with_scan``)."""

    scan: torch.Tensor | None  # (B, X, Y, Z) float32 in [0, 1]


class LidarOccupancyNet(nn.Module):
    """Semantic occupancy from the LiDAR scan (see the module docstring); ``head`` maps (M, D) v to (M, C) logits.

    Attributes:
        head: the completion head ``nn.Linear(D, C)``.
        uncertainty: None (no sigma head); ``dropout`` 0 (no MC dropout).
    """

    uncertainty = None
    dropout = 0.0

    def __init__(self, name: str, method: LidarMethod, grid: VoxelGrid, num_classes: int) -> None:
        super().__init__()
        if num_classes < 2:
            raise ConfigError(f"num_classes must be >= 2, got {num_classes}")
        self.name = name
        self.method = method
        self.grid = grid
        self.num_classes = num_classes
        m = method
        z = grid.shape[2]
        centres = torch.from_numpy(grid.centres().reshape(-1, 3))
        self.register_buffer("position", positional_encoding(centres, grid.origin, grid.extent), persistent=False)
        self.lift1 = nn.Linear(SCAN_CHANNELS + POSITION_CHANNELS, m.voxel_channels)
        self.lift2 = nn.Linear(m.voxel_channels, m.voxel_channels)
        self.bev = BevNet(z * m.voxel_channels, m.bev_channels, m.bev_blocks, z * m.column_channels, groups=m.norm_groups)
        self.fuse = nn.Linear(m.voxel_channels + m.column_channels, m.feature_dim)
        self.prior_channels = num_classes if m.location_prior else 0
        self.feature_dim = m.feature_dim + self.prior_channels
        """D, the channels of v: the learned ones, then the location prior's."""
        self.register_buffer("location_log_prior", torch.full((self.prior_channels, grid.num_voxels), -math.log(num_classes)))
        self.head = nn.Linear(self.feature_dim, num_classes)

    def initialise(self, generator: torch.Generator) -> None:
        """Draw every weight from ``generator``; with the location prior, start the head as the prior."""
        init_parameters(self, generator)
        if self.prior_channels:
            with torch.no_grad():
                learned = self.method.feature_dim
                self.head.weight[:, :learned].mul_(HEAD_INIT_SCALE)
                self.head.weight[:, learned:].copy_(torch.eye(self.num_classes))
                self.head.bias.zero_()

    def set_location_prior(self, log_prior: torch.Tensor) -> None:
        """Set the (C, X, Y, Z) per-voxel class log-frequencies of the training split."""
        expected = (self.num_classes, *self.grid.shape)
        if not self.prior_channels:
            raise ConfigError(f"model {self.name!r} has no location prior (its location_prior is false)")
        if tuple(log_prior.shape) != expected or not bool(torch.isfinite(log_prior).all()):
            raise ConfigError(f"location prior must be finite with shape {expected}, got {tuple(log_prior.shape)}")
        self.location_log_prior.copy_(log_prior.reshape(self.num_classes, -1))

    def lift(self, inputs: ScanInputs) -> torch.Tensor:
        """The per-voxel inputs (B, SCAN_CHANNELS + 4, N): occupied, occupied fraction, position."""
        scan = getattr(inputs, "scan", None)
        if scan is None:
            raise ConfigError(f"model {self.name!r} reads the LiDAR scan: batches need `scan` (B, X, Y, Z) "
                              "(open the dataset with with_scan=True)")
        if scan.ndim != 4 or tuple(scan.shape[1:]) != self.grid.shape:
            raise ConfigError(f"scan must be (B, {', '.join(map(str, self.grid.shape))}), got {tuple(scan.shape)}")
        flat = scan.reshape(scan.shape[0], 1, -1).to(self.position.dtype)
        return torch.cat([(flat > 0).to(flat.dtype), flat, self.position.expand(flat.shape[0], -1, -1)], dim=1)

    def forward(self, inputs: ScanInputs, *, generator: torch.Generator | None = None, sample: bool = False,
                with_sigma: bool = True) -> OccOutput:
        """One deterministic pass (``generator``, ``sample`` and ``with_sigma`` are accepted for the shared callers)."""
        voxel = F.relu(pointwise(self.lift2, F.relu(pointwise(self.lift1, self.lift(inputs)))))  # u (B, Cv, N)
        b, cv = voxel.shape[:2]
        x, y, z = self.grid.shape
        bev_in = voxel.reshape(b, cv, x, y, z).permute(0, 1, 4, 2, 3).reshape(b, cv * z, x, y)
        columns = self.bev(bev_in).reshape(b, -1, z, x, y).permute(0, 1, 3, 4, 2).reshape(b, -1, x * y * z)
        features = F.relu(pointwise(self.fuse, torch.cat([voxel, columns], dim=1)))
        if self.prior_channels:
            features = torch.cat([features, self.location_log_prior.expand(b, -1, -1)], dim=1)
        logits = pointwise(self.head, features)
        return OccOutput(logits=self.to_grid(logits), features=self.to_grid(features), sigma=None)

    def to_grid(self, per_voxel: torch.Tensor) -> torch.Tensor:
        """(B, C, N) -> (B, C, X, Y, Z) view."""
        return per_voxel.reshape(*per_voxel.shape[:2], *self.grid.shape)


__all__ = ["LidarOccupancyNet", "SCAN_CHANNELS", "ScanInputs"]
