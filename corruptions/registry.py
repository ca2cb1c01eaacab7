"""The corruptions by name, condition names, and severity tables built from plain mappings."""

from __future__ import annotations

import dataclasses
import importlib
from collections.abc import Callable, Mapping
from typing import Any

from corruptions import clean, fog, frame_drop, rain, sunlight
from corruptions.base import CorruptionSpec, NoFrameParams, check_severity_name
from corruptions.errors import BadParameter, BadSeverity, UnknownCorruption

CLEAN = "clean"


def _torch(name: str) -> Callable[..., Any]:
    """The torch backend's function ``name``, imported on first use (numpy users never load torch)."""

    def call(*args: Any, **kwargs: Any) -> Any:
        return getattr(importlib.import_module("corruptions.torch_ops"), name)(*args, **kwargs)

    call.__name__ = name
    return call


CLEAN_SPEC = CorruptionSpec(
    name=CLEAN,
    description="the unchanged frames",
    severity_type=clean.CleanSeverity,
    sequence_params_type=clean.CleanParams,
    frame_params_type=NoFrameParams,
    sample=clean.sample,
    apply=clean.apply,
    apply_torch=_torch("clean_torch"),
    uses_depth=False,
    rig=clean.rig,
)

REGISTRY: dict[str, CorruptionSpec] = {
    spec.name: spec
    for spec in (
        CorruptionSpec(
            name="frame_drop",
            description="sensor failure: each frame lost with a probability, black or stale",
            severity_type=frame_drop.FrameDropSeverity,
            sequence_params_type=frame_drop.FrameDropParams,
            frame_params_type=frame_drop.FrameDropFrameParams,
            sample=frame_drop.sample,
            apply=frame_drop.apply,
            apply_torch=_torch("frame_drop_torch"),
            uses_depth=False,
            rig=frame_drop.rig,
        ),
        CorruptionSpec(
            name="sunlight",
            description="a low sun in the frame: white core, glare halo, veiling glare, ghost flares",
            severity_type=sunlight.SunlightSeverity,
            sequence_params_type=sunlight.SunlightParams,
            frame_params_type=sunlight.SunlightFrameParams,
            sample=sunlight.sample,
            apply=sunlight.apply,
            apply_torch=_torch("sunlight_torch"),
            uses_depth=False,
            rig=sunlight.rig,
        ),
        CorruptionSpec(
            name="fog",
            description="Koschmieder fog I = J t + A (1 - t), t = exp(-beta l), depth-aware",
            severity_type=fog.FogSeverity,
            sequence_params_type=fog.FogParams,
            frame_params_type=fog.FogFrameParams,
            sample=fog.sample,
            apply=fog.apply,
            apply_torch=_torch("fog_torch"),
            uses_depth=True,
            rig=fog.rig,
        ),
        CorruptionSpec(
            name="rain",
            description="rain veil (extinction, overcast light, lens haze) and streaks at several depths",
            severity_type=rain.RainSeverity,
            sequence_params_type=rain.RainParams,
            frame_params_type=rain.RainFrameParams,
            sample=rain.sample,
            apply=rain.apply,
            apply_torch=_torch("rain_torch"),
            uses_depth=True,
            rig=rain.rig,
        ),
    )
}


def names() -> tuple[str, ...]:
    """The corruption names (``clean`` excluded)."""
    return tuple(REGISTRY)


def get(name: str) -> CorruptionSpec:
    """The spec of a corruption, ``clean`` included.

    Raises:
        UnknownCorruption: the name is not registered.
    """
    if name == CLEAN:
        return CLEAN_SPEC
    try:
        return REGISTRY[name]
    except (KeyError, TypeError):
        raise UnknownCorruption(
            f"unknown corruption {name!r}; expected one of {', '.join((CLEAN, *REGISTRY))}"
        ) from None


def condition_name(corruption: str, severity: str | None) -> str:
    """``clean`` or ``<corruption>-<severity>``."""
    get(corruption)
    if corruption == CLEAN:
        return CLEAN
    return f"{corruption}-{check_severity_name(severity)}"  # type: ignore[arg-type]


def parse_condition(condition: str) -> tuple[str, str]:
    """``"fog-strong"`` -> ``("fog", "strong")``; ``"clean"`` -> ``("clean", "none")``."""
    if condition == CLEAN:
        return CLEAN, clean.SEVERITY
    corruption, sep, severity = str(condition).partition("-")
    if not sep:
        raise UnknownCorruption(
            f"unknown condition {condition!r}; expected 'clean' or '<corruption>-<severity>' such as 'fog-strong'"
        )
    if corruption != CLEAN and corruption in REGISTRY:
        check_severity_name(severity)
        return corruption, severity
    raise UnknownCorruption(
        f"unknown corruption {corruption!r} in condition {condition!r}; expected one of {', '.join(REGISTRY)}"
    )


def severity_from_mapping(corruption: str, values: Mapping[str, Any]) -> Any:
    """Build a corruption's severity dataclass from a mapping (lists become tuples).

    Keys with a default (``sensor_noise``, ``per_camera``) may be left out and take it.

    Raises:
        UnknownCorruption, BadParameter: unknown corruption, unknown / missing keys, bad values.
    """
    spec = get(corruption)
    fields = {f.name for f in dataclasses.fields(spec.severity_type)}
    required = {
        f.name for f in dataclasses.fields(spec.severity_type)
        if f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING
    }
    unknown, missing = sorted(set(values) - fields), sorted(required - set(values))
    if unknown or missing:
        raise BadParameter(f"{corruption}: unknown keys {unknown}, missing keys {missing}")
    return spec.severity_type(**{k: tuple(v) if isinstance(v, list) else v for k, v in values.items()})


def pick_severity(corruption: str, severity: str, levels: Mapping[str, Any]) -> Any:
    """``levels[severity]``, ``levels`` being one corruption's severity mapping (clean needs none).

    Raises:
        UnknownCorruption, BadSeverity
    """
    spec = get(corruption)
    if corruption == CLEAN:
        return spec.severity_type()
    if severity not in levels:
        raise BadSeverity(
            f"severity {severity!r} is not defined for {corruption}; expected one of {', '.join(levels) or '(none)'}"
        )
    return levels[severity]
