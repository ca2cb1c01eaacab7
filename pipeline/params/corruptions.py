"""``corruptions`` section: the seed, the backend and, per corruption, severity name -> level.

Each level is the corruption's own frozen severity dataclass (``corruptions.FogSeverity``, ...),
validated by its own checks; see the comments in ``params.yaml`` and ``docs/corruptions.md``. The
fields are taken from the library's registry, one required mapping per registered corruption, so a
new corruption needs no edit here (only its levels in the params files); unknown keys are rejected.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import pydantic
from pydantic import Field, StringConstraints

import corruptions
from corruptions.naming import CLEAN_SEVERITY
from corruptions.registry import REGISTRY
from pipeline.params.base import StrictModel

SeverityName = Annotated[str, StringConstraints(pattern=r"^[a-z0-9_]+$")]


class _CorruptionsSection(StrictModel):
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)]
    backend: Literal["opencv", "kornia"]

    def levels(self, corruption: str) -> dict[str, Any]:
        """The severity mapping of one corruption (``{}`` for clean; raises UnknownCorruption)."""
        corruptions.get(corruption)
        return {} if corruption == corruptions.CLEAN else dict(getattr(self, corruption))

    def conditions(self) -> list[str]:
        """``clean`` then every ``<corruption>-<severity>``: corruptions in registry order, levels in file order."""
        return [corruptions.CLEAN, *(corruptions.condition_name(c, s) for c in corruptions.names() for s in getattr(self, c))]

    def severity(self, corruption: str, severity: str | None) -> tuple[str, Any]:
        """(severity name, the level's table) of a condition; clean -> (``none``, CleanSeverity()).

        Raises:
            UnknownCorruption, BadSeverity
        """
        corruptions.get(corruption)
        if corruption == corruptions.CLEAN:
            return CLEAN_SEVERITY, corruptions.CleanSeverity()
        levels = self.levels(corruption)
        if severity is None:
            raise corruptions.BadSeverity(f"--severity is required for {corruption}; expected one of {', '.join(levels)}")
        return severity, corruptions.pick_severity(corruption, severity, levels)

    def condition(self, condition: str) -> tuple[str, str, Any]:
        """(corruption, severity name, table) of a condition name such as ``fog-strong``."""
        corruption, severity = corruptions.parse_condition(condition)
        return (corruption, *self.severity(corruption, severity))


CorruptionsParams: type[_CorruptionsSection] = pydantic.create_model(  # type: ignore[call-overload]
    "CorruptionsParams",
    __base__=_CorruptionsSection,
    __module__=__name__,
    __doc__="The ``corruptions`` section: ``seed``, ``backend`` and one ``{severity: level}`` per registered corruption.",
    **{name: (dict[SeverityName, spec.severity_type], ...) for name, spec in REGISTRY.items()},
)
