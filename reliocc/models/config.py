"""Network architecture and online-method settings, validated from plain dicts.

The pipeline passes ``params.models.architecture`` and ``params.models.online[name]`` as dicts;
these dataclasses check them (unknown or missing keys, out-of-domain values -> ``ConfigError``)
and are what the models, losses and checkpoints use.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass, fields
from typing import Any, ClassVar

from reliocc.errors import ConfigError

FUSIONS = ("mean", "mean_max", "mean_max_var")
"""How the features sampled from the T frames are pooled per voxel."""


def _from_dict(cls: type, values: dict[str, Any], where: str) -> Any:
    if not isinstance(values, dict):
        raise ConfigError(f"{where}: expected a mapping, got {type(values).__name__}")
    names = {f.name for f in fields(cls) if f.init}
    unknown = sorted(set(values) - names)
    if unknown:
        raise ConfigError(f"{where}: unknown key {unknown[0]!r} (expected {', '.join(sorted(names))})")
    missing = sorted(n for n in names if n not in values and not _has_default(cls, n))
    if missing:
        raise ConfigError(f"{where}: missing key {missing[0]!r}")
    try:
        return cls(**values)
    except TypeError as exc:
        raise ConfigError(f"{where}: {exc}") from None


def _has_default(cls: type, name: str) -> bool:
    from dataclasses import MISSING

    f = next(f for f in fields(cls) if f.name == name)
    return f.default is not MISSING or f.default_factory is not MISSING  # type: ignore[misc]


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
        fusion: ``mean`` (masked mean over frames), ``mean_max`` (and max) or ``mean_max_var``
            (and the variance over frames: low where the views agree).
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
        for key, size in [("bev_channels", self.bev_channels)] + [("encoder_channels", c) for c in self.encoder_channels]:
            if size % self.norm_groups:
                raise ConfigError(f"{where}.{key} ({size}) must be a multiple of norm_groups ({self.norm_groups})")

    @classmethod
    def from_dict(cls, values: dict[str, Any]) -> Architecture:
        return _from_dict(cls, values, "models.architecture")

    def to_dict(self) -> dict[str, Any]:
        out = asdict(self)
        out["encoder_channels"] = list(self.encoder_channels)
        return out


@dataclass(frozen=True, kw_only=True)
class Method:
    """Base of the online methods: what is trained beside L_occ."""

    kind: ClassVar[str] = ""
    has_sigma: ClassVar[bool] = False
    test_time_keys: ClassVar[tuple[str, ...]] = ()
    """Keys that change evaluation only (not the trained weights): ignored by checkpoint checks."""

    def to_dict(self) -> dict[str, Any]:
        return {"method": self.kind, **asdict(self)}

    def training_dict(self) -> dict[str, Any]:
        return {k: v for k, v in self.to_dict().items() if k not in self.test_time_keys}


@dataclass(frozen=True, kw_only=True)
class BaselineMethod(Method):
    """The plain network trained with L_occ."""

    kind: ClassVar[str] = "baseline"


@dataclass(frozen=True, kw_only=True)
class ReliOccMethod(Method):
    """ReliOcc online: L_occ + alpha L_au + beta L_ru; sigma from an MLP on v (paper: 4.0, 6.0)."""

    kind: ClassVar[str] = "reliocc"
    has_sigma: ClassVar[bool] = True
    alpha: float = 4.0
    beta: float = 6.0
    sigma_hidden: int = 32

    def __post_init__(self) -> None:
        _non_negative("reliocc", alpha=self.alpha, beta=self.beta)
        _positive("reliocc", sigma_hidden=self.sigma_hidden)


@dataclass(frozen=True, kw_only=True)
class HAUMethod(Method):
    """HAU: scalar sigma from a linear layer on v; L_occ + weight * L_hau with T samples."""

    kind: ClassVar[str] = "hau"
    has_sigma: ClassVar[bool] = True
    weight: float = 1.0
    samples: int = 10

    def __post_init__(self) -> None:
        _positive("hau", weight=self.weight, samples=self.samples)


@dataclass(frozen=True, kw_only=True)
class DULMethod(Method):
    """DUL: per-dimension feature sigma; L_occ + weight * CE_w(head(v + sigma eps)) + kl_weight * KL."""

    kind: ClassVar[str] = "dul"
    has_sigma: ClassVar[bool] = True
    weight: float = 1.0
    kl_weight: float = 0.01

    def __post_init__(self) -> None:
        _positive("dul", weight=self.weight)
        _non_negative("dul", kl_weight=self.kl_weight)


@dataclass(frozen=True, kw_only=True)
class MCDMethod(Method):
    """MC dropout: dropout on c (BEV output per voxel) and on v's learned channels; K passes at test time."""

    kind: ClassVar[str] = "mcd"
    test_time_keys: ClassVar[tuple[str, ...]] = ("test_samples",)
    dropout: float = 0.2
    test_samples: int = 40

    def __post_init__(self) -> None:
        if not 0.0 < self.dropout < 1.0:
            raise ConfigError(f"mcd.dropout must be in (0, 1), got {self.dropout!r}")
        _positive("mcd", test_samples=self.test_samples)


METHODS: dict[str, type[Method]] = {
    m.kind: m for m in (BaselineMethod, ReliOccMethod, HAUMethod, DULMethod, MCDMethod)
}

DEFAULT_METHODS: dict[str, dict[str, Any]] = {
    "baseline": {"method": "baseline"},
    "reliocc": {"method": "reliocc", "alpha": 4.0, "beta": 6.0},
    "reliocc_abs": {"method": "reliocc", "alpha": 4.0, "beta": 0.0},
    "reliocc_rel": {"method": "reliocc", "alpha": 0.0, "beta": 6.0},
    "hau": {"method": "hau"},
    "dul": {"method": "dul"},
    "mcd": {"method": "mcd"},
}
"""The paper's settings for every online model name (params.yaml overrides them)."""


def parse_method(name: str, values: dict[str, Any] | None = None) -> Method:
    """Validate one online model's settings; ``values=None`` uses ``DEFAULT_METHODS[name]``."""
    if values is None:
        if name not in DEFAULT_METHODS:
            raise ConfigError(f"model {name!r}: no settings given and no default (known: {', '.join(DEFAULT_METHODS)})")
        values = DEFAULT_METHODS[name]
    if not isinstance(values, dict) or "method" not in values:
        raise ConfigError(f"models.online.{name}: expected a mapping with a 'method' key ({', '.join(METHODS)})")
    kind = values["method"]
    if kind not in METHODS:
        raise ConfigError(f"models.online.{name}.method must be one of {', '.join(METHODS)}; got {kind!r}")
    rest = {k: v for k, v in values.items() if k != "method"}
    return _from_dict(METHODS[kind], rest, f"models.online.{name}")
