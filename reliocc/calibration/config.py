"""Turn a plain mapping (a ``models.offline`` section, or a calibrator file's config) into a method config.

Each method's config is a frozen keyword-only dataclass with ``float``/``int``/``bool`` fields and
no defaults (every value comes from params.yaml). A missing or unknown key, or a value of the
wrong type, is a ``ConfigError`` naming the method, the key and what was expected.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import fields
from typing import Any, TypeVar

from reliocc.errors import ConfigError

T = TypeVar("T")


def parse_config(cls: type[T], method: str, mapping: Mapping[str, Any]) -> T:
    """Build ``cls(**mapping)`` after checking keys and types (ints are accepted for floats)."""
    if not isinstance(mapping, Mapping):
        raise ConfigError(f"{method}: config must be a mapping, got {type(mapping).__name__}")
    expected = {f.name: f.type for f in fields(cls)}  # type: ignore[arg-type]
    unknown = sorted(set(mapping) - set(expected))
    if unknown:
        raise ConfigError(f"{method}: unknown config key {unknown[0]!r} (expected {', '.join(expected)})")
    missing = [k for k in expected if k not in mapping]
    if missing:
        raise ConfigError(f"{method}: missing config key {missing[0]!r}")
    values: dict[str, Any] = {}
    for key, kind in expected.items():
        value = mapping[key]
        kind = kind if isinstance(kind, str) else kind.__name__
        if kind == "bool":
            ok = isinstance(value, bool)
        elif kind == "int":
            ok = isinstance(value, int) and not isinstance(value, bool)
        elif kind == "float":
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            value = float(value) if ok else value
        else:  # pragma: no cover - configs only use the three kinds above
            raise TypeError(f"unsupported config field type {kind}")
        if not ok:
            raise ConfigError(f"{method}: config key {key!r} must be a {kind}, got {value!r}")
        values[key] = value
    return cls(**values)


def require(condition: bool, method: str, message: str) -> None:
    """Raise ``ConfigError(f"{method}: {message}")`` unless ``condition``."""
    if not condition:
        raise ConfigError(f"{method}: {message}")
