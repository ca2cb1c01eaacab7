"""Training losses: L_occ (weighted CE + scene-class affinity), ReliOcc's L_au / L_ru, HAU, DUL."""

from reliocc.losses.objective import Objective, loss_terms
from reliocc.losses.occupancy import class_weights, count_classes, geo_scal_loss, occupancy_loss, sem_scal_loss, valid_voxels, weighted_cross_entropy
from reliocc.losses.uncertainty import (
    absolute_uncertainty_loss,
    gaussian_kl,
    hau_loss,
    mix_pairs,
    relative_uncertainty_loss,
    soft_cross_entropy,
)

__all__ = [
    "Objective", "absolute_uncertainty_loss", "class_weights", "count_classes", "gaussian_kl", "geo_scal_loss", "hau_loss",
    "loss_terms", "mix_pairs", "occupancy_loss", "relative_uncertainty_loss", "sem_scal_loss",
    "soft_cross_entropy", "valid_voxels", "weighted_cross_entropy",
]
