"""DUL (data uncertainty learning): a per-dimension sigma on v, L_occ + weight CE_w(head(v + sigma eps)) + kl_weight KL."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

from reliocc.losses.occupancy import weighted_cross_entropy
from reliocc.losses.uncertainty import gaussian_kl, standard_normal_like
from reliocc.methods.base import LossTerm, Method, non_negative, positive


@dataclass(frozen=True, kw_only=True)
class DULMethod(Method):
    """DUL: per-dimension feature sigma; L_occ + weight * CE_w(head(v + sigma eps)) + kl_weight * KL."""

    has_sigma: ClassVar[bool] = True
    method: Literal["dul"]
    weight: float
    kl_weight: float

    def __post_init__(self) -> None:
        positive("dul", weight=self.weight)
        non_negative("dul", kl_weight=self.kl_weight)

    def sigma_head(self, feature_dim: int) -> dict[str, int]:
        return {"hidden": 0, "out_dim": feature_dim}

    def loss_terms(self) -> tuple[str, ...]:
        return ("dul_ce", "kl")

    def losses(self, *, logits, labels, features, sigma, head, class_weights, generator) -> list[LossTerm]:
        noisy = features + sigma * standard_normal_like(features, generator)
        return [("dul_ce", self.weight, weighted_cross_entropy(head(noisy), labels, class_weights)),
                ("kl", self.kl_weight, gaussian_kl(features, sigma))]
