"""MC dropout: dropout on the BEV output per voxel and on v's learned channels; K passes averaged at test time."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

from reliocc.errors import ConfigError
from reliocc.methods.base import Method, positive


@dataclass(frozen=True, kw_only=True)
class MCDMethod(Method):
    """MC dropout: dropout on c (BEV output per voxel) and on v's learned channels; K passes at test time."""

    test_time_keys: ClassVar[tuple[str, ...]] = ("test_samples",)
    method: Literal["mcd"]
    dropout: float
    test_samples: int

    def __post_init__(self) -> None:
        if not 0.0 < self.dropout < 1.0:
            raise ConfigError(f"mcd.dropout must be in (0, 1), got {self.dropout!r}")
        positive("mcd", test_samples=self.test_samples)

    @property
    def dropout_rate(self) -> float:
        return self.dropout

    @property
    def test_passes(self) -> int:
        return self.test_samples
