"""``corruptions`` section: the seed, the backend and, per corruption, severity name -> level.

One mapping per corruption of :data:`corruptions.naming.CORRUPTIONS` (so a new corruption needs no
edit here, only its levels in the params files; unknown and missing corruption keys are rejected),
plus ``clean: {none: {}}``, the level of the clean condition. A level becomes the corruption's own
frozen severity dataclass (``corruptions.FogSeverity``, ...) when it is asked for (``severity``,
``condition``, ``levels``): a stage validates the levels of the corruption it runs and imports no
other corruption's code. A bad level is one line naming ``corruptions.<corruption>.<severity>``.
See the comments in ``params.yaml`` and ``docs/corruptions.md``.
"""

from __future__ import annotations

from typing import Annotated, Any, Literal

import pydantic
from pydantic import Field, StringConstraints

import corruptions
from corruptions.errors import CorruptionError
from corruptions.naming import CLEAN, CLEAN_SEVERITY, CORRUPTIONS
from pipeline.params.base import StrictModel
from pipeline.params.loading import ParamsError

SeverityName = Annotated[str, StringConstraints(pattern=r"^[a-z0-9_]+$")]
RawLevels = dict[SeverityName, dict[str, Any]]


class _CorruptionsSection(StrictModel):
    seed: Annotated[int, Field(ge=0, le=2**63 - 1)]
    backend: Literal["opencv", "kornia"]
    clean: dict[Literal["none"], dict[str, Any]]

    def levels(self, corruption: str) -> dict[str, Any]:
        """``{severity name: table}`` of one corruption, in file order (``{}`` for clean; UnknownCorruption)."""
        corruptions.naming.check_corruption(corruption)
        if corruption == CLEAN:
            return {}
        return {severity: self._table(corruption, severity) for severity in getattr(self, corruption)}

    def _table(self, corruption: str, severity: str) -> Any:
        try:
            return corruptions.severity_from_mapping(corruption, getattr(self, corruption)[severity])
        except (CorruptionError, TypeError) as exc:
            raise ParamsError(f"corruptions.{corruption}.{severity}: {exc}") from None

    def conditions(self) -> list[str]:
        """``clean`` then every ``<corruption>-<severity>``: corruptions in registry order, levels in file order."""
        return [CLEAN, *(corruptions.condition_name(c, s) for c in CORRUPTIONS for s in getattr(self, c))]

    def severity(self, corruption: str, severity: str | None) -> tuple[str, Any]:
        """(severity name, the level's table) of a condition; clean -> (``none``, CleanSeverity()).

        Raises:
            UnknownCorruption, BadSeverity, ParamsError (a malformed level)
        """
        corruptions.naming.check_corruption(corruption)
        if corruption == CLEAN:
            return CLEAN_SEVERITY, corruptions.CleanSeverity()
        levels = getattr(self, corruption)
        if severity is None:
            raise corruptions.BadSeverity(f"--severity is required for {corruption}; expected one of {', '.join(levels)}")
        if severity not in levels:
            raise corruptions.BadSeverity(f"severity {severity!r} is not defined for {corruption}; "
                                          f"expected one of {', '.join(levels) or '(none)'}")
        return severity, self._table(corruption, severity)

    def condition(self, condition: str) -> tuple[str, str, Any]:
        """(corruption, severity name, table) of a condition name such as ``fog-strong``."""
        corruption, severity = corruptions.parse_condition(condition)
        return (corruption, *self.severity(corruption, severity))


CorruptionsParams: type[_CorruptionsSection] = pydantic.create_model(  # type: ignore[call-overload]
    "CorruptionsParams",
    __base__=_CorruptionsSection,
    __module__=__name__,
    __doc__="The ``corruptions`` section: ``seed``, ``backend``, ``clean`` and one ``{severity: level}`` per corruption.",
    **{name: (RawLevels, ...) for name in CORRUPTIONS},
)
