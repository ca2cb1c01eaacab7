"""Build the library's frozen config dataclasses from plain mappings, with one-line errors.

Every configuration of the project (architecture, online methods, calibrators, training, the
synthetic world, stereo matching, corruption levels) is a frozen keyword-only dataclass defined
next to the code that uses it, with its range checks in ``__post_init__``. This module is the one
way to build them from mappings (``params.yaml`` sections, checkpoint metadata): pydantic
validates the field types (ints accepted for floats, lists for tuples), rejects unknown and
missing keys, then the dataclass's own checks run. The pipeline's params loader uses the same
dataclasses as fields of its models, so no schema is written twice.
"""

from __future__ import annotations

import functools
from collections.abc import Mapping
from typing import Any, TypeVar

import pydantic

from reliocc.errors import ConfigError

T = TypeVar("T")

STRICT_KEYS = pydantic.ConfigDict(extra="forbid", frozen=True)
"""Config of every pydantic model over our dataclasses: a typo is an error, never ignored."""


@functools.lru_cache(maxsize=None)
def _adapter(kind: Any) -> pydantic.TypeAdapter:
    wrapper = pydantic.create_model("Config", __config__=STRICT_KEYS, value=(kind, ...))
    return pydantic.TypeAdapter(wrapper)


UNKNOWN_KEY = ("extra_forbidden", "unexpected_keyword_argument")
MISSING_KEY = ("missing", "missing_keyword_argument")


def format_error(error: Mapping[str, Any], where: str) -> str:
    """One line for one pydantic error: ``where.key: what was wrong (got value)``."""
    parts = [str(p) for p in error["loc"]]
    # A tagged union (e.g. an online method) repeats its tag in the location: models.online.reliocc.reliocc.
    loc = ".".join(p for i, p in enumerate(parts) if i == 0 or p != parts[i - 1])
    key = ".".join(p for p in (where, loc) if p) or "<root>"
    kind = error["type"]
    if kind in UNKNOWN_KEY:
        return f"{key}: unknown key"
    if kind in MISSING_KEY:
        return f"{key}: missing key"
    message = str(error["msg"]).removeprefix("Value error, ")
    if kind == "value_error":
        return f"{key}: {message}"
    return f"{key}: {message} (got {error.get('input')!r})"


def parse(kind: type[T] | Any, values: Any, where: str = "") -> T:
    """Validate ``values`` into ``kind`` (a config dataclass, or a type built from them such as a
    discriminated union or ``dict[str, Level]``).

    Raises:
        ConfigError: one line naming ``where`` and the key, and what was expected.
    """
    try:
        return _adapter(kind).validate_python({"value": values}).value
    except pydantic.ValidationError as exc:
        errors = [{**e, "loc": tuple(e["loc"])[1:]} for e in exc.errors()]  # drop the wrapper's "value"
        errors.sort(key=lambda e: e["type"] not in UNKNOWN_KEY)  # a typo first: its missing twin is the echo
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise ConfigError(format_error(errors[0], where) + more) from None
