"""Uncertainty losses of the online methods: ReliOcc's L_au and L_ru, HAU, and DUL's KL.

All functions take valid voxels flattened over the batch (features (N, D), logits (N, C),
sigma (N,) > 0, labels (N,) in 0..C-1) and draw their noise and pairings from the caller's
``torch.Generator`` (on the tensors' device), never from the global RNG.

ReliOcc (paper section 4):

    L_au = CE_w(z + sigma * eps, y),          eps ~ N(0, I_C)   (one sample per voxel and step)
    L_ru = sum_i w_i * H(t_i, softmax(W v_mix,i + b)) / sum_i w_i,   j = pi(i) a random permutation
           lambda_i = sigma_i / (sigma_i + sigma_j),  v_mix,i = lambda_i v_i + (1 - lambda_i) v_j
           t_i = (onehot(y_i) + onehot(y_j)) / 2,     w_i = (w[y_i] + w[y_j]) / 2

H(t, p) = -sum_c t_c log p_c. The paper's target is onehot(y_i) + onehot(y_j), "not weighted by
lambda"; we halve it so it sums to 1 (L_ru is then on the scale of one cross entropy, and beta
keeps the meaning of a loss weight). The more uncertain voxel of a pair gets the larger share
lambda of the mix.

HAU (Kendall & Gal 2017, classification form with a scalar sigma per voxel):

    L_hau = -sum_i w[y_i] log( (1/T) sum_t softmax(z_i + sigma_i eps_t)[y_i] ) / sum_i w[y_i]

DUL (Chang et al. 2020): v_hat = v + sigma * eps with a per-dimension sigma, and

    KL(N(v, sigma^2) || N(0, I)) = mean over voxels and dimensions of 0.5 (sigma^2 + v^2 - log sigma^2 - 1).
"""

from __future__ import annotations

import math

import torch
import torch.nn.functional as F
from torch import nn

from reliocc.errors import ConfigError
from reliocc.losses.occupancy import weighted_cross_entropy


def standard_normal_like(x: torch.Tensor, generator: torch.Generator) -> torch.Tensor:
    """N(0, 1) noise of ``x``'s shape and dtype on ``x``'s device, drawn from ``generator`` (on its own device)."""
    return torch.randn(x.shape, generator=generator, device=generator.device, dtype=x.dtype).to(x.device)


def random_partners(n: int, generator: torch.Generator, device: torch.device) -> torch.Tensor:
    """A random permutation j = pi(i) of ``n`` voxels (int64 on ``device``), drawn from ``generator``."""
    return torch.randperm(n, generator=generator, device=generator.device).to(device)


def _column(sigma: torch.Tensor, n: int) -> torch.Tensor:
    if sigma.numel() != n:
        raise ConfigError(f"sigma must hold one value per voxel ({n}), got shape {tuple(sigma.shape)}")
    return sigma.reshape(n, 1)


def absolute_uncertainty_loss(
    logits: torch.Tensor,
    sigma: torch.Tensor,
    labels: torch.Tensor,
    weights: torch.Tensor | None,
    generator: torch.Generator,
) -> torch.Tensor:
    """ReliOcc's L_au: weighted cross entropy of the sampled logits ``z + sigma * eps``.

    Args:
        logits: (N, C) completion logits z.
        sigma: (N,) or (N, 1) positive scalar uncertainty per voxel.
        labels: (N,) int64 classes.
        weights: (C,) class weights or None.
        generator: source of eps ~ N(0, I_C).
    """
    sampled = logits + _column(sigma, logits.shape[0]) * standard_normal_like(logits, generator)
    return weighted_cross_entropy(sampled, labels, weights)


def mix_pairs(features: torch.Tensor, sigma: torch.Tensor, partner: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """Uncertainty-weighted mix-up of each voxel with its partner.

    Args:
        features: (N, D) voxel features v.
        sigma: (N,) or (N, 1) positive uncertainties.
        partner: (N,) int64 index j = pi(i) of each voxel's partner.

    Returns:
        v_mix (N, D) = lambda v_i + (1 - lambda) v_j and lambda (N,) = sigma_i / (sigma_i + sigma_j).
    """
    n = features.shape[0]
    s = sigma.reshape(n)
    lam = s / (s + s[partner])
    mixed = lam[:, None] * features + (1.0 - lam[:, None]) * features[partner]
    return mixed, lam


def soft_cross_entropy(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Per-row ``-sum_c target_c log softmax(logits)_c``, shape (N,)."""
    return -(target * F.log_softmax(logits, dim=1)).sum(dim=1)


def relative_uncertainty_loss(
    features: torch.Tensor,
    sigma: torch.Tensor,
    labels: torch.Tensor,
    head: nn.Module,
    weights: torch.Tensor | None,
    generator: torch.Generator,
) -> torch.Tensor:
    """ReliOcc's L_ru on valid voxels: random pairs, sigma-weighted feature mix, two-hot target.

    Args:
        features: (N, D) voxel features v (gradients flow into v and sigma).
        sigma: (N,) positive uncertainties.
        labels: (N,) int64 classes.
        head: the shared completion head, (M, D) -> (M, C) logits.
        weights: (C,) class weights or None; a pair is weighted by the mean of its two class weights.
        generator: draws the random permutation that forms the pairs.
    """
    n = features.shape[0]
    if n == 0:
        return features.sum() * 0.0
    partner = random_partners(n, generator, features.device)
    mixed, _ = mix_pairs(features, sigma, partner)
    logits = head(mixed)
    num_classes = logits.shape[1]
    target = 0.5 * (F.one_hot(labels, num_classes) + F.one_hot(labels[partner], num_classes)).to(logits.dtype)
    per_pair = soft_cross_entropy(logits, target)
    if weights is None:
        return per_pair.mean()
    pair_weight = 0.5 * (weights[labels] + weights[labels[partner]])
    return (pair_weight * per_pair).sum() / pair_weight.sum()


def hau_loss(
    logits: torch.Tensor,
    sigma: torch.Tensor,
    labels: torch.Tensor,
    weights: torch.Tensor | None,
    samples: int,
    generator: torch.Generator,
) -> torch.Tensor:
    """Kendall's heteroscedastic classification loss ``-log mean_t softmax(z + sigma eps_t)[y]``.

    Computed stably as ``-(logsumexp_t log_softmax(z + sigma eps_t)[y] - log T)``; class-weighted
    mean over voxels like ``CE_w``.
    """
    if samples < 1:
        raise ConfigError(f"hau samples must be >= 1, got {samples}")
    n = logits.shape[0]
    if n == 0:
        return logits.sum() * 0.0
    s = _column(sigma, n)
    picked = []
    for _ in range(samples):
        sampled = logits + s * standard_normal_like(logits, generator)
        picked.append(F.log_softmax(sampled, dim=1).gather(1, labels[:, None])[:, 0])
    nll = -(torch.logsumexp(torch.stack(picked, dim=0), dim=0) - math.log(samples))
    if weights is None:
        return nll.mean()
    w = weights[labels]
    return (w * nll).sum() / w.sum()


def gaussian_kl(mean: torch.Tensor, sigma: torch.Tensor) -> torch.Tensor:
    """KL(N(mean, sigma^2) || N(0, 1)) averaged over all elements (DUL's regulariser)."""
    if mean.numel() == 0:
        return mean.sum() * 0.0
    var = sigma * sigma
    return 0.5 * (var + mean * mean - torch.log(var) - 1.0).mean()
