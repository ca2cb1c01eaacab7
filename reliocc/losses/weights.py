"""Weights of L_occ's terms (``train.occupancy_loss``): a frozen dataclass with its range check, torch-free."""

from __future__ import annotations

from dataclasses import dataclass

from reliocc.errors import ConfigError


@dataclass(frozen=True, slots=True, kw_only=True)
class OccupancyLossWeights:
    """Weights of L_occ's terms: a_ce CE_w + a_geo L_scal^geo + a_sem L_scal^sem (MonoScene: 1, 1, 1)."""

    ce: float
    geo_scal: float
    sem_scal: float

    def __post_init__(self) -> None:
        for key in ("ce", "geo_scal", "sem_scal"):
            if not getattr(self, key) >= 0:
                raise ConfigError(f"train.occupancy_loss.{key} must be >= 0, got {getattr(self, key)!r}")
