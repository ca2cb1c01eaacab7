"""The network architecture: a frozen dataclass with its range checks (the online methods: ``reliocc.methods``).

``reliocc.schema.parse`` builds it from a mapping (``params.models.architecture``, checkpoint
metadata); unknown or missing keys and out-of-domain values are a ``ConfigError`` naming the key.
Every value comes from params.yaml: no defaults.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any

from reliocc.errors import ConfigError
from reliocc.schema import parse

FUSIONS = ("mean", "mean_max", "mean_max_var", "surface")
"""How the features sampled from the T frames are pooled per voxel (``surface`` needs ``geometry``)."""
def _positive(where: str, **values: float) -> None:
    for key, value in values.items():
        if not value > 0:
            raise ConfigError(f"{where}.{key} must be > 0, got {value!r}")


def _non_negative(where: str, **values: float) -> None:
    for key, value in values.items():
        if not value >= 0:
            raise ConfigError(f"{where}.{key} must be >= 0, got {value!r}")


@dataclass(frozen=True, kw_only=True)
class Architecture:
    """The camera occupancy network (see ``docs/models.md``).

    Attributes:
        encoder_channels: channels of the 2D encoder stages, strides 2, 4, 8, ... (at least 2 stages).
        image_features: channels of the stride-4 feature map the lifting samples.
        fusion: ``mean`` (masked mean over frames), ``mean_max`` (and max), ``mean_max_var``
            (and the variance over frames: low where the views agree) or ``surface`` (the mean
            weighted by how close each frame's stereo surface is to the voxel, and the max: a voxel
            takes its appearance from the frames in which it is the visible surface).
        geometry: lift the stereo depth of every frame too (``reliocc.models.geometry``: signed
            distances along the rays, free / surface / hidden fractions, point densities); the
            batches must then carry ``stereo`` depth maps.
        min_depth_m: a voxel centre counts as in front of a camera beyond this depth (metres).
        voxel_channels: per-voxel channels after the lifting MLP (times Z = BEV input channels).
        bev_channels: channels of the bird's-eye-view 2D network.
        bev_blocks: residual 3x3 blocks at 1/2 BEV resolution (dilations 1, 2, 1, 2, ...).
        column_channels: per-height channels the BEV network returns (times Z = its output channels).
        feature_dim: learned channels of the voxel feature v (v has feature_dim + C channels with
            ``location_prior``).
        norm_groups: GroupNorm groups (batch-size independent normalisation).
        location_prior: v also holds the training split's per-voxel class log-frequencies (C
            channels, a fixed buffer set by ``set_location_prior``), which the head starts by
            passing through: the network starts from the ``prior`` reference predictor and learns
            the image-based corrections.
        history_grad: back-propagate through the previous frames too; False encodes and samples
            them without gradient (the shared encoder learns from the current frame), which cuts
            the training cost of the lifting about fivefold with T = 5.
    """

    encoder_channels: tuple[int, ...]
    image_features: int
    fusion: str
    min_depth_m: float
    voxel_channels: int
    bev_channels: int
    bev_blocks: int
    column_channels: int
    feature_dim: int
    norm_groups: int
    location_prior: bool
    history_grad: bool
    geometry: bool

    def __post_init__(self) -> None:
        where = "models.architecture"
        object.__setattr__(self, "encoder_channels", tuple(int(c) for c in self.encoder_channels))
        if len(self.encoder_channels) < 2 or any(c < 1 for c in self.encoder_channels):
            raise ConfigError(f"{where}.encoder_channels must list >= 2 positive sizes, got {list(self.encoder_channels)}")
        if self.fusion not in FUSIONS:
            raise ConfigError(f"{where}.fusion must be one of {', '.join(FUSIONS)}; got {self.fusion!r}")
        _positive(where, image_features=self.image_features, min_depth_m=self.min_depth_m,
                  voxel_channels=self.voxel_channels, bev_channels=self.bev_channels,
                  column_channels=self.column_channels, feature_dim=self.feature_dim,
                  norm_groups=self.norm_groups)
        _non_negative(where, bev_blocks=self.bev_blocks)
        if self.fusion == "surface" and not self.geometry:
            raise ConfigError(f"{where}.fusion 'surface' weights frames by the stereo surface: it needs geometry: true")
        for key, size in [("bev_channels", self.bev_channels)] + [("encoder_channels", c) for c in self.encoder_channels]:
            if size % self.norm_groups:
                raise ConfigError(f"{where}.{key} ({size}) must be a multiple of norm_groups ({self.norm_groups})")

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["encoder_channels"] = list(self.encoder_channels)
        return out


def parse_architecture(values: Any) -> Architecture:
    """``models.architecture`` as an ``Architecture`` (ConfigError on a bad key or value)."""
    return parse(Architecture, values, "models.architecture")


