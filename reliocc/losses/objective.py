"""The training objective of every online method, as one module (DDP wraps it whole).

    L_occ = a_ce CE_w + a_geo L_scal^geo + a_sem L_scal^sem      (weights from ``train.occupancy_loss``)

    baseline, mcd   L = L_occ                                  (mcd: with its dropout active)
    reliocc         L = L_occ + alpha L_au + beta L_ru         (reliocc_abs: beta = 0, reliocc_rel: alpha = 0)
    hau             L = L_occ + weight L_hau
    dul             L = L_occ + weight CE_w(head(v + sigma eps)) + kl_weight KL

See ``reliocc.losses.occupancy`` for the L_occ terms; each method's own terms are its
``losses`` (``reliocc.methods``), added in order with their weights. The uncertainty terms use
the same class weights as CE_w so that they do not undo its class balancing. Every term is
computed on the valid voxels (label != 255) of the batch, pooled.
"""

from __future__ import annotations

import torch
from torch import nn

from reliocc.errors import ConfigError
from reliocc.losses.occupancy import gather_voxels, occupancy_loss, valid_voxels
from reliocc.losses.weights import OccupancyLossWeights

OCCUPANCY_TERMS = ("ce", "geo_scal", "sem_scal")


def loss_terms(method) -> tuple[str, ...]:
    """Names of the logged terms of ``method`` (a ``reliocc.methods`` method), in CSV column order (the total is ``loss``)."""
    return OCCUPANCY_TERMS + tuple(method.loss_terms())


class Objective(nn.Module):
    """``forward(batch, generator) -> (total loss, {term: detached scalar})`` for ``model``.

    Args:
        model: an ``OccupancyNet`` (its ``method`` gives the terms beside L_occ).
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
        self.method = model.method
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
        if self.method.has_sigma:
            features = gather_voxels(out.features, mask)
            sigma = self.model.uncertainty(features)  # (N, 1) or (N, D)
            for name, weight, value in self.method.losses(logits=logits, labels=labels, features=features, sigma=sigma,
                                                          head=self.model.head, class_weights=w, generator=generator):
                terms[name] = value
                total = total + weight * value
        return total, {name: terms[name].detach() for name in self.terms}
