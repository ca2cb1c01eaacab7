"""The online methods by their ``method`` key, and the params type of ``models.online`` built from them."""

from __future__ import annotations

from typing import Annotated, Any, Union

import pydantic

from reliocc.methods.base import Method
from reliocc.methods.baseline import BaselineMethod
from reliocc.methods.dul import DULMethod
from reliocc.methods.hau import HAUMethod
from reliocc.methods.lidar import LidarMethod
from reliocc.methods.mcd import MCDMethod
from reliocc.methods.reliocc import ReliOccMethod
from reliocc.schema import parse

METHODS: tuple[type[Method], ...] = (BaselineMethod, ReliOccMethod, HAUMethod, DULMethod, MCDMethod, LidarMethod)
"""Every online method class; its ``method`` field's literal is the params key that selects it."""

OnlineMethod = Annotated[Union[METHODS], pydantic.Field(discriminator="method")]  # type: ignore[valid-type]
"""Any online method, told apart by its ``method`` key (the type params.yaml's models.online holds)."""


def parse_method(name: str, values: Any) -> Method:
    """One online model's settings ``models.online[name]`` as its method dataclass (ConfigError otherwise)."""
    return parse(OnlineMethod, values, f"models.online.{name}")


__all__ = ["METHODS", "OnlineMethod", "parse_method", "BaselineMethod", "ReliOccMethod", "HAUMethod", "DULMethod",
           "MCDMethod", "LidarMethod"]
