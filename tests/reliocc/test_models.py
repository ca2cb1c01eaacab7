"""Networks: output shapes, finite gradients, lifting geometry, MC dropout, determinism of init."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

from reliocc.classes import NUM_CLASSES
from reliocc.errors import ConfigError
from reliocc.losses.objective import Objective
from reliocc.methods.registry import parse_method
from reliocc.models.config import parse_architecture
from reliocc.models.trivial import fit_prior, location_log_prior, voxel_class_counts
from reliocc.models.lifting import fuse_frames, positional_encoding, project_points, sample_features
from reliocc.models.uncertainty import generator_dropout

from tests.reliocc.fake_camera_batch import METHODS, small_model, GRID, IMAGE_H, IMAGE_W, SMALL_ARCH, TR, kitti_intrinsics, make_batch


@pytest.mark.parametrize("name", METHODS)
def test_output_shapes_and_finite_gradients(name: str) -> None:
    model = small_model(name, seed=1).train()
    batch = make_batch(2, 3)
    out = model(batch, generator=torch.Generator().manual_seed(0))
    x, y, z = GRID.shape
    assert out.logits.shape == (2, NUM_CLASSES, x, y, z)
    assert model.feature_dim == SMALL_ARCH["feature_dim"] + NUM_CLASSES  # learned channels + location prior
    assert out.features.shape == (2, model.feature_dim, x, y, z)
    if name in ("reliocc", "reliocc_abs", "reliocc_rel", "hau", "dul"):
        assert out.sigma is not None and out.sigma.shape == (2, 1, x, y, z) and bool((out.sigma > 0).all())
    else:
        assert out.sigma is None
    loss, terms = Objective(model, torch.rand(NUM_CLASSES) + 0.5)(batch, torch.Generator().manual_seed(0))
    assert torch.isfinite(loss) and all(torch.isfinite(v) for v in terms.values())
    loss.backward()
    grads = {n: p.grad for n, p in model.named_parameters()}
    missing = [n for n, g in grads.items() if g is None]
    assert not missing, f"parameters without gradient: {missing}"
    assert all(bool(torch.isfinite(g).all()) for g in grads.values())
    assert model.head.weight.grad.abs().sum() > 0 and model.encoder.stages[0][0][0].weight.grad.abs().sum() > 0


def test_head_is_linear_on_features() -> None:
    model = small_model("baseline").eval()
    out = model(make_batch(1, 2))
    flat_features = out.features.movedim(1, -1).reshape(-1, out.features.shape[1])
    flat_logits = out.logits.movedim(1, -1).reshape(-1, NUM_CLASSES)
    torch.testing.assert_close(model.head(flat_features), flat_logits, rtol=1e-5, atol=1e-5)


def test_init_is_seeded_and_leaves_global_rng_alone() -> None:
    state = torch.get_rng_state()
    a = small_model("reliocc", seed=3).state_dict()
    b = small_model("reliocc", seed=3).state_dict()
    c = small_model("reliocc", seed=4).state_dict()
    assert all(torch.equal(a[k], b[k]) for k in a)
    assert any(not torch.equal(a[k], c[k]) for k in a)
    assert torch.equal(state, torch.get_rng_state())
    model = small_model("mcd").train()
    before = torch.get_rng_state()
    model(make_batch(1, 2), generator=torch.Generator().manual_seed(0))
    assert torch.equal(before, torch.get_rng_state())


def test_history_frames_get_no_gradient_unless_asked() -> None:
    for history_grad in (False, True):
        model = small_model("baseline", arch={**SMALL_ARCH, "history_grad": history_grad}).train()
        batch = make_batch(1, 3)
        images = batch.images.clone().requires_grad_(True)
        out = model(dataclasses.replace(batch, images=images))
        out.logits.sum().backward()
        past = images.grad[:, :-1].abs().sum()
        assert images.grad[:, -1].abs().sum() > 0
        assert (past > 0) == history_grad


def test_projection_matches_naive_pinhole() -> None:
    K = kitti_intrinsics()
    points = torch.tensor([[10.0, 0.0, 0.0], [20.0, 3.0, 1.0], [5.0, -20.0, 0.0], [-3.0, 0.0, 0.0]])
    v2c = torch.stack([TR, TR]).unsqueeze(0)
    grid, visible, depth = project_points(points, K[None], v2c, (IMAGE_W, IMAGE_H), 0.5)
    for n, p in enumerate(points.tolist()):
        cam = (TR @ torch.tensor([*p, 1.0]))[:3]
        u, v = (K @ cam)[:2] / cam[2]
        inside = cam[2] > 0.5 and -0.5 <= u <= IMAGE_W - 0.5 and -0.5 <= v <= IMAGE_H - 0.5
        assert bool(visible[0, 0, n]) == bool(inside)
        assert math.isclose(float(depth[0, 0, n]), float(cam[2]), abs_tol=1e-5)
        if inside:
            assert math.isclose(float(grid[0, 0, n, 0]), (u + 0.5) / IMAGE_W * 2 - 1, abs_tol=1e-5)
            assert math.isclose(float(grid[0, 0, n, 1]), (v + 0.5) / IMAGE_H * 2 - 1, abs_tol=1e-5)
    assert bool(visible[0, 0, 0]) and not bool(visible[0, 0, 2]) and not bool(visible[0, 0, 3])


@pytest.mark.parametrize("stride", [1, 4])
def test_sampling_reads_the_projected_pixel(stride: int) -> None:
    # A feature map equal to the pixel column u (in full-image pixels) at every stride.
    h, w = IMAGE_H // stride, IMAGE_W // stride
    cols = (torch.arange(w, dtype=torch.float32) + 0.5) * stride - 0.5
    fmap = cols.expand(h, w)[None, None]
    u = torch.tensor([10.0, 40.3, 61.7])
    grid = torch.stack([(u + 0.5) / IMAGE_W * 2 - 1, torch.zeros(3)], dim=-1)[None]
    torch.testing.assert_close(sample_features(fmap, grid)[0, 0], u, atol=1e-4, rtol=0)


def test_fusion_matches_naive_masked_pooling() -> None:
    g = torch.Generator().manual_seed(0)
    visible = torch.rand(2, 4, 7, generator=g) > 0.4
    visible[:, :, 0] = False  # a voxel no frame sees
    samples = torch.rand(2, 4, 3, 7, generator=g) * visible[:, :, None]
    fused = fuse_frames(samples, visible, "mean_max_var")
    for b in range(2):
        for n in range(7):
            seen = visible[b, :, n]
            if seen.any():
                values = samples[b, seen, :, n]
                mean, peak, var = values.mean(0), values.max(0).values, values.var(0, unbiased=False)
            else:
                mean = peak = var = torch.zeros(3)
            torch.testing.assert_close(fused[b, :3, n], mean)
            torch.testing.assert_close(fused[b, 3:6, n], peak)
            torch.testing.assert_close(fused[b, 6:9, n], var, atol=1e-6, rtol=1e-5)
            assert math.isclose(float(fused[b, 9, n]), float(seen.float().mean()), abs_tol=1e-6)
    torch.testing.assert_close(fuse_frames(samples, visible, "mean_max"), torch.cat([fused[:, :6], fused[:, 9:]], 1))
    assert fuse_frames(samples, visible, "mean").shape == (2, 4, 7)


def test_positional_encoding_spans_the_grid() -> None:
    centres = torch.from_numpy(GRID.centres().reshape(-1, 3))
    enc = positional_encoding(centres, GRID.origin, GRID.extent)
    assert enc.shape == (4, GRID.num_voxels)
    assert float(enc[:3].min()) > -1 and float(enc[:3].max()) < 1


def test_mc_dropout_running_mean_equals_naive_mean() -> None:
    model = small_model("mcd").eval()
    batch = make_batch(1, 2)
    k = 5
    mean = model.mc_probabilities(batch, samples=k, generator=torch.Generator().manual_seed(7))
    g = torch.Generator().manual_seed(7)
    with torch.no_grad():
        naive = torch.stack([torch.softmax(model(batch, generator=g, sample=True).logits, 1) for _ in range(k)]).mean(0)
        plain = torch.softmax(model(batch).logits, 1)
    torch.testing.assert_close(mean, naive, rtol=1e-5, atol=1e-6)
    torch.testing.assert_close(mean.sum(1), torch.ones_like(mean[:, 0]), atol=1e-5, rtol=0)
    assert not torch.allclose(mean, plain)  # dropout really was active
    with torch.no_grad():  # in eval mode without `sample`, dropout is off: deterministic
        torch.testing.assert_close(model(batch).logits, model(batch).logits, rtol=0, atol=0)
    with pytest.raises(ConfigError, match="no dropout"):
        small_model("baseline").mc_probabilities(batch, samples=2, generator=g)


def test_mc_passes_restricted_to_some_voxels() -> None:
    model = small_model("mcd").eval()
    batch = make_batch(1, 2)
    everywhere = torch.ones(1, *GRID.shape, dtype=torch.bool)
    a = model.mc_probabilities(batch, samples=3, generator=torch.Generator().manual_seed(1))
    b = model.mc_probabilities(batch, samples=3, generator=torch.Generator().manual_seed(1), voxels=everywhere)
    torch.testing.assert_close(a, b, rtol=1e-6, atol=1e-7)
    some = batch.labels != 255
    c = model.mc_probabilities(batch, samples=3, generator=torch.Generator().manual_seed(1), voxels=some)
    with torch.no_grad():
        plain = torch.softmax(model(batch).logits, 1)
    torch.testing.assert_close(c.movedim(1, -1)[~some], plain.movedim(1, -1)[~some], rtol=0, atol=0)
    assert not torch.allclose(c.movedim(1, -1)[some], plain.movedim(1, -1)[some])
    torch.testing.assert_close(c.sum(1), torch.ones_like(c[:, 0]), atol=1e-5, rtol=0)


def test_generator_dropout_rate_and_scale() -> None:
    x = torch.ones(200_000)
    y = generator_dropout(x, 0.25, torch.Generator().manual_seed(0))
    assert abs(float((y == 0).float().mean()) - 0.25) < 0.01
    assert torch.allclose(y[y != 0], torch.full_like(y[y != 0], 1 / 0.75))
    torch.testing.assert_close(y, generator_dropout(x, 0.25, torch.Generator().manual_seed(0)), rtol=0, atol=0)
    with pytest.raises(ConfigError, match="generator"):
        generator_dropout(x, 0.25, None)


def test_dropout_model_needs_a_generator_in_training() -> None:
    model = small_model("mcd").train()
    with pytest.raises(ConfigError, match="generator"):
        model(make_batch(1, 2))


@pytest.mark.parametrize(
    "change, match",
    [
        ({"fusion": "median"}, "fusion"),
        ({"encoder_channels": [8]}, "encoder_channels"),
        ({"bev_channels": 6}, "norm_groups"),
        ({"feature_dim": 0}, "feature_dim"),
        ({"typo_key": 1}, "typo_key: unknown key"),
    ],
)
def test_bad_architecture_is_named(change: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        parse_architecture({**SMALL_ARCH, **change})


def test_missing_architecture_key_is_named() -> None:
    arch = dict(SMALL_ARCH)
    del arch["fusion"]
    with pytest.raises(ConfigError, match="models.architecture.fusion: missing key"):
        parse_architecture(arch)


@pytest.mark.parametrize(
    "values, match",
    [
        ({"method": "nope"}, "models.online.x.*'baseline', 'reliocc'"),
        ({**METHODS["reliocc"], "alpha": -1.0}, "alpha must be >= 0"),
        ({**METHODS["mcd"], "dropout": 1.5}, "dropout"),
        ({**METHODS["hau"], "samples": 0}, "samples"),
        ({**METHODS["dul"], "kl": 0.1}, "models.online.x.dul.kl: unknown key"),
        ({"method": "reliocc", "alpha": 4.0, "beta": 6.0}, "sigma_hidden: missing key"),
    ],
)
def test_bad_method_settings_are_named(values: dict, match: str) -> None:
    with pytest.raises(ConfigError, match=match):
        parse_method("x", values)


def test_location_prior_network_starts_as_the_prior() -> None:
    labels = [make_batch(1, 1, seed=0, ignore_fraction=0.0).labels[0]] * 6  # a peaked prior
    log_prior = location_log_prior(voxel_class_counts(labels, GRID, NUM_CLASSES))
    model = small_model("reliocc").eval()
    model.set_location_prior(log_prior)
    with torch.no_grad():
        out = model(make_batch(1, 2))
    agree = (out.logits.argmax(1)[0] == log_prior.argmax(0)).float().mean()
    assert agree > 0.99  # the head reads the prior channels as the identity; learned ones start small
    torch.testing.assert_close(out.features[0, SMALL_ARCH["feature_dim"]:], log_prior)  # v = [learned, prior]
    with pytest.raises(ConfigError, match="shape"):
        model.set_location_prior(log_prior[:3])
    with pytest.raises(ConfigError, match="no location prior"):
        small_model("baseline", arch={**SMALL_ARCH, "location_prior": False}).set_location_prior(log_prior)
    state = model.state_dict()
    assert torch.equal(state["location_log_prior"].reshape(log_prior.shape), log_prior)  # saved with the weights


def test_trivial_predictors() -> None:
    batch = make_batch(2, 2)
    empty = small_model("empty")(batch)
    probs = torch.softmax(empty.logits, 1)
    assert bool((probs[:, 0] == 1).all())
    labels = [make_batch(1, 1, seed=s).labels[0] for s in range(6)]
    prior = fit_prior(labels, GRID, NUM_CLASSES)
    out = prior(batch)
    probs = torch.softmax(out.logits, 1)
    torch.testing.assert_close(probs.sum(1), torch.ones_like(probs[:, 0]))
    # argmax = most frequent valid class per voxel (ties -> lowest id), checked naively
    stack = torch.stack(labels).reshape(6, -1).numpy()
    pred = probs[0].argmax(0).reshape(-1).numpy()
    for n in range(stack.shape[1]):
        values = stack[:, n][stack[:, n] != 255]
        expected = np.bincount(values, minlength=NUM_CLASSES).argmax() if values.size else 0
        assert pred[n] == expected
