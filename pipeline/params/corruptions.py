"""``corruptions`` section: the seed and, per corruption, a mapping of severity name -> level.

Each level is validated here (unknown keys rejected, ranges checked) and converted to the
library's own frozen severity dataclass by :meth:`CorruptionsParams.severity`; see the comments
in ``params.yaml`` and ``docs/corruptions.md`` for the meaning and reason of every number.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

from pydantic import Field, StringConstraints

from pipeline.params.base import StrictModel

SeverityName = Annotated[str, StringConstraints(pattern=r"^[a-z0-9_]+$")]
Fraction = Annotated[float, Field(ge=0.0, le=1.0)]
Positive = Annotated[float, Field(gt=0.0)]
Pair = tuple[float, float]


class FrameDropLevel(StrictModel):
    probability: Fraction
    mode: Literal["black", "stale"]


class SunlightLevel(StrictModel):
    centre_u: Pair
    centre_v: Pair
    sun_sigma: Positive
    core_gain: Annotated[float, Field(ge=0.0)]
    halo_strength: Fraction
    halo_radius: Positive
    veil: Fraction
    ghosts: tuple[Annotated[int, Field(ge=0)], Annotated[int, Field(ge=0)]]
    ghost_radius: Pair
    ghost_alpha: Pair
    colour: tuple[Fraction, Fraction, Fraction]


class FogLevel(StrictModel):
    beta_per_m: Annotated[float, Field(ge=0.0)]
    airlight: Pair
    fallback_camera_height_m: Positive
    fallback_max_distance_m: Positive


class RainLevel(StrictModel):
    rain_rate_mm_h: Annotated[float, Field(ge=0.0)]
    illumination: Fraction
    airlight: Pair
    lens_haze: Fraction
    streak_density: Annotated[float, Field(ge=0.0)]
    streak_length: Pair
    angle_deg: Annotated[float, Field(ge=0.0, le=80.0)]
    streak_alpha: Fraction
    streak_brightness: Fraction
    blur_sigma: Annotated[float, Field(ge=0.0)]
    layer_distances_m: list[Positive]
    fallback_camera_height_m: Positive
    fallback_max_distance_m: Positive


class CorruptionsParams(StrictModel):
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)]
    frame_drop: dict[SeverityName, FrameDropLevel]
    sunlight: dict[SeverityName, SunlightLevel]
    fog: dict[SeverityName, FogLevel]
    rain: dict[SeverityName, RainLevel]

    def levels(self, corruption: str) -> dict[str, StrictModel]:
        """The severity mapping of one corruption (raises UnknownCorruption)."""
        from corruptions import CLEAN, get

        get(corruption)
        return {} if corruption == CLEAN else dict(getattr(self, corruption))

    def conditions(self) -> list[str]:
        """``clean`` then every ``<corruption>-<severity>`` in file order."""
        from corruptions import names

        return ["clean", *(f"{c}-{s}" for c in names() for s in getattr(self, c))]

    def severity(self, corruption: str, severity: str) -> Any:
        """The library's frozen severity dataclass of one level.

        Raises:
            UnknownCorruption, BadSeverity, BadParameter
        """
        from corruptions import CLEAN, CleanSeverity, pick_severity, severity_from_mapping

        if corruption == CLEAN:
            return CleanSeverity()
        level = pick_severity(corruption, severity, self.levels(corruption))
        return severity_from_mapping(corruption, level.model_dump())

    def tables(self) -> dict[str, dict[str, Any]]:
        """Every level as the library's dataclasses: ``{corruption: {severity: table}}``."""
        from corruptions import names

        return {c: {s: self.severity(c, s) for s in getattr(self, c)} for c in names()}
