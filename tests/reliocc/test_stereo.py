"""Stereo depth: analytic pairs of textured planes with known depth, conventions, determinism, errors, diagnostics.

Each pair is rendered here from planes in the left camera's frame: both cameras share K (KITTI's,
scaled to 610 x 185) and the right one sits ``B`` to the right, so a point at depth z appears
``fx * B / z`` pixels further left in the right image. Images are supersampled 4 x 4 (a box filter)
so sub-pixel shifts are rendered exactly; the reference depth is the exact distance along each
left pixel centre's ray.
"""

from __future__ import annotations

import hashlib
import subprocess
import sys
from dataclasses import dataclass, replace
from pathlib import Path

import cv2
import numpy as np
import pytest

from reliocc.errors import ConfigError, DataFormatError, MetricInputError
from reliocc.stereo.depth import stereo_depth
from reliocc.stereo.diagnostics import DepthTallies, depth_errors, summary
from reliocc.stereo.geometry import depth_from_disparity, ray_lengths
from reliocc.stereo.matcher import disparity
from reliocc.stereo.preview import depth_preview
from reliocc.stereo.settings import StereoSettings, check_depth_range, depth_reach_m
from reliocc.stereo.diagnostics import BINS_PER_DECADE

ROOT = Path(__file__).resolve().parents[2]
FX, CX, CY = 353.5456, 300.69365, 91.3052  # KITTI's P2 intrinsics at 610 x 185 (reliocc.data.synthetic.rig)
K = np.array([[FX, 0.0, CX], [0.0, FX, CY], [0.0, 0.0, 1.0]])
B = 0.5379  # KITTI sequences 04-10: (P2[0, 3] - P3[0, 3]) / fx
SIZE = (610, 185)  # W, H
DEFAULT = StereoSettings()
MARGIN = DEFAULT.num_disparities + 8  # left columns without a full search range, plus the block


# ----------------------------------------------------------------------------- analytic scenes


@dataclass(frozen=True)
class Plane:
    """The points p with ``normal . p = offset`` (left camera frame, metres), textured in (e1, e2)
    coordinates with texels of ``texel`` metres, bounded to ``low <= (p.e1, p.e2) <= high``."""

    normal: tuple[float, float, float]
    offset: float
    e1: tuple[float, float, float]
    e2: tuple[float, float, float]
    texel: float
    low: tuple[float, float] = (-1e4, -1e4)
    high: tuple[float, float] = (1e4, 1e4)


def fronto(z: float, **bounds) -> Plane:
    """A plane facing the cameras at depth z, one texel per pixel."""
    return Plane((0, 0, 1), z, (1, 0, 0), (0, 1, 0), z / FX, **bounds)


def ground(height: float = 1.65, far: float = 40.0) -> Plane:
    """The road ``height`` metres below the cameras (y points down) up to depth ``far``, 2 cm texels.

    Farther, a pixel would span more texels than its 4 x 4 samples can average, and the two views
    would see unrelated noise (no camera does: its optics blur).
    """
    return Plane((0, 1, 0), height, (1, 0, 0), (0, 0, 1), 0.02, low=(-1e4, 0.0), high=(1e4, far))


def texture(rng: np.random.Generator, n: int = 1024) -> np.ndarray:
    """(n, n) float32 grey values: white noise blurred over ~1 texel, contrast sigma ~50 grey levels."""
    t = cv2.GaussianBlur(rng.random((n, n), dtype=np.float32), (0, 0), 1.0)
    return np.clip(128.0 + 50.0 * (t - t.mean()) / t.std(), 0, 255).astype(np.float32)


def _cast(origin: np.ndarray, dirs: np.ndarray, planes: list[Plane]) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Nearest hit along ``origin + t dirs``: t (inf = none) and texture coordinates in texels."""
    best = np.full(dirs.shape[:-1], np.inf)
    su = np.zeros(best.shape, np.float32)
    sv = np.zeros(best.shape, np.float32)
    for plane in planes:
        n = np.asarray(plane.normal, float)
        with np.errstate(divide="ignore", invalid="ignore"):
            t = (plane.offset - n @ origin) / (dirs @ n)
        p = origin + t[..., None] * dirs
        a, b = p @ np.asarray(plane.e1, float), p @ np.asarray(plane.e2, float)
        hit = (t > 0) & (t < best) & (a >= plane.low[0]) & (a <= plane.high[0]) & (b >= plane.low[1]) & (b <= plane.high[1])
        best[hit] = t[hit]
        su[hit], sv[hit] = a[hit] / plane.texel, b[hit] / plane.texel
    return best, su, sv


def _dirs(u: np.ndarray, v: np.ndarray) -> np.ndarray:
    uu, vv = np.meshgrid(u, v)
    return np.stack([(uu - CX) / FX, (vv - CY) / FX, np.ones_like(uu)], axis=-1)


def render(origin: np.ndarray, planes: list[Plane], tex: np.ndarray, size: tuple[int, int] = SIZE) -> np.ndarray:
    """(H, W, 3) uint8 grey-as-RGB view from a camera at ``origin`` (4 x 4 supersampled; black where nothing)."""
    w, h, ss = size[0], size[1], 4
    offsets = (np.arange(ss) + 0.5) / ss - 0.5
    dirs = _dirs((np.arange(w)[:, None] + offsets).ravel(), (np.arange(h)[:, None] + offsets).ravel())
    t, su, sv = _cast(origin, dirs, planes)
    n = tex.shape[0]
    image = cv2.remap(tex, np.mod(su, n), np.mod(sv, n), cv2.INTER_LINEAR, borderMode=cv2.BORDER_WRAP)
    image[~np.isfinite(t)] = 0
    image = cv2.resize(image, (w, h), interpolation=cv2.INTER_AREA)
    return np.repeat(np.clip(np.rint(image), 0, 255).astype(np.uint8)[..., None], 3, axis=-1)


def reference_depth(planes: list[Plane], size: tuple[int, int] = SIZE) -> np.ndarray:
    """(H, W) metres along each left pixel centre's ray, inf where nothing."""
    dirs = _dirs(np.arange(size[0], dtype=float), np.arange(size[1], dtype=float))
    t, _, _ = _cast(np.zeros(3), dirs, planes)
    return t * np.linalg.norm(dirs, axis=-1)


def occluded_in_right(planes: list[Plane], size: tuple[int, int] = SIZE) -> np.ndarray:
    """(H, W) bool: left pixels whose surface point the right camera cannot see."""
    dirs = _dirs(np.arange(size[0], dtype=float), np.arange(size[1], dtype=float))
    t, _, _ = _cast(np.zeros(3), dirs, planes)
    points = np.where(np.isfinite(t)[..., None], t[..., None] * dirs, 0.0)
    right = np.array([B, 0.0, 0.0])
    t_right, _, _ = _cast(right, points - right, planes)  # the point itself is at t = 1
    return np.isfinite(t) & (t_right < 1.0 - 1e-6)


def make_pair(planes: list[Plane], seed: int = 0, size: tuple[int, int] = SIZE) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(left, right, reference depth along the left rays) of one analytic scene."""
    tex = texture(np.random.default_rng(seed))
    return render(np.zeros(3), planes, tex, size), render(np.array([B, 0.0, 0.0]), planes, tex, size), reference_depth(planes, size)


def relative_errors(depth: np.ndarray, valid: np.ndarray, reference: np.ndarray, mask: np.ndarray) -> np.ndarray:
    keep = mask & valid & np.isfinite(reference)
    return np.abs(depth[keep] - reference[keep]) / reference[keep]


@pytest.fixture(scope="module")
def box_scene() -> tuple[list[Plane], np.ndarray, np.ndarray, np.ndarray]:
    """A wall at 20 m behind a 2.4 m wide box front at 8 m (in the left image: columns 345..450)."""
    planes = [fronto(20.0), fronto(8.0, low=(1.0, -1.5), high=(3.4, 1.0))]
    return (planes, *make_pair(planes, seed=3))


@pytest.fixture()
def restore_threads():
    saved = cv2.getNumThreads()
    yield
    cv2.setNumThreads(saved)


# ----------------------------------------------------------------------------- accuracy on analytic pairs


@pytest.mark.parametrize("z", [5.3, 11.0, 20.0])  # disparities 35.9, 17.3, 9.5 px
def test_fronto_parallel_plane_recovers_depth_along_the_ray(z: float) -> None:
    left, right, ref = make_pair([fronto(z)], seed=int(10 * z))
    depth, valid = stereo_depth(left, right, K, B, DEFAULT)
    matchable = np.zeros(ref.shape, bool)
    matchable[:, MARGIN:] = True
    assert valid[matchable].mean() > 0.97
    err = relative_errors(depth, valid, ref, matchable)
    d = FX * B / z
    assert np.median(err) < 0.35 / d + 0.005  # sub-pixel fits lock towards whole pixels by up to ~0.3 px
    assert np.percentile(err, 95) < 0.06


def test_ground_plane_within_a_few_percent_up_to_25_m() -> None:
    left, right, ref = make_pair([ground()], seed=7)
    depth, valid = stereo_depth(left, right, K, B, DEFAULT)
    near = np.isfinite(ref) & (ref < 25.0)
    near[:, :MARGIN] = False
    assert near.sum() > 20_000
    assert valid[near].mean() > 0.9
    err = relative_errors(depth, valid, ref, near)
    assert np.median(err) < 0.02
    assert np.percentile(err, 90) < 0.05
    # black sky beyond the road gets no depth, but for the 3 rows next to it that the 5 x 5 block and
    # OpenCV's 3 x 3 median reach: they get the depth of the road near its far edge (40 m)
    sky = ~np.isfinite(ref)
    edge_rows = cv2.dilate((~sky).astype(np.uint8), np.ones((7, 1), np.uint8)).astype(bool) & sky
    assert not valid[sky & ~edge_rows].any()
    assert (depth[edge_rows & valid] > 0.8 * 40.0).all()


def test_occluding_box_depths_and_occluded_strip(box_scene) -> None:
    planes, left, right, ref = box_scene
    depth, valid = stereo_depth(left, right, K, B, DEFAULT)
    occluded = occluded_in_right(planes)
    box = np.isclose(ref, reference_depth([planes[1]]))
    box_inside = cv2.erode(box.astype(np.uint8), np.ones((7, 7), np.uint8)).astype(bool)
    wall_inside = cv2.erode((~box & ~occluded).astype(np.uint8), np.ones((15, 15), np.uint8)).astype(bool)
    wall_inside[:, :MARGIN] = False
    assert 1_000 < occluded.sum() < 5_000  # about (fB/8 - fB/20) px = 15 columns of ~120 rows
    for region in (box_inside, wall_inside):
        assert valid[region].mean() > 0.95
        assert np.median(relative_errors(depth, valid, ref, region)) < 0.03
    # the left-right check removes most of what the right camera cannot see (measured: 86 % of the
    # strip; 58 % without the check); what it leaves is the box's depth spilled over its edge, the
    # wall's own depth, or one smoothed between them: no disparity far outside theirs
    assert valid[occluded].mean() < 0.2
    unchecked = stereo_depth(left, right, K, B, replace(DEFAULT, disp12_max_diff=-1))[1]
    assert unchecked[occluded].mean() > 2 * valid[occluded].mean()
    left_over = valid & occluded
    d = FX * B * ray_lengths(K, ref.shape)[left_over] / depth[left_over]
    assert ((d > FX * B / 20.0 - 1.5) & (d < FX * B / 8.0 + 1.5)).all()  # measured: 8.9..25.1 px for 9.5..23.8


def test_depth_is_measured_along_the_ray_not_along_the_axis() -> None:
    z = 10.0
    d = np.full((SIZE[1], SIZE[0]), FX * B / z, np.float32)
    depth, valid = depth_from_disparity(d, K, B, DEFAULT)
    assert valid.all()
    v, u = np.mgrid[0:SIZE[1], 0:SIZE[0]]
    expected = z * np.sqrt(1 + ((u - CX) / FX) ** 2 + ((v - CY) / FX) ** 2)
    np.testing.assert_allclose(depth, expected, rtol=1e-6)
    assert depth[0, -1] > 1.3 * z  # the top-right corner's ray is 35 % longer than z


def test_pixel_centres_sit_at_integer_coordinates() -> None:
    k = np.array([[100.0, 0.0, 20.0], [0.0, 100.0, 10.0], [0.0, 0.0, 1.0]])
    d = np.full((21, 41), 5.0, np.float32)
    settings = replace(DEFAULT, num_disparities=16, min_depth_m=4.0)
    depth, _ = depth_from_disparity(d, k, 0.5, settings)
    assert depth[10, 20] == pytest.approx(100.0 * 0.5 / 5.0)  # the principal point's ray is the axis
    assert depth[10, 21] == pytest.approx(10.0 * np.sqrt(1 + 0.01 ** 2))


@pytest.mark.parametrize("skew", [0.0, 2.5])
def test_ray_lengths_match_the_inverse_intrinsics(skew: float) -> None:
    k = K.copy()
    k[0, 1] = skew
    v, u = np.mgrid[0:SIZE[1], 0:SIZE[0]]
    rays = np.linalg.solve(k, np.stack([u.ravel(), v.ravel(), np.ones(u.size)]))  # (x, y, 1) per pixel
    np.testing.assert_allclose(ray_lengths(k, (SIZE[1], SIZE[0])).ravel(), np.linalg.norm(rays, axis=0), rtol=1e-12)


# ----------------------------------------------------------------------------- invalid marking


def test_out_of_range_depths_are_invalid() -> None:
    left, right, _ = make_pair([fronto(100.0)], seed=1)
    depth, valid = stereo_depth(left, right, K, B, DEFAULT)  # d = 1.9 px: 100 m > max_depth_m
    assert not valid.any() and np.isinf(depth).all()
    left, right, _ = make_pair([fronto(4.0)], seed=2)
    assert stereo_depth(left, right, K, B, DEFAULT)[1][:, MARGIN:].mean() > 0.97
    depth, valid = stereo_depth(left, right, K, B, replace(DEFAULT, min_depth_m=6.0))  # rays: up to 5.4 m
    assert not valid.any() and np.isinf(depth).all()


@pytest.mark.parametrize("settings", [DEFAULT, replace(DEFAULT, mode="hh", min_disparity=2, block_size=3)])
def test_invalid_pixels_are_nan_and_nothing_else_changes(box_scene, settings: StereoSettings) -> None:
    _, left, right, _ = box_scene
    raw = cv2.StereoSGBM_create(
        minDisparity=settings.min_disparity, numDisparities=settings.num_disparities, blockSize=settings.block_size,
        P1=settings.p1, P2=settings.p2, disp12MaxDiff=settings.disp12_max_diff, preFilterCap=settings.pre_filter_cap,
        uniquenessRatio=settings.uniqueness_ratio, speckleWindowSize=settings.speckle_window_size,
        speckleRange=settings.speckle_range,
        mode={"sgbm_3way": cv2.StereoSGBM_MODE_SGBM_3WAY, "hh": cv2.StereoSGBM_MODE_HH}[settings.mode],
    ).compute(cv2.cvtColor(left, cv2.COLOR_RGB2GRAY), cv2.cvtColor(right, cv2.COLOR_RGB2GRAY))
    invalid = raw == (settings.min_disparity - 1) * 16
    assert invalid.any() and (raw[~invalid] >= settings.min_disparity * 16).all()
    disp = disparity(left, right, settings)
    assert disp.dtype == np.float32 and disp.shape == left.shape[:2]
    np.testing.assert_array_equal(np.isnan(disp), invalid)
    np.testing.assert_array_equal(disp[~invalid], raw[~invalid] / 16.0)
    band = settings.min_disparity + settings.num_disparities
    assert np.isnan(disp[:, :band]).all() and not np.isnan(disp[:, band]).all()  # the search leaves the right image
    depth, valid = depth_from_disparity(disp, K, B, replace(settings, min_depth_m=3.5))
    np.testing.assert_array_equal(valid, np.isfinite(depth))
    assert not valid[invalid].any()


def test_disparity_zero_or_negative_gives_no_depth() -> None:
    d = np.array([[0.0, -1.0, np.nan, 10.0]], np.float32)
    depth, valid = depth_from_disparity(d, K, B, DEFAULT)
    np.testing.assert_array_equal(valid, [[False, False, False, True]])
    assert np.isinf(depth[0, :3]).all()


def test_negative_disp12_max_diff_disables_the_left_right_check(box_scene) -> None:
    _, left, right, _ = box_scene
    checked = ~np.isnan(disparity(left, right, DEFAULT))
    unchecked = ~np.isnan(disparity(left, right, replace(DEFAULT, disp12_max_diff=-1)))
    assert unchecked.sum() > checked.sum()


# ----------------------------------------------------------------------------- determinism

_HASH_SCRIPT = """
import sys, hashlib, cv2
from tests.reliocc.test_stereo import fronto, ground, make_pair, K, B
from reliocc.stereo.depth import stereo_depth
from reliocc.stereo.settings import StereoSettings
cv2.setNumThreads(int(sys.argv[1]))
left, right, _ = make_pair([ground(), fronto(9.0, low=(-2.0, -2.0), high=(1.0, 1.6))], seed=11, size=(400, 120))
for mode in ("sgbm_3way", "sgbm", "hh", "hh4"):
    depth, valid = stereo_depth(left, right, K, B, StereoSettings(mode=mode))
    print(mode, hashlib.sha256(depth.tobytes() + valid.tobytes()).hexdigest())
"""


def _hashes(threads: int) -> dict[str, str]:
    cv2.setNumThreads(threads)
    left, right, _ = make_pair([ground(), fronto(9.0, low=(-2.0, -2.0), high=(1.0, 1.6))], seed=11, size=(400, 120))
    out = {}
    for mode in ("sgbm_3way", "sgbm", "hh", "hh4"):
        depth, valid = stereo_depth(left, right, K, B, StereoSettings(mode=mode))
        out[mode] = hashlib.sha256(depth.tobytes() + valid.tobytes()).hexdigest()
    return out


def test_same_bytes_with_one_and_two_threads_and_across_processes(restore_threads) -> None:
    one, two = _hashes(1), _hashes(2)
    assert one == two
    for threads in (1, 2):
        run = subprocess.run([sys.executable, "-c", _HASH_SCRIPT, str(threads)], cwd=ROOT, capture_output=True,
                             text=True, timeout=60, check=True)
        assert dict(line.split() for line in run.stdout.splitlines()) == one


def test_the_callers_thread_count_is_left_alone(restore_threads) -> None:
    cv2.setNumThreads(2)
    left, right, _ = make_pair([fronto(10.0)], size=(200, 60))
    stereo_depth(left, right, K, B, DEFAULT)
    assert cv2.getNumThreads() == 2


# ----------------------------------------------------------------------------- validation


@pytest.mark.parametrize(("values", "key"), [
    ({"mode": "sgbm3"}, "mode"),
    ({"num_disparities": 60}, "num_disparities"),
    ({"num_disparities": 0}, "num_disparities"),
    ({"block_size": 4}, "block_size"),
    ({"block_size": 13}, "block_size"),
    ({"p1": 800, "p2": 800}, "p2"),
    ({"p1": 0}, "p1"),
    ({"p2": 20000}, "p2"),
    ({"disp12_max_diff": 0}, "disp12_max_diff"),
    ({"pre_filter_cap": 32}, "pre_filter_cap"),
    ({"pre_filter_cap": 7}, "pre_filter_cap"),
    ({"uniqueness_ratio": 100}, "uniqueness_ratio"),
    ({"speckle_window_size": -1}, "speckle_window_size"),
    ({"speckle_range": 0}, "speckle_range"),
    ({"min_disparity": -16}, "min_disparity"),
    ({"min_depth_m": 0.0}, "min_depth_m"),
    ({"min_depth_m": 70.0}, "min_depth_m"),
    ({"max_depth_m": 70.0}, "max_depth_m"),
    ({"max_depth_m": float("inf")}, "max_depth_m"),
    ({"block_size": 5.0}, "block_size"),
])
def test_bad_settings_are_one_line_errors_naming_the_key(values: dict, key: str) -> None:
    with pytest.raises(ConfigError) as info:
        StereoSettings(**values)
    message = str(info.value)
    assert key in message and "\n" not in message


def test_opencv_quirks_behind_the_refused_values(box_scene) -> None:
    """What the checks guard against, so that a new OpenCV that changes them shows up here."""
    _, left, right, _ = box_scene
    grey = cv2.cvtColor(left, cv2.COLOR_RGB2GRAY), cv2.cvtColor(right, cv2.COLOR_RGB2GRAY)

    def raw(**overrides: int) -> np.ndarray:
        values = dict(minDisparity=0, numDisparities=64, blockSize=5, P1=300, P2=1200, disp12MaxDiff=1,
                      preFilterCap=31, uniquenessRatio=10, speckleWindowSize=100, speckleRange=2,
                      mode=cv2.StereoSGBM_MODE_SGBM_3WAY) | overrides
        return cv2.StereoSGBM_create(**values).compute(*grey)

    np.testing.assert_array_equal(raw(disp12MaxDiff=0), raw(disp12MaxDiff=1))  # "non-positive disables": no
    np.testing.assert_array_equal(raw(disp12MaxDiff=-1), raw(disp12MaxDiff=1))
    assert not np.array_equal(raw(disp12MaxDiff=64), raw(disp12MaxDiff=1))  # what disp12_max_diff < 0 passes
    np.testing.assert_array_equal(raw(preFilterCap=7), raw(preFilterCap=15))
    np.testing.assert_array_equal(raw(preFilterCap=30), raw(preFilterCap=31))
    assert (raw(P1=300, P2=40000) < 0).all()  # int16 path costs overflow: nothing valid


def test_settings_validate_through_pydantic() -> None:
    from reliocc.schema import parse

    assert parse(StereoSettings, {"block_size": 7}, "stereo") == replace(DEFAULT, block_size=7)
    with pytest.raises(ConfigError, match="stereo: block_size must be odd"):
        parse(StereoSettings, {"block_size": 4}, "stereo")
    with pytest.raises(ConfigError, match="stereo.blocksize: unknown key"):
        parse(StereoSettings, {"blocksize": 5}, "stereo")


def test_search_range_must_reach_min_depth() -> None:
    assert depth_reach_m(DEFAULT, FX, B) == pytest.approx((FX * B / 63, np.inf))
    check_depth_range(DEFAULT, FX, B)  # 3.02 m <= 3.1 m
    with pytest.raises(ConfigError, match=r"set num_disparities >= 128 or min_depth_m >= 6\.04"):
        check_depth_range(DEFAULT, 2 * FX, B)  # full-resolution KITTI needs 128 disparities
    with pytest.raises(ConfigError, match="min_disparity 8 caps the depth"):
        check_depth_range(replace(DEFAULT, min_disparity=8), FX, B)
    left, right, _ = make_pair([fronto(10.0)], size=(200, 60))
    full_resolution = K.copy()
    full_resolution[:2] *= 2.0
    with pytest.raises(ConfigError, match="num_disparities"):
        stereo_depth(left, right, full_resolution, B, DEFAULT)


@pytest.mark.parametrize("case", ["sizes", "grey", "float", "four_channels", "narrow", "list"])
def test_bad_images_are_one_line_errors(case: str) -> None:
    left, right, _ = make_pair([fronto(10.0)], size=(200, 60))
    if case == "sizes":
        right = right[:, :-1]
    elif case == "grey":
        left, right = left[..., 0], right[..., 0]
    elif case == "float":
        left = left.astype(np.float32)
    elif case == "four_channels":
        left = np.concatenate([left, left[..., :1]], axis=-1)
    elif case == "narrow":
        left, right = left[:, :60].copy(), right[:, :60].copy()
    elif case == "list":
        left = left.tolist()
    with pytest.raises(DataFormatError) as info:
        stereo_depth(left, right, K, B, DEFAULT)
    assert "\n" not in str(info.value)


@pytest.mark.parametrize(("k", "baseline"), [
    (np.eye(4), B), (np.diag([-FX, FX, 1.0]), B), (np.array([[FX, 0, CX], [0, FX, CY], [0, 0, 2.0]]), B),
    (K, 0.0), (K, float("nan")), (K, -0.5),
])
def test_bad_camera_is_a_one_line_error(k: np.ndarray, baseline: float) -> None:
    with pytest.raises(DataFormatError) as info:
        depth_from_disparity(np.ones((4, 4), np.float32), k, baseline, DEFAULT)
    assert "\n" not in str(info.value)


def test_bad_disparity_map_is_an_error() -> None:
    with pytest.raises(DataFormatError, match="disparity must be"):
        depth_from_disparity(np.ones((4, 4), np.int16), K, B, DEFAULT)
    with pytest.raises(DataFormatError, match="disparity must be"):
        depth_from_disparity(np.ones(4, np.float32), K, B, DEFAULT)


# ----------------------------------------------------------------------------- diagnostics


def _random_frame(rng: np.random.Generator, shape=(30, 40)) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    reference = rng.uniform(2.0, 80.0, shape)
    reference[rng.random(shape) < 0.3] = np.inf  # sparse, like projected LiDAR points
    estimate = reference * (1 + rng.normal(0, 0.05, shape))
    valid = rng.random(shape) < 0.8
    estimate[~valid] = np.inf
    return np.where(np.isfinite(estimate), estimate, np.inf), valid & np.isfinite(estimate), reference


def test_tallies_add_across_frames_exactly() -> None:
    rng = np.random.default_rng(5)
    frames = [_random_frame(rng) for _ in range(3)]
    per_frame = [depth_errors(*f, max_range_m=51.2) for f in frames]
    together = depth_errors(*(np.concatenate(parts, axis=1) for parts in zip(*frames)), max_range_m=51.2)
    assert per_frame[0] + per_frame[1] + per_frame[2] == together
    assert sum(per_frame, DepthTallies.empty()) == together == sum(per_frame)
    assert together.pixels == sum(t.pixels for t in per_frame) > 0 and together.covered > 0
    assert summary(per_frame) == summary(together)
    assert DepthTallies.from_dict(together.to_dict()) == together
    assert per_frame[0] != together


def test_summary_of_a_constructed_case() -> None:
    rng = np.random.default_rng(9)
    errors = rng.uniform(0.0, 0.12, 10_001)  # |d - d_ref| / d_ref, known exactly
    reference = rng.uniform(3.0, 50.0, errors.size)
    signs = np.where(rng.random(errors.size) < 0.5, -1.0, 1.0)
    estimate = reference * (1.0 + signs * errors)
    valid = np.ones(errors.size, bool)
    # 2,000 pixels without an estimate, 1,000 beyond the range, 500 without reference
    reference = np.concatenate([reference, rng.uniform(3.0, 50.0, 2_000), rng.uniform(51.2, 90.0, 1_000), np.full(500, np.inf)])
    estimate = np.concatenate([estimate, np.full(3_500, np.inf)])
    valid = np.concatenate([valid, np.zeros(2_000, bool), np.ones(1_000, bool), np.zeros(500, bool)])
    estimate[errors.size + 2_000: errors.size + 3_000] = 10.0
    s = summary(depth_errors(estimate[None], valid[None], reference[None], max_range_m=51.2))
    assert s["pixels"] == errors.size + 2_000
    assert s["coverage"] == errors.size / (errors.size + 2_000)
    assert s["within_5pct"] == (errors <= 0.05).sum() / (errors.size + 2_000)
    exact = np.median(errors)
    assert abs(np.log(s["median_relative_error"] / exact)) <= np.log(10.0) / BINS_PER_DECADE


def test_summary_is_nan_when_undefined() -> None:
    none = np.full((2, 2), np.inf)
    s = summary(depth_errors(none, np.zeros((2, 2), bool), none, max_range_m=51.2))
    assert s["pixels"] == 0 and all(np.isnan(s[k]) for k in ("coverage", "median_relative_error", "within_5pct"))
    s = summary(depth_errors(none, np.zeros((2, 2), bool), np.full((2, 2), 10.0), max_range_m=51.2))
    assert s["coverage"] == 0.0 and s["within_5pct"] == 0.0 and np.isnan(s["median_relative_error"])


@pytest.mark.parametrize("case", ["shape", "nan_reference", "zero_reference", "bad_estimate", "mask_dtype", "range"])
def test_bad_diagnostics_inputs(case: str) -> None:
    est, valid, ref, max_range = np.full((2, 2), 5.0), np.ones((2, 2), bool), np.full((2, 2), 5.0), 51.2
    if case == "shape":
        ref = ref[:1]
    elif case == "nan_reference":
        ref[0, 0] = np.nan
    elif case == "zero_reference":
        ref[0, 0] = 0.0
    elif case == "bad_estimate":
        est[0, 0] = np.inf
    elif case == "mask_dtype":
        valid = valid.astype(np.uint8)
    elif case == "range":
        max_range = 0.0
    with pytest.raises(MetricInputError):
        depth_errors(est, valid, ref, max_range)


# ----------------------------------------------------------------------------- preview


def test_preview_colours_inverse_depth_and_blacks_out_invalid() -> None:
    depth = np.array([[3.0, 6.0, 30.0, 60.0, 200.0, 10.0]], np.float32)
    valid = np.array([[True, True, True, True, True, False]])
    rgb = depth_preview(depth, valid, max_depth_m=60.0)
    assert rgb.shape == (1, 6, 3) and rgb.dtype == np.uint8
    assert (rgb[0, 5] == 0).all()
    brightness = rgb[0, :5].astype(int).sum(axis=1)
    assert (np.diff(brightness[:4]) < 0).all()  # nearer is brighter
    assert (rgb[0, 3] == rgb[0, 4]).all() and rgb[0, 4].sum() > 0  # beyond max: the far colour, not black
    with pytest.raises(DataFormatError):
        depth_preview(depth, valid[:, :3], max_depth_m=60.0)
