"""``corruptions`` section: the seed and the per-corruption, per-severity parameter tables."""

from __future__ import annotations

from typing import Any

from pipeline.params.base import StrictModel


class CorruptionsParams(StrictModel):
    seed: int
    tables: dict[str, dict[str, dict[str, Any]]]
