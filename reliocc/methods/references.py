"""The reference predictors as methods: fitted from the training labels, never trained, no seed.

``empty`` predicts empty everywhere; ``prior`` the per-voxel class frequencies of the training
labels (``reliocc.models.trivial``). They take the same inputs and give the same outputs as the
networks, so every code path treats a model through its method: ``method.reference`` is the one
question asked (``reliocc.models.factory.build_model`` builds them from the label counts).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

from reliocc.errors import ConfigError
from reliocc.methods.base import Method


@dataclass(frozen=True, kw_only=True)
class ReferenceMethod(Method):
    """A reference predictor: ``method`` is its name (``empty`` or ``prior``)."""

    reference: ClassVar[bool] = True
    method: Literal["empty", "prior"]


REFERENCES: dict[str, ReferenceMethod] = {name: ReferenceMethod(method=name) for name in ("empty", "prior")}
"""The reference predictors by name."""


def is_reference(name: str) -> bool:
    """Whether ``name`` is a reference predictor (no architecture, no training, no seed)."""
    return name in REFERENCES


def reference_method(name: str) -> ReferenceMethod:
    """The method of reference ``name`` (ConfigError for another name)."""
    if name not in REFERENCES:
        raise ConfigError(f"unknown reference predictor {name!r}; expected one of {', '.join(REFERENCES)}")
    return REFERENCES[name]
