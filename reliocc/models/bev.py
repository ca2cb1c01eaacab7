"""The bird's-eye-view network of ``OccupancyNet``: the voxel features' heights stacked as channels,
2D convolutions at full, 1/2 and 1/4 resolution with skip connections."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

from reliocc.models.encoder import conv_block


class BevNet(nn.Module):
    """2D network over the bird's-eye view at full, 1/2 and 1/4 resolution with skip connections.

    Shape:
        (B, cin, X, Y) -> (B, cout, X, Y).
    """

    def __init__(self, cin: int, channels: int, blocks: int, cout: int, *, groups: int) -> None:
        super().__init__()
        self.stem = nn.Sequential(nn.Conv2d(cin, channels, 1, bias=False), nn.GroupNorm(groups, channels), nn.ReLU(inplace=True))
        self.down = conv_block(channels, channels, stride=2, groups=groups)
        self.blocks = nn.ModuleList(conv_block(channels, channels, dilation=1 + i % 2, groups=groups) for i in range(blocks))
        self.down2 = conv_block(channels, channels, stride=2, groups=groups)
        self.context = conv_block(channels, channels, groups=groups)
        self.up = conv_block(channels, channels, groups=groups)
        self.out = nn.Conv2d(channels, cout, 1)

    def forward(self, x: torch.Tensor) -> torch.Tensor:
        full = self.stem(x)
        half = self.down(full)
        for block in self.blocks:
            half = half + block(half)
        quarter = self.context(self.down2(half))
        half = half + F.interpolate(quarter, size=half.shape[-2:], mode="bilinear", align_corners=False)
        full = full + F.interpolate(half, size=full.shape[-2:], mode="bilinear", align_corners=False)
        return self.out(self.up(full))
