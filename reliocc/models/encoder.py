"""A small 2D image encoder shared over frames, with a top-down merge to one stride-4 map."""

from __future__ import annotations

import torch
import torch.nn.functional as F
from torch import nn

IMAGE_MEAN = 0.45
IMAGE_STD = 0.25
"""Images in [0, 1] are standardised with these constants before the first convolution."""


def conv_block(cin: int, cout: int, *, stride: int = 1, dilation: int = 1, groups: int) -> nn.Sequential:
    """3x3 convolution, GroupNorm, ReLU."""
    return nn.Sequential(
        nn.Conv2d(cin, cout, 3, stride=stride, padding=dilation, dilation=dilation, bias=False),
        nn.GroupNorm(groups, cout),
        nn.ReLU(inplace=True),
    )


class ImageEncoder(nn.Module):
    """Strided 3x3 stages (strides 2, 4, 8, ...), merged top-down into a stride-4 feature map.

    The output is non-negative (it ends with a ReLU), which the lifting relies on.

    Shape:
        images (N, 3, H, W) in [0, 1] -> features (N, out_channels, ceil(H/4), ceil(W/4)).
    """

    def __init__(self, channels: tuple[int, ...], out_channels: int, *, groups: int) -> None:
        super().__init__()
        stages = []
        cin = 3
        for i, cout in enumerate(channels):
            layers = [conv_block(cin, cout, stride=2, groups=groups)]
            if i >= 1:  # stride 4 and coarser: one more conv for context
                layers.append(conv_block(cout, cout, groups=groups))
            stages.append(nn.Sequential(*layers))
            cin = cout
        self.stages = nn.ModuleList(stages)
        self.laterals = nn.ModuleList(nn.Conv2d(c, out_channels, 1) for c in channels[1:])
        self.out = nn.Sequential(nn.ReLU(inplace=True), nn.Conv2d(out_channels, out_channels, 3, padding=1), nn.ReLU(inplace=True))

    def forward(self, images: torch.Tensor) -> torch.Tensor:
        x = (images - IMAGE_MEAN) / IMAGE_STD
        maps = []
        for stage in self.stages:
            x = stage(x)
            maps.append(x)
        merged = self.laterals[-1](maps[-1])
        for lateral, fmap in zip(reversed(self.laterals[:-1]), reversed(maps[1:-1])):
            merged = F.interpolate(merged, size=fmap.shape[-2:], mode="bilinear", align_corners=False) + lateral(fmap)
        return self.out(merged)
