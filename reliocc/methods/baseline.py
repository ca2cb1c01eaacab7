"""The plain network trained with L_occ."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

from reliocc.methods.base import Method


@dataclass(frozen=True, kw_only=True)
class BaselineMethod(Method):
    """The plain network trained with L_occ."""

    method: Literal["baseline"]
