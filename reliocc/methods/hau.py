"""HAU (heteroscedastic aleatoric uncertainty): a scalar sigma from a linear layer on v, L_occ + weight L_hau."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

from reliocc.losses.uncertainty import hau_loss
from reliocc.methods.base import LossTerm, Method, positive


@dataclass(frozen=True, kw_only=True)
class HAUMethod(Method):
    """HAU: scalar sigma from a linear layer on v; L_occ + weight * L_hau with T samples."""

    has_sigma: ClassVar[bool] = True
    method: Literal["hau"]
    weight: float
    samples: int

    def __post_init__(self) -> None:
        positive("hau", weight=self.weight, samples=self.samples)

    def sigma_head(self, feature_dim: int) -> dict[str, int]:
        return {"hidden": 0}

    def loss_terms(self) -> tuple[str, ...]:
        return ("hau",)

    def losses(self, *, logits, labels, features, sigma, head, class_weights, generator) -> list[LossTerm]:
        return [("hau", self.weight, hau_loss(logits, sigma, labels, class_weights, self.samples, generator))]
