"""Sunlight: light is only added, the sun stays put, the core is white, the veil lowers contrast."""

from __future__ import annotations

import colorsys
import math

import numpy as np
import pytest

from corruptions.sunlight import GHOST_SOFT_EDGE
import corruptions
from tests.corruptions.conftest import corrupt, level, quiet


def naive_pixel(x: np.ndarray, p, u: int, v: int, width: int, height: int) -> np.ndarray:
    """Screen blend of halo + veil + ghosts, then the blend towards white, for one pixel."""
    sigma = p.sun_sigma * width
    r2 = (u - p.centre_u * width) ** 2 + (v - p.centre_v * height) ** 2
    grey = p.halo_strength / (1 + r2 / (p.halo_radius * sigma) ** 2) + p.veil
    light = np.array(p.colour) * grey
    for gu, gv, gr, ga, rgb in zip(p.ghost_u, p.ghost_v, p.ghost_radius, p.ghost_alpha, p.ghost_rgb):
        d = math.hypot(u - gu * width, v - gv * height) / (gr * width)
        light = light + ga * min(max((1 - d) / GHOST_SOFT_EDGE, 0.0), 1.0) * np.array(rgb)
    light = np.minimum(light, 1.0)
    a = min(p.core_gain * math.exp(-r2 / (2 * sigma**2)), 1.0)
    screened = x / 255.0 + light * (1 - x / 255.0)
    return 255.0 * (screened * (1 - a) + a)


@pytest.mark.parametrize("severity", ["weak", "strong"])
def test_matches_naive_reference_and_only_adds_light(severity, street) -> None:
    """Without the sensor noise (which may darken a pixel by its noise), glare only adds light."""
    frames, depth, k = street
    name, sev, table = quiet(f"sunlight-{severity}")
    out, record = corruptions.corrupt(frames[:2], name, sev, table, seed=0, sequence="08", intrinsics=k)
    p = record.sequence_params
    h, w = frames.shape[1:3]
    assert (out >= frames[:2]).all()  # glare never darkens
    rng = np.random.default_rng(0)
    points = [(int(p.centre_u * w), int(p.centre_v * h))] + [(int(gu * w), int(gv * h)) for gu, gv in zip(p.ghost_u, p.ghost_v)]
    points += [(int(rng.integers(w)), int(rng.integers(h))) for _ in range(40)]
    for u, v in points:
        if 0 <= u < w and 0 <= v < h:
            ref = naive_pixel(frames[0, v, u].astype(np.float64), p, u, v, w, h)
            assert np.abs(out[0, v, u] - ref).max() <= 0.51 + 1e-3, (u, v)
    assert (out[0, int(p.centre_v * h), int(p.centre_u * w)] >= 254).all()  # white core


@pytest.mark.parametrize("severity", ["weak", "strong"])
def test_sun_position_follows_the_anchor_and_stays_put(severity) -> None:
    name, sev, tab = level(f"sunlight-{severity}")
    frames = np.full((4, 40, 100, 3), 60, np.uint8)
    out, record = corrupt(f"sunlight-{severity}", frames)
    assert all(np.array_equal(out[0], o) for o in out[1:])  # the same glare on every frame
    p = record.sequence_params
    assert tab.centre_u[0] <= p.centre_u <= tab.centre_u[1] and tab.centre_v[0] <= p.centre_v <= tab.centre_v[1]
    assert tab.ghosts[0] <= len(p.ghost_u) <= tab.ghosts[1]
    for gu, gv in zip(p.ghost_u, p.ghost_v):  # ghosts lie on the line sun -> image centre
        cross = (gu - p.centre_u) * (0.5 - p.centre_v) - (gv - p.centre_v) * (0.5 - p.centre_u)
        assert abs(cross) < 1e-9
    for rgb in p.ghost_rgb:
        assert colorsys.rgb_to_hsv(*rgb)[2] == pytest.approx(1.0)


def test_stronger_sun_is_bigger_and_the_veil_lowers_contrast_far_from_it(street) -> None:
    frames, _, k = street
    h, w = frames.shape[1:3]
    results = {s: corrupt(f"sunlight-{s}", frames, sequence="same") for s in ("weak", "strong")}
    white = {s: (out[0] >= 250).all(axis=-1).sum() for s, (out, _) in results.items()}
    assert white["strong"] > white["weak"] > 0
    for s, (out, record) in results.items():
        p = record.sequence_params
        far_left = int(p.centre_u * w) > w // 2
        cols = slice(0, w // 5) if far_left else slice(w - w // 5, w)
        clean_std = frames[:, :, cols].astype(float).std()
        assert out[:, :, cols].astype(float).std() < clean_std, s
