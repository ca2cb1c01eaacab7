"""Snow: the veil against a naive reference, flakes behind near objects, flake size and blur by depth."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest

import corruptions
from corruptions.snow import flake_layers, flake_mask, flake_sprite
from tests.corruptions.conftest import level


def without_flakes(condition: str, **changes) -> corruptions.SnowSeverity:
    """The snow veil alone: no flakes, no sensor noise."""
    return dataclasses.replace(level(condition)[2], flake_density=0.0, sensor_noise=False, **changes)


def snow_params(condition: str = "snow-strong", **changes) -> corruptions.snow.SnowParams:
    name, sev, tab = level(condition)
    p = corruptions.sample(name, sev, tab, seed=0, sequence="08", frames=[0]).sequence_params
    return dataclasses.replace(p, **changes)


@pytest.mark.parametrize("severity", ["weak", "strong"])
def test_veil_matches_naive_reference(severity, street) -> None:
    """Flakes off: ``(c x + A (1 - c)) t + A (1 - t)``, t = exp(-3 l / V), within the final rounding."""
    frames, depth, k = street
    tab = without_flakes(f"snow-{severity}")
    out, record = corruptions.corrupt(frames[:1], "snow", severity, tab, seed=0, sequence="08", depth=depth[:1])
    p = record.sequence_params
    assert p.beta_per_m == pytest.approx(3.0 / tab.visibility_m)
    x = frames[0].astype(np.float64)
    finite = np.isfinite(depth[0])
    t = np.where(finite, np.exp(-p.beta_per_m * np.where(finite, depth[0], 0.0)), 0.0)[..., None]
    air = 255 * p.airlight
    ref = (p.contrast * x + air * (1 - p.contrast)) * t + air * (1 - t)
    assert np.abs(out[0] - ref).max() <= 0.51 + 1e-3
    assert np.abs(out[0][~finite].astype(float) - air).max() <= 0.51  # the sky becomes the bright veil


def test_strong_snow_has_less_visibility_a_brighter_veil_and_more_flakes() -> None:
    weak, strong = (level(f"snow-{s}")[2] for s in ("weak", "strong"))
    assert strong.visibility_m < weak.visibility_m and min(strong.airlight) >= min(weak.airlight)
    assert strong.contrast < weak.contrast and strong.flake_density > weak.flake_density
    masks = {}
    for severity in ("weak", "strong"):
        p = snow_params(f"snow-{severity}")
        masks[severity] = flake_mask(p, corruptions.snow.SnowFrameParams(flake_seed=5, sensor_seed=0),
                                     np.full((185, 610), np.inf, np.float32), fx=0.5698 * 610)
    assert 0.0 < masks["weak"].mean() < masks["strong"].mean() <= 1.0
    assert masks["strong"].max() <= 1.0 and masks["weak"].min() >= 0.0


def test_flakes_are_hidden_behind_near_objects() -> None:
    tab = dataclasses.replace(level("snow-strong")[2], flake_density=20000.0, sensor_noise=False)
    frames = np.full((1, 60, 80, 3), 20, np.uint8)
    depth = np.full((1, 60, 80), np.inf, np.float32)
    depth[0, :, :40] = 0.3  # a wall nearer than every flake layer
    out, _ = corruptions.corrupt(frames, "snow", "test", tab, seed=0, sequence="08", depth=depth)
    veil_only, _ = corruptions.corrupt(frames, "snow", "test", dataclasses.replace(tab, flake_density=0.0), seed=0,
                                       sequence="08", depth=depth)
    assert np.array_equal(out[0, :, :40], veil_only[0, :, :40])
    assert (out[0, :, 40:] > veil_only[0, :, 40:]).any()  # white flakes in front of the far scene
    assert (out[0, :, 40:] >= veil_only[0, :, 40:]).all()  # flakes are brighter than the dark veil here


def test_a_wall_between_layers_hides_only_the_farther_flakes() -> None:
    p = snow_params(flake_density=20000.0)
    frame = corruptions.snow.SnowFrameParams(flake_seed=3, sensor_seed=0)
    fx = 0.5698 * 200
    open_sky = flake_mask(p, frame, np.full((80, 200), np.inf, np.float32), fx)
    wall = flake_mask(p, frame, np.full((80, 200), 1.5, np.float32), fx)  # between the 1.0 m and 2.0 m layers
    near = dataclasses.replace(p, layer_distances_m=p.layer_distances_m[:2], flake_density=p.flake_density / 2)  # same per layer
    near_only = flake_mask(near, frame, np.full((80, 200), np.inf, np.float32), fx)
    assert 0.0 < wall.mean() < open_sky.mean()
    assert wall.mean() == pytest.approx(near_only.mean(), rel=0.35)  # other draws, same expected cover


def test_near_flakes_are_larger_and_softer_far_ones_small_and_sharp() -> None:
    """Sprite of a flake at distance d: radius fx (D + a) / 2d, peak opacity alpha (D / (D + a))^2 (defocus and size
    both scale as 1 / d), and below half a pixel one pixel of opacity alpha (fx D / 2d / 0.5)^2."""
    p = snow_params(exposure_ms=0.0)
    fx = 700.0
    near, far = flake_sprite(p, 0.6, fx), flake_sprite(p, 5.0, fx)
    assert near.dy.size > 10 * far.dy.size and near.reach > far.reach
    d, a = p.flake_diameter_mm, p.aperture_mm
    assert float(near.alpha.max()) == pytest.approx(p.flake_alpha * (d / (d + a)) ** 2, rel=1e-6)
    radius = fx * (d + a) / 1000.0 / (2 * 0.6)
    # the integrated opacity is the disc's: pi R^2 times the peak (the anti-aliased edge keeps the area)
    assert float(near.alpha.sum()) == pytest.approx(math.pi * radius**2 * float(near.alpha.max()), rel=0.03)
    assert float(far.alpha.max()) == pytest.approx(float(near.alpha.max()))
    tiny = flake_sprite(p, 20.0, fx)
    assert tiny.dy.size == 1 and float(tiny.alpha[0]) == pytest.approx(p.flake_alpha * (fx * d / 1000.0 / 40.0 / 0.5) ** 2, rel=1e-6)


def test_motion_blur_follows_the_fall_angle() -> None:
    still = flake_sprite(snow_params(angle_rad=0.0, exposure_ms=0.0), 0.6, 700.0)
    falling = flake_sprite(snow_params(angle_rad=0.0, exposure_ms=20.0), 0.6, 700.0)
    assert np.ptp(falling.dy) > np.ptp(still.dy) + 10 and np.ptp(falling.dx) == np.ptp(still.dx)
    assert float(falling.alpha.sum()) == pytest.approx(float(still.alpha.sum()), rel=0.05)  # the same light, spread
    slanted = flake_sprite(snow_params(angle_rad=math.radians(30), exposure_ms=20.0), 0.6, 700.0)
    assert np.ptp(slanted.dx) > np.ptp(still.dx) + 5


def test_flakes_move_between_frames_the_veil_and_angle_stay() -> None:
    name, sev, tab = level("snow-strong")
    record = corruptions.sample(name, sev, tab, seed=0, sequence="08", frames=[0, 1])
    seeds = [fp.flake_seed for fp in record.frame_params]
    assert seeds[0] != seeds[1]
    (pad, a), (_, b) = (flake_layers(record.sequence_params, s, 100, 300, 170.0) for s in seeds)
    assert [x.distance_m for x in a] == sorted(tab.layer_distances_m, reverse=True)
    assert pad >= max(flake_sprite(record.sequence_params, d, 170.0).reach for d in tab.layer_distances_m)
    assert not np.array_equal(a[-1].index, b[-1].index)
    assert abs(record.sequence_params.angle_rad) <= math.radians(tab.angle_deg)
    assert corruptions.sample(name, sev, tab, seed=0, sequence="08", frames=[7]).sequence_params == record.sequence_params


def test_flakes_are_drawn_per_lens_the_snowfall_is_shared() -> None:
    name, sev, tab = level("snow-strong")
    rig = corruptions.sample_rig(name, sev, tab, seed=0, sequence="08", frames=[0])
    left, right = rig["image_2"], rig["image_3"]
    assert left.sequence_params == right.sequence_params
    masks = [flake_mask(r.sequence_params, r.frame_params[0], np.full((80, 200), np.inf, np.float32), 114.0) for r in (left, right)]
    assert masks[0].any() and masks[1].any() and not np.array_equal(masks[0], masks[1])


def test_bad_levels() -> None:
    tab = level("snow-strong")[2]
    for change, match in [
        (dict(visibility_m=0.0), "visibility_m"),
        (dict(contrast=1.5), "contrast"),
        (dict(layer_distances_m=(2.0, 1.0)), "nearest first"),
        (dict(layer_distances_m=()), "1 to 8"),
        (dict(airlight=(0.9, 0.8)), "low <= high"),
    ]:
        with pytest.raises(corruptions.BadParameter, match=match):
            dataclasses.replace(tab, **change)
