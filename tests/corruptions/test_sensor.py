"""Sensor noise after the optics: the estimator's accuracy, the noise field, and the restored noise level."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
import torch

import corruptions
from corruptions import sensor, torch_ops
from tests.corruptions.conftest import level, quiet
from tests.corruptions.scene import street_scene


def noisy(clean: np.ndarray, sigma: float, seed: int) -> np.ndarray:
    """``clean`` (grey levels) plus N(0, sigma^2), rounded and clipped to uint8, as a camera writes it."""
    rng = np.random.Generator(np.random.PCG64(seed))
    return np.clip(np.rint(clean.astype(np.float64) + rng.normal(0.0, sigma, clean.shape)), 0, 255).astype(np.uint8)


def truth(sigma: float) -> float:
    """The noise level of such a frame: the Gaussian plus the rounding to integers (variance 1/12)."""
    return math.sqrt(sigma**2 + 1.0 / 12.0)


def relative_error(clean: np.ndarray, sigma: float, seeds: int = 6) -> float:
    """Mean over seeds and channels of estimate / truth - 1 (the bias; six draws, since the estimator reads
    about 64k pixels of a frame, so one draw scatters by about 1 %)."""
    estimates = [sensor.estimate_sigma(noisy(clean, sigma, s)).mean() for s in range(seeds)]
    return float(np.mean(estimates)) / truth(sigma) - 1.0


@pytest.mark.parametrize("sigma", [1.0, 2.0, 4.0, 8.0])
def test_estimator_on_pure_noise(sigma) -> None:
    flat = np.full((185, 610, 3), 128.0)
    assert abs(relative_error(flat, sigma)) < 0.02


# (sigma, bound on |estimate / truth - 1|), measured on this texture: +14 %, +6.7 %, +3.4 %, +0.3 %
TEXTURED_BOUNDS = [(1.0, 0.20), (2.0, 0.10), (4.0, 0.06), (8.0, 0.03)]


@pytest.mark.parametrize("sigma, bound", TEXTURED_BOUNDS)
def test_estimator_on_textured_frames(sigma, bound) -> None:
    """Known Gaussian noise added to a noise-free street with a surface grain of +-13 grey levels."""
    textured = street_scene(185, 610, noise_sigma=0.0, texture=0.1)[0]
    assert abs(relative_error(textured, sigma)) < bound
    plain = street_scene(185, 610, noise_sigma=0.0)[0]  # piecewise flat: edges only
    assert abs(relative_error(plain, sigma)) < 0.01


def test_estimator_skips_saturated_pixels_and_handles_blank_frames() -> None:
    clean = np.full((60, 80, 3), 128.0)
    clean[:, :40] = 0.0  # a black half: its noise was clipped away
    frame = noisy(clean, 4.0, 0)
    frame[:, :40] = 0
    assert sensor.estimate_sigma(frame) == pytest.approx([truth(4.0)] * 3, rel=0.08)
    assert (sensor.estimate_sigma(np.zeros((8, 8, 3), np.uint8)) == 0).all()
    assert (sensor.estimate_sigma(np.full((4, 4, 3), 77, np.uint8)) == 0).all()


def test_estimator_twins_agree(street) -> None:
    frames = street[0][:3]
    ours = np.stack([sensor.estimate_sigma(f) for f in frames]) / 255.0
    theirs = torch_ops.estimate_sigma(torch_ops.to_tensor(frames)).numpy()
    assert np.allclose(ours, theirs, rtol=1e-4, atol=1e-7)
    assert corruptions.estimate_sigma(frames[0]) == pytest.approx(255.0 * theirs[0], rel=1e-4)


def test_noise_field_is_keyed_unit_gaussian_and_pinned() -> None:
    a = sensor.standard_normal_field(12345, 185, 610)
    assert a.dtype == np.float32 and a.shape == (3, 185, 610)  # channel planes
    assert np.array_equal(a, sensor.standard_normal_field(12345, 185, 610))
    assert abs(float(a.mean())) < 0.01 and abs(float(a.std()) - 1.0) < 0.01
    b = sensor.standard_normal_field(12346, 185, 610)
    assert abs(float(np.corrcoef(a.ravel(), b.ravel())[0, 1])) < 0.01
    # the raw PCG64 stream and the quantile table only: these bytes must never change
    pinned = [-0.6336575746536255, -1.2434792518615723, -1.4349058866500854, -0.8677628040313721, -1.0043931007385254]
    assert sensor.standard_normal_field(12345, 2, 3).ravel()[:5].tolist() == pinned
    table = sensor.normal_table()
    assert table.size == 256 and table[0] == -table[-1] and abs(float(np.mean(table**2)) - 1.0) < 1e-12
    assert np.allclose(table, sensor.normal_quantiles(), rtol=0, atol=1e-15)  # the shipped table is the quantiles


def test_seeds_are_per_camera_and_per_frame() -> None:
    name, sev, table = level("fog-strong")
    rig = corruptions.sample_rig(name, sev, table, seed=0, sequence="08", frames=[3, 4])
    left, right = (r.frame_params for r in (rig["image_2"], rig["image_3"]))
    assert len({left[0].sensor_seed, left[1].sensor_seed, right[0].sensor_seed, right[1].sensor_seed}) == 4
    again = corruptions.sample(name, sev, table, seed=0, sequence="08", frames=[4], camera="image_3")
    assert again.frame_params[0] == right[1]  # the same draw in any window


@pytest.mark.parametrize("condition", ["fog-strong", "rain-strong", "sunlight-strong"])
def test_noise_level_is_restored_after_the_optics(condition) -> None:
    """A grey frame with sensor noise 4: the optics alone leave it cleaner; the sensor model gives 4 back."""
    frames = noisy(np.full((1, 120, 400, 3), 110.0), 4.0, 1)
    depth = np.full((1, 120, 400), 45.0, np.float32)
    name, sev, table = level(condition)
    if name == "rain":
        table = dataclasses.replace(table, streak_density=0.0)
    restored, _ = corruptions.corrupt(frames, name, sev, table, seed=0, sequence="08", depth=depth)
    optics, _ = corruptions.corrupt(frames, name, sev, dataclasses.replace(table, sensor_noise=False), seed=0, sequence="08", depth=depth)
    before, without, after = (float(sensor.estimate_sigma(x[0]).mean()) for x in (frames, optics, restored))
    assert without < 0.85 * before  # the optics attenuated the noise with the signal
    assert after == pytest.approx(before, rel=0.06)  # the sensor model restores it


def test_quantised_once_against_a_float64_reference(street) -> None:
    """fog + noise = round(x t + A (1 - t) + sigma sqrt(1 - t^2) z) with the record's field."""
    frames, depth, k = street
    out, record = corruptions.corrupt(frames[:1], *level("fog-strong"), seed=0, sequence="08", depth=depth[:1])
    p = record.sequence_params
    x = frames[0].astype(np.float64)
    t = np.exp(-p.beta_per_m * depth[0].astype(np.float64))[..., None]
    z = sensor.standard_normal_field(record.frame_params[0].sensor_seed, *frames.shape[1:3]).transpose(1, 2, 0).astype(np.float64)
    sigma = sensor.estimate_sigma(frames[0])
    ref = np.clip(x * t + 255.0 * p.airlight * (1 - t) + sigma * np.sqrt(1 - t**2) * z, 0, 255)
    assert np.abs(out[0] - ref).max() <= 0.5 + 1e-2


def test_noise_free_frames_and_disabled_noise_add_nothing(street) -> None:
    frames, depth, k = street
    flat = np.full((2, 32, 48, 3), 90, np.uint8)  # estimated noise 0: nothing to restore
    for condition in ("fog-strong", "rain-weak", "sunlight-strong"):
        name, sev, table = level(condition)
        with_model, _ = corruptions.corrupt(flat, name, sev, table, seed=0, sequence="08")
        without, _ = corruptions.corrupt(flat, *quiet(condition), seed=0, sequence="08")
        assert np.array_equal(with_model, without), condition
    with_model, _ = corruptions.corrupt(frames, *level("fog-strong"), seed=0, sequence="08", depth=depth)
    without, _ = corruptions.corrupt(frames, *quiet("fog-strong"), seed=0, sequence="08", depth=depth)
    assert not np.array_equal(with_model, without)


def test_the_kornia_backend_adds_the_same_field(street) -> None:
    """The noise is drawn by numpy in both backends: the torch output minus the optics is that field."""
    frames, depth, k = street
    name, sev, table = level("fog-strong")
    record = corruptions.sample(name, sev, table, seed=0, sequence="08", frames=[0])
    optics = dataclasses.replace(record, sequence_params=dataclasses.replace(record.sequence_params, sensor_noise=False))
    x = torch_ops.to_tensor(frames[:1]).double()  # float64: the difference is the noise alone
    d = torch.from_numpy(depth[:1])
    added = (corruptions.apply_torch(x, record, depth=d) - corruptions.apply_torch(x, optics, depth=d))[0].permute(1, 2, 0)
    t = np.exp(-record.sequence_params.beta_per_m * depth[0].astype(np.float64))[..., None]
    z = sensor.standard_normal_field(record.frame_params[0].sensor_seed, *frames.shape[1:3]).transpose(1, 2, 0)
    expected = sensor.estimate_sigma(frames[0]) / 255.0 * np.sqrt(1 - t**2) * z
    inside = (x[0].permute(1, 2, 0).numpy() * t + record.sequence_params.airlight * (1 - t) + expected)
    inside = (inside > 0.02) & (inside < 0.98)  # away from the clamp to [0, 1]
    assert np.allclose(added.numpy()[inside], expected[inside], atol=2e-5)
