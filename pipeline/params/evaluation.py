"""``evaluate`` and ``report`` sections: which models and conditions run, metric settings, figures."""

from __future__ import annotations

from pydantic import Field, field_validator

from pipeline.params.base import StrictModel

CLEAN = "clean"
CLEAN_PARAMS_KEY = "corruptions.seed"


def condition_params_key(condition: str) -> str:
    """``fog-strong`` -> ``corruptions.fog.strong``; ``clean`` -> ``corruptions.seed``."""
    if condition == CLEAN:
        return CLEAN_PARAMS_KEY
    corruption, sep, severity = condition.rpartition("-")
    if not sep or not corruption or not severity:
        raise ValueError(f"condition {condition!r} must be 'clean' or '<corruption>-<severity>'")
    return f"corruptions.{corruption}.{severity}"


def split_condition(condition: str) -> tuple[str, str | None]:
    """``fog-strong`` -> (``fog``, ``strong``); ``clean`` -> (``clean``, None)."""
    if condition == CLEAN:
        return CLEAN, None
    corruption, _, severity = condition.rpartition("-")
    return corruption, severity


class MetricSettings(StrictModel):
    ece_bins: int
    prr_bins: int


class EvaluateParams(StrictModel):
    models: list[str]
    references: list[str]
    calibrators: list[str]
    conditions: dict[str, str]
    batch_size: int
    metrics: MetricSettings
    save_samples: int

    @field_validator("conditions")
    @classmethod
    def _keys_match_names(cls, conditions: dict[str, str]) -> dict[str, str]:
        for name, key in conditions.items():
            expected = condition_params_key(name)
            if key != expected:
                raise ValueError(f"condition {name!r} must map to {expected!r}, got {key!r}")
        return conditions


class ReportParams(StrictModel):
    """How ``reliocc report`` draws its figures and judges the paper's claim."""

    figure_dpi: int = Field(ge=30, le=600)
    accuracy_tolerance_pp: float = Field(ge=0)
    reliability_margin_pp: float = Field(ge=0)
    map_samples: int = Field(ge=0)
    map_condition: str

    @field_validator("map_condition")
    @classmethod
    def _condition_name(cls, condition: str) -> str:
        condition_params_key(condition)  # raises ValueError on a malformed name
        return condition
