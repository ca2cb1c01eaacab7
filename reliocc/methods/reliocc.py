"""ReliOcc online: L_occ + alpha L_au + beta L_ru, sigma from an MLP on v (the paper: alpha 4.0, beta 6.0)."""

from __future__ import annotations

from dataclasses import dataclass
from typing import ClassVar, Literal

from reliocc.losses.uncertainty import absolute_uncertainty_loss, relative_uncertainty_loss
from reliocc.methods.base import LossTerm, Method, non_negative, positive


@dataclass(frozen=True, kw_only=True)
class ReliOccMethod(Method):
    """ReliOcc online: L_occ + alpha L_au + beta L_ru; sigma from an MLP on v (paper: 4.0, 6.0).

    ``alpha = 0`` (``reliocc_rel``) or ``beta = 0`` (``reliocc_abs``) leave a term out: the ablations.
    """

    has_sigma: ClassVar[bool] = True
    method: Literal["reliocc"]
    alpha: float
    beta: float
    sigma_hidden: int

    def __post_init__(self) -> None:
        non_negative("reliocc", alpha=self.alpha, beta=self.beta)
        positive("reliocc", sigma_hidden=self.sigma_hidden)

    def sigma_head(self, feature_dim: int) -> dict[str, int]:
        return {"hidden": self.sigma_hidden}

    def loss_terms(self) -> tuple[str, ...]:
        return (("au",) if self.alpha > 0 else ()) + (("ru",) if self.beta > 0 else ())

    def losses(self, *, logits, labels, features, sigma, head, class_weights, generator) -> list[LossTerm]:
        terms: list[LossTerm] = []
        if self.alpha > 0:
            terms.append(("au", self.alpha, absolute_uncertainty_loss(logits, sigma, labels, class_weights, generator)))
        if self.beta > 0:
            terms.append(("ru", self.beta, relative_uncertainty_loss(features, sigma, labels, head, class_weights, generator)))
        return terms
