"""The corruptions by name, built from their modules, and severity tables built from plain mappings.

Each corruption is one module ``corruptions.<name>`` (its severity dataclass, record types,
``sample``, ``apply``, torch ``apply_torch`` and rig rule) that exposes ``SPEC``, a
:class:`~corruptions.base.CorruptionSpec`. The registry imports the modules that
:data:`corruptions.naming.CORRUPTIONS` names (statically, so the project's import graph sees them)
and checks at import that the two lists agree and that each ``SPEC`` carries its module's name.
The names grammar (``condition_name``, ``parse_condition``) lives in :mod:`corruptions.naming`
and is re-exported here.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Mapping
from types import ModuleType
from typing import Any

from corruptions import clean, fog, frame_drop, rain, snow, sunlight
from corruptions.base import CorruptionSpec
from corruptions.errors import BadParameter, BadSeverity
from corruptions.naming import CLEAN, CORRUPTIONS, check_corruption, condition_name, parse_condition

__all__ = [
    "CLEAN", "CLEAN_SPEC", "REGISTRY", "condition_name", "get", "names", "parse_condition", "pick_severity",
    "severity_from_mapping",
]

PLUGINS: tuple[ModuleType, ...] = (frame_drop, sunlight, fog, rain, snow)
"""The corruption modules; their order and names must be :data:`corruptions.naming.CORRUPTIONS`."""


def _specs(modules: tuple[ModuleType, ...]) -> dict[str, CorruptionSpec]:
    """``{name: SPEC}`` of the modules, checked against their module names and the names list."""
    specs = {}
    for module in modules:
        spec = getattr(module, "SPEC", None)
        expected = module.__name__.rpartition(".")[2]
        if not isinstance(spec, CorruptionSpec) or spec.name != expected:
            raise TypeError(f"{module.__name__} must expose SPEC, a CorruptionSpec named {expected!r}")
        specs[spec.name] = spec
    if tuple(specs) != CORRUPTIONS:
        raise TypeError(f"corruptions.registry imports {tuple(specs)} but corruptions.naming lists {CORRUPTIONS}")
    return specs


CLEAN_SPEC: CorruptionSpec = clean.SPEC
REGISTRY: dict[str, CorruptionSpec] = _specs(PLUGINS)


def names() -> tuple[str, ...]:
    """The corruption names (``clean`` excluded), in report order."""
    return tuple(REGISTRY)


def get(name: str) -> CorruptionSpec:
    """The spec of a corruption, ``clean`` included.

    Raises:
        UnknownCorruption: the name is not registered.
    """
    check_corruption(name)
    return CLEAN_SPEC if name == CLEAN else REGISTRY[name]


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
