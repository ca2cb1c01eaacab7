"""The corruptions by name, each loaded from its own module on first use, and severity tables built from mappings.

Each corruption is one module ``corruptions.<name>`` (its severity dataclass, record types,
``sample``, ``apply``, torch ``apply_torch`` and rig rule) that exposes ``SPEC``, a
:class:`~corruptions.base.CorruptionSpec`. :data:`corruptions.naming.CORRUPTIONS` lists them; the
registry imports a module only when its corruption is asked for (``get``), so corrupting frames with
fog runs no other corruption's code (and a DVC stage of a fog condition depends on ``fog.py`` alone:
``tools/dvc_deps.py``). ``specs()`` loads them all (listings, previews, the params' severity types)
and checks each ``SPEC`` against its module's name. The names grammar (``condition_name``,
``parse_condition``) lives in :mod:`corruptions.naming` and is re-exported here.
"""

from __future__ import annotations

import dataclasses
import functools
import importlib
from collections.abc import Mapping
from typing import Any

from corruptions.base import CorruptionSpec
from corruptions.errors import BadParameter, BadSeverity
from corruptions.naming import CLEAN, CORRUPTIONS, check_corruption, condition_name, parse_condition

__all__ = [
    "CLEAN", "condition_name", "get", "names", "parse_condition", "pick_severity", "severity_from_mapping", "specs",
]


MODULES: dict[str, str] = {
    "clean": "corruptions.clean",
    "frame_drop": "corruptions.frame_drop",
    "sunlight": "corruptions.sunlight",
    "fog": "corruptions.fog",
    "rain": "corruptions.rain",
    "snow": "corruptions.snow",
}
"""Each corruption's module, spelled out so that the project's import graph (``reliocc.imports``) sees exactly these
targets of the import by name below; checked against :data:`corruptions.naming.CORRUPTIONS` at import."""
if tuple(MODULES) != (CLEAN, *CORRUPTIONS):
    raise TypeError(f"corruptions.registry.MODULES lists {tuple(MODULES)} but corruptions.naming lists {CORRUPTIONS}")


@functools.lru_cache(maxsize=None)
def _load(name: str) -> CorruptionSpec:
    module = importlib.import_module(MODULES[name])
    spec = getattr(module, "SPEC", None)
    if not isinstance(spec, CorruptionSpec) or spec.name != name:
        raise TypeError(f"{module.__name__} must expose SPEC, a CorruptionSpec named {name!r}")
    return spec


def names() -> tuple[str, ...]:
    """The corruption names (``clean`` excluded), in report order."""
    return CORRUPTIONS


def get(name: str) -> CorruptionSpec:
    """The spec of a corruption, ``clean`` included (its module imported on first use).

    Raises:
        UnknownCorruption: the name is not registered.
    """
    return _load(check_corruption(name))


def specs() -> dict[str, CorruptionSpec]:
    """``{name: SPEC}`` of every corruption (``clean`` excluded), in report order: imports every module."""
    return {name: _load(name) for name in CORRUPTIONS}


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
