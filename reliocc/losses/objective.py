"""The training objective of each online method, as one module (DDP wraps it whole).

    L_occ = a_ce CE_w + a_geo L_scal^geo + a_sem L_scal^sem      (weights from ``train.occupancy_loss``)

    baseline, mcd   L = L_occ                                  (mcd: with its dropout active)
    reliocc         L = L_occ + alpha L_au + beta L_ru         (reliocc_abs: beta = 0, reliocc_rel: alpha = 0)
    hau             L = L_occ + weight L_hau
    dul             L = L_occ + weight CE_w(head(v + sigma eps)) + kl_weight KL

See ``reliocc.losses.occupancy`` for the L_occ terms. The uncertainty terms use
the same class weights as CE_w so that they do not undo its class balancing. Every term is
computed on the valid voxels (label != 255) of the batch, pooled.
"""

from __future__ import annotations

import torch
from torch import nn

from reliocc.engine.settings import OccupancyLossWeights
from reliocc.errors import ConfigError
from reliocc.losses.occupancy import gather_voxels, occupancy_loss, valid_voxels, weighted_cross_entropy
from reliocc.losses.uncertainty import (
    absolute_uncertainty_loss,
    gaussian_kl,
    hau_loss,
    relative_uncertainty_loss,
    standard_normal_like,
)
from reliocc.models.config import DULMethod, HAUMethod, Method, ReliOccMethod

OCCUPANCY_TERMS = ("ce", "geo_scal", "sem_scal")


def loss_terms(method: Method) -> tuple[str, ...]:
    """Names of the logged terms of ``method``, in CSV column order (the total is ``loss``)."""
    if isinstance(method, ReliOccMethod):
        extra = (("au",) if method.alpha > 0 else ()) + (("ru",) if method.beta > 0 else ())
    elif isinstance(method, HAUMethod):
        extra = ("hau",)
    elif isinstance(method, DULMethod):
        extra = ("dul_ce", "kl")
    else:
        extra = ()
    return OCCUPANCY_TERMS + extra


class Objective(nn.Module):
    """``forward(batch, generator) -> (total loss, {term: detached scalar})`` for ``model``.

    Args:
        model: an ``OccupancyNet`` (its ``method`` selects the terms).
        class_weights: (C,) weights of CE_w and the uncertainty terms, or None for uniform.
        occupancy_weights: weights of L_occ's terms (None: all 1, MonoScene's).
    """

    def __init__(
        self, model: nn.Module, class_weights: torch.Tensor | None, occupancy_weights: OccupancyLossWeights | None = None
    ) -> None:
        super().__init__()
        w = occupancy_weights or OccupancyLossWeights(ce=1.0, geo_scal=1.0, sem_scal=1.0)
        self.occupancy_weights = {name: float(getattr(w, name)) for name in OCCUPANCY_TERMS}
        self.model = model
        self.method: Method = model.method
        if class_weights is not None:
            class_weights = torch.as_tensor(class_weights, dtype=torch.float32)
            if class_weights.shape != (model.num_classes,):
                raise ConfigError(f"class weights must have shape ({model.num_classes},), got {tuple(class_weights.shape)}")
        self.register_buffer("class_weights", class_weights, persistent=False)
        self.terms = loss_terms(self.method)

    def forward(self, batch, generator: torch.Generator) -> tuple[torch.Tensor, dict[str, torch.Tensor]]:
        out = self.model(batch, generator=generator, with_sigma=False)
        logits, labels, mask = valid_voxels(out.logits, batch.labels)
        w = self.class_weights
        terms = occupancy_loss(logits, labels, w)
        total = sum(self.occupancy_weights[name] * terms[name] for name in OCCUPANCY_TERMS)
        method = self.method
        if isinstance(method, (ReliOccMethod, HAUMethod, DULMethod)):
            features = gather_voxels(out.features, mask)
            sigma = self.model.uncertainty(features)  # (N, 1) or (N, D)
            if isinstance(method, ReliOccMethod):
                if method.alpha > 0:
                    terms["au"] = absolute_uncertainty_loss(logits, sigma, labels, w, generator)
                    total = total + method.alpha * terms["au"]
                if method.beta > 0:
                    terms["ru"] = relative_uncertainty_loss(features, sigma, labels, self.model.head, w, generator)
                    total = total + method.beta * terms["ru"]
            elif isinstance(method, HAUMethod):
                terms["hau"] = hau_loss(logits, sigma, labels, w, method.samples, generator)
                total = total + method.weight * terms["hau"]
            else:
                noisy = features + sigma * standard_normal_like(features, generator)
                terms["dul_ce"] = weighted_cross_entropy(self.model.head(noisy), labels, w)
                terms["kl"] = gaussian_kl(features, sigma)
                total = total + method.weight * terms["dul_ce"] + method.kl_weight * terms["kl"]
        return total, {name: terms[name].detach() for name in self.terms}
