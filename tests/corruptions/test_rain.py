"""Rain: the veil against a naive reference, streaks behind near objects, per-frame streaks."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest

import corruptions
from corruptions.rain import extinction_per_m, streak_layers
from tests.corruptions.conftest import level


def without_streaks(condition: str) -> corruptions.RainSeverity:
    """The rain veil alone: no streaks, no sensor noise."""
    return dataclasses.replace(level(condition)[2], streak_density=0.0, sensor_noise=False)


@pytest.mark.parametrize("severity", ["weak", "strong"])
def test_veil_matches_naive_reference(severity, street) -> None:
    frames, depth, k = street
    tab = without_streaks(f"rain-{severity}")
    out, record = corruptions.corrupt(frames[:1], "rain", severity, tab, seed=0, sequence="08", depth=depth[:1])
    p = record.sequence_params
    assert p.beta_per_m == pytest.approx(0.312 * tab.rain_rate_mm_h**0.67 / 1000)
    x = frames[0].astype(np.float64)
    t = np.where(np.isfinite(depth[0]), np.exp(-p.beta_per_m * np.where(np.isfinite(depth[0]), depth[0], 0)), 0.0)[..., None]
    air = 255 * p.airlight
    ref = (p.illumination * x * t + air * (1 - t)) * (1 - p.lens_haze) + air * p.lens_haze
    assert np.abs(out[0] - ref).max() <= 0.51 + 1e-3
    sky = ~np.isfinite(depth[0])
    assert np.abs(out[0][sky].astype(float) - air).max() <= 0.51  # overcast sky: the veil grey
    assert out[0][sky].mean() < frames[0][sky].mean()  # darker than the clear sky


def test_streaks_are_hidden_behind_near_objects() -> None:
    tab = dataclasses.replace(level("rain-strong")[2], streak_density=20000.0, blur_sigma=0.0, lens_haze=0.0)
    frames = np.full((1, 60, 80, 3), 20, np.uint8)
    depth = np.full((1, 60, 80), np.inf, np.float32)
    depth[0, :, :40] = 0.5  # a wall nearer than every streak layer
    out, _ = corruptions.corrupt(frames, "rain", "test", tab, seed=0, sequence="08", depth=depth)
    veil_only, _ = corruptions.corrupt(frames, "rain", "test", dataclasses.replace(tab, streak_density=0.0), seed=0, sequence="08", depth=depth)
    assert np.array_equal(out[0, :, :40], veil_only[0, :, :40])
    assert (out[0, :, 40:] != veil_only[0, :, 40:]).any()


def test_streaks_move_between_frames_the_veil_and_angle_stay() -> None:
    name, sev, tab = level("rain-strong")
    record = corruptions.sample(name, sev, tab, seed=0, sequence="08", frames=[0, 1])
    seeds = [fp.streak_seed for fp in record.frame_params]
    assert seeds[0] != seeds[1]
    a, b = (streak_layers(record.sequence_params, s, 100, 300) for s in seeds)
    assert not np.array_equal(a[-1].cols, b[-1].cols)
    assert abs(record.sequence_params.angle_rad) <= np.radians(tab.angle_deg)
    later = corruptions.sample(name, sev, tab, seed=0, sequence="08", frames=[7])
    assert later.sequence_params == record.sequence_params


def test_streak_geometry_follows_density_angle_and_layers() -> None:
    name, sev, tab = level("rain-strong")
    p = corruptions.sample(name, sev, tab, seed=0, sequence="08", frames=[0]).sequence_params
    p = dataclasses.replace(p, angle_rad=0.0)
    layers = streak_layers(p, 123, 200, 400)
    assert [layer.distance_m for layer in layers] == sorted(tab.layer_distances_m, reverse=True)
    assert layers[-1].alpha == pytest.approx(tab.streak_alpha)  # nearest layer, full opacity
    for layer in layers:
        assert (layer.rows >= 0).all() and (layer.rows < 200).all() and (layer.cols >= 0).all() and (layer.cols < 400).all()
    # equal streak counts per layer; near streaks are longer (d0 / d), so they cover more pixels
    far, near = layers[0], layers[-1]
    assert near.rows.size > 2 * far.rows.size
    total = tab.streak_density * 200 * 400 / 1e6
    columns = [len(np.unique(layer.cols)) for layer in layers]  # vertical fall: ~one column per streak
    assert all(c <= total / len(layers) + 1 for c in columns)


def test_rain_rate_sets_the_extinction() -> None:
    assert extinction_per_m(10.0) < extinction_per_m(50.0)
    assert extinction_per_m(0.0) == 0.0
