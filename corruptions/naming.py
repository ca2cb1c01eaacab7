"""Condition names: which corruptions exist, ``clean`` / ``<corruption>-<severity>``, and their grammar.

A leaf module (it imports only :mod:`corruptions.errors`), so code that only needs names (the
evaluation's condition list, the report's ordering) does not load any corruption's code, OpenCV or
numpy. :data:`CORRUPTIONS` lists the corruption modules of the package in their report order (the
paper's four first); :mod:`corruptions.registry` imports exactly these modules and checks at import
that each one's ``SPEC`` carries its module's name.
"""

from __future__ import annotations

import re

from corruptions.errors import BadParameter, UnknownCorruption

CLEAN = "clean"
CLEAN_SEVERITY = "none"  # the one severity of ``clean``
CORRUPTIONS: tuple[str, ...] = ("frame_drop", "sunlight", "fog", "rain", "snow")
"""Every corruption (a module ``corruptions.<name>`` exposing ``SPEC``), ``clean`` excluded, report order."""
SEVERITY_NAME = re.compile(r"^[a-z0-9_]+$")


def names() -> tuple[str, ...]:
    """The corruption names (``clean`` excluded), in report order."""
    return CORRUPTIONS


def check_corruption(name: str) -> str:
    """``name`` if it is ``clean`` or a registered corruption.

    Raises:
        UnknownCorruption: one line listing the known names.
    """
    if name == CLEAN or (isinstance(name, str) and name in CORRUPTIONS):
        return name
    raise UnknownCorruption(f"unknown corruption {name!r}; expected one of {', '.join((CLEAN, *CORRUPTIONS))}")


def check_severity_name(name: str) -> str:
    """Severity names are lowercase words (``weak``, ``strong``, ``very_strong``): no hyphen."""
    if not isinstance(name, str) or not SEVERITY_NAME.match(name):
        raise BadParameter(f"severity name must match [a-z0-9_]+ (no '-'); got {name!r}")
    return name


def condition_name(corruption: str, severity: str | None) -> str:
    """``clean`` or ``<corruption>-<severity>``.

    Raises:
        UnknownCorruption, BadParameter: an unknown corruption, a severity name that breaks the grammar.
    """
    check_corruption(corruption)
    if corruption == CLEAN:
        return CLEAN
    return f"{corruption}-{check_severity_name(severity)}"  # type: ignore[arg-type]


def parse_condition(condition: str) -> tuple[str, str]:
    """``"fog-strong"`` -> ``("fog", "strong")``; ``"clean"`` -> ``("clean", "none")``.

    Raises:
        UnknownCorruption: not ``clean`` or ``<corruption>-<severity>`` of a registered corruption.
        BadParameter: a severity name that breaks the grammar.
    """
    if condition == CLEAN:
        return CLEAN, CLEAN_SEVERITY
    corruption, sep, severity = str(condition).partition("-")
    if not sep:
        raise UnknownCorruption(
            f"unknown condition {condition!r}; expected 'clean' or '<corruption>-<severity>' such as 'fog-strong'"
        )
    if corruption in CORRUPTIONS:
        check_severity_name(severity)
        return corruption, severity
    raise UnknownCorruption(
        f"unknown corruption {corruption!r} in condition {condition!r}; expected one of {', '.join(CORRUPTIONS)}"
    )
