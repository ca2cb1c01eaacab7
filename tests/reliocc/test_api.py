"""reliocc.api: the public surface a foreign network uses (losses, calibrator, metrics), on plain tensors."""

from __future__ import annotations

from pathlib import Path

import pytest
import torch
from torch import nn

from reliocc import api
from reliocc.errors import ConfigError
from reliocc.losses.uncertainty import absolute_uncertainty_loss, relative_uncertainty_loss

ROOT = Path(__file__).resolve().parents[2]


def test_every_public_name_exists_and_is_documented() -> None:
    doc = (ROOT / "docs" / "api.md").read_text()
    for name in api.__all__:
        assert hasattr(api, name), name
        assert f"`{name}" in doc, f"docs/api.md does not document {name}"


def test_voxelwise_head_matches_the_volume_head_and_refuses_neighbourhoods() -> None:
    g = torch.Generator().manual_seed(0)
    conv = nn.Conv3d(6, 20, 1)
    with torch.no_grad():
        conv.weight.copy_(torch.randn(conv.weight.shape, generator=g))
        conv.bias.copy_(torch.randn(conv.bias.shape, generator=g))
    volume = torch.randn(2, 6, 3, 4, 5, generator=g)
    expected = conv(volume).permute(0, 2, 3, 4, 1).reshape(-1, 20)
    rows = volume.permute(0, 2, 3, 4, 1).reshape(-1, 6)
    torch.testing.assert_close(api.VoxelwiseHead(conv)(rows), expected)
    linear = nn.Linear(6, 20)
    torch.testing.assert_close(api.VoxelwiseHead(linear)(rows), linear(rows))
    with pytest.raises(ConfigError, match="1x1x1"):
        api.VoxelwiseHead(nn.Sequential(nn.Conv3d(6, 6, 3, padding=1), conv))


def _batch(seed: int = 1):
    g = torch.Generator().manual_seed(seed)
    features = torch.randn(2, 6, 4, 4, 2, generator=g, requires_grad=True)
    head = nn.Conv3d(6, 20, 1)
    logits = head(features)
    labels = torch.randint(0, 20, (2, 4, 4, 2), generator=g)
    labels[0, 0] = 255
    return features, head, logits, labels


def test_reliocc_losses_are_the_papers_terms_on_valid_voxels() -> None:
    features, head, logits, labels = _batch()
    sigma_head = api.SigmaHead(6, hidden=8)
    total, terms = api.reliocc_losses(logits, features, labels, sigma_head, api.VoxelwiseHead(head),
                                      torch.Generator().manual_seed(7))
    valid = labels.reshape(-1) != 255
    z = logits.permute(0, 2, 3, 4, 1).reshape(-1, 20)[valid]
    v = features.permute(0, 2, 3, 4, 1).reshape(-1, 6)[valid]
    y = labels.reshape(-1)[valid]
    g = torch.Generator().manual_seed(7)
    sigma = sigma_head(v)
    au = absolute_uncertainty_loss(z, sigma, y, None, g)
    ru = relative_uncertainty_loss(v, sigma.reshape(-1), y, api.VoxelwiseHead(head), None, g)
    torch.testing.assert_close(total, api.PAPER_ALPHA * au + api.PAPER_BETA * ru)
    assert (api.PAPER_ALPHA, api.PAPER_BETA) == (4.0, 6.0)
    total.backward()
    assert features.grad is not None and all(p.grad is not None for p in sigma_head.parameters())
    assert set(terms) == {"au", "ru", "sigma_mean"}
    with pytest.raises(ConfigError, match="one grid"):
        api.reliocc_losses(logits, features, labels[:, :2], sigma_head, api.VoxelwiseHead(head), g)


def test_voxel_outputs_keep_valid_voxels_and_the_unfitted_calibrator_is_softmax() -> None:
    features, head, logits, labels = _batch(2)
    parts = [api.voxel_outputs(logits, features, labels), api.voxel_outputs(logits[:1], features[:1], labels[:1])]
    both = api.concatenate_voxels(parts)
    n = int((labels != 255).sum()) + int((labels[:1] != 255).sum())
    assert len(both) == n and both.features.shape == (n, 6) and both.logits.shape == (n, 20)
    assert not both.logits.requires_grad and int(both.labels.max()) < 20
    calibrator = api.UncertaintyAwareCalibration(num_classes=20, feature_dim=6, config=api.PAPER_CALIBRATION)
    probs = api.calibrated_probabilities(calibrator, logits.detach(), features.detach(), chunk_voxels=7)
    torch.testing.assert_close(probs, torch.softmax(logits.detach(), 1))


def test_fitting_the_calibrator_repairs_an_overconfident_network() -> None:
    """Features that carry the class with noise; the 'network' is 6x too confident. ReliOcc-Cal on one
    half of the voxels lowers the ECE on the other half, as measured by OccupancyMetrics."""
    g = torch.Generator().manual_seed(3)
    n, d = 8000, 6
    labels = torch.randint(0, 20, (n,), generator=g)
    prototypes = torch.randn(20, d, generator=g)
    features = prototypes[labels] + 1.2 * torch.randn(n, d, generator=g)
    head = nn.Linear(d, 20)
    with torch.no_grad():
        head.weight.copy_(6.0 * prototypes)
        head.bias.copy_(-3.0 * (prototypes ** 2).sum(1))
    logits = head(features).detach()
    as_volume = lambda t: t.t().reshape(1, t.shape[1], -1, 1, 1)  # noqa: E731 - (N, K) rows -> (1, K, N, 1, 1)
    fit, test = slice(0, n // 2), slice(n // 2, n)
    outputs = api.voxel_outputs(as_volume(logits[fit]), as_volume(features[fit]), labels[fit].reshape(1, -1, 1, 1))
    calibrator, report = api.fit_reliocc_calibration(outputs, api.VoxelwiseHead(head),
                                                     generator=api.torch_generator(0, "test", "api"), epochs=10,
                                                     batch_size=256, lr=3e-2)
    assert report.steps == 10 * 16 and report.voxels == n // 2
    before, after = api.OccupancyMetrics(prr_bins=1000), api.OccupancyMetrics(prr_bins=1000)
    y = labels[test].reshape(1, -1, 1, 1)
    before.update(torch.softmax(as_volume(logits[test]), 1), y)
    after.update(api.calibrated_probabilities(calibrator, as_volume(logits[test]), as_volume(features[test])), y)
    ece_before, ece_after = before.compute()["ece_sem"], after.compute()["ece_sem"]
    assert ece_before > 0.3 and ece_after < 0.2 * ece_before, (ece_before, ece_after)  # measured 0.51 -> 0.014
