"""Fog against a naive per-pixel Koschmieder reference; far pixels fade more than near ones."""

from __future__ import annotations

import numpy as np
import pytest

import corruptions
from corruptions.geometry import default_intrinsics, ground_plane_distance
from tests.corruptions.conftest import corrupt, level, quiet


def naive_fog(image: np.ndarray, distance: np.ndarray, beta: float, airlight: float) -> np.ndarray:
    out = np.empty(image.shape, np.float64)
    for y in range(image.shape[0]):
        for x in range(image.shape[1]):
            t = np.exp(-beta * distance[y, x]) if np.isfinite(distance[y, x]) else 0.0
            out[y, x] = image[y, x] * t + 255.0 * airlight * (1.0 - t)
    return out


@pytest.mark.parametrize("severity", ["weak", "strong"])
def test_matches_naive_reference(severity, street) -> None:
    """Without the sensor noise, fog is Koschmieder's law to half a grey level."""
    frames, depth, k = street
    name, sev, table = quiet(f"fog-{severity}")
    out, record = corruptions.corrupt(frames[:1, :24, :40], name, sev, table, seed=0, sequence="08",
                                      depth=depth[:1, :24, :40], intrinsics=k)
    p = record.sequence_params
    ref = naive_fog(frames[0, :24, :40], depth[0, :24, :40], p.beta_per_m, p.airlight)
    assert np.abs(out[0] - ref).max() <= 0.51 + 1e-3
    lo, hi = level(f"fog-{severity}")[2].airlight
    assert lo <= p.airlight <= hi and p.beta_per_m == level(f"fog-{severity}")[2].beta_per_m


def test_far_pixels_fade_more_than_near_ones() -> None:
    """The same colour at 5 m and 45 m: the far one moves much closer to the airlight; sky becomes airlight."""
    frames = np.full((1, 8, 8, 3), 40, np.uint8)
    depth = np.full((1, 8, 8), 5.0, np.float32)
    depth[0, :, 4:] = 45.0
    depth[0, 0, :] = np.inf
    out, record = corrupt("fog-strong", frames, depth=depth)
    air = 255.0 * record.sequence_params.airlight
    near, far, sky = out[0, 4, 0, 0], out[0, 4, 7, 0], out[0, 0, 0, 0]
    assert 40 < near < far < air + 1
    assert abs(float(sky) - air) <= 0.5
    assert (air - far) < 0.1 * (air - 40) and (air - near) > 0.6 * (air - 40)


def test_weak_fog_visibly_differs_from_strong_on_a_50m_scene(street) -> None:
    """Our scenes are ~50 m deep: at 45 m, weak keeps most contrast, strong almost none."""
    frames, depth, k = street
    weak, _ = corrupt("fog-weak", frames, depth=depth, intrinsics=k)
    strong, _ = corrupt("fog-strong", frames, depth=depth, intrinsics=k)
    far = np.isfinite(depth) & (depth > 30) & (depth < 50)
    assert far.any()
    d_weak = np.abs(weak.astype(int) - frames)[far].mean()
    d_strong = np.abs(strong.astype(int) - frames)[far].mean()
    assert d_strong > 2 * d_weak > 0


def test_depth_free_fallback_is_a_flat_road() -> None:
    """Without depth, rows below the horizon get the ground distance h f / (v - cy) along the ray."""
    h, w = 40, 120
    k = default_intrinsics(h, w)
    dist = ground_plane_distance(h, w, None, 1.65, 80.0)
    v, u = 39, int(k[0, 2])
    z = 1.65 * k[1, 1] / (v - k[1, 2])
    expected = z * np.sqrt(1 + ((u - k[0, 2]) / k[0, 0]) ** 2 + ((v - k[1, 2]) / k[1, 1]) ** 2)
    assert dist[v, u] == pytest.approx(min(expected, 80.0), rel=1e-5)
    assert (dist[: int(k[1, 2]) + 1] == 80.0).all()  # horizon and above: the cap
    column = dist[:, u]
    assert (np.diff(column[int(k[1, 2]) + 1 :]) <= 0).all()  # nearer towards the bottom
    frames = np.full((1, h, w, 3), 30, np.uint8)
    out, _ = corrupt("fog-strong", frames, intrinsics=k)
    assert out[0, 0, 0, 0] > out[0, -1, u, 0] > 30


def test_zero_beta_is_the_identity() -> None:
    table = corruptions.FogSeverity(beta_per_m=0.0, airlight=(0.8, 0.8), fallback_camera_height_m=1.65, fallback_max_distance_m=80.0)
    frames = np.random.default_rng(0).integers(0, 256, (2, 9, 11, 3), dtype=np.uint8)
    depth = np.full((2, 9, 11), np.inf, np.float32)
    out, _ = corruptions.corrupt(frames, "fog", "none", table, seed=0, sequence="x", depth=depth)
    assert np.array_equal(out, frames)
