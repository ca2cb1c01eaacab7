"""The right camera (KITTI camera 3) of the synthetic world: rendered at P3, its own noise, stereo-consistent.

One small world at the default image size (610 x 185, 4 frames, about 2 s to generate) serves every
test; the geometry is recomputed from ``calib.txt`` and the depth PNGs, as a user of the tree would.
"""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from reliocc.data.grid import VoxelGrid
from reliocc.data.manifest import cameras_for, prepare_real_manifest, resolve_tree
from reliocc.data.semantickitti import (
    check_stereo_sequence, depth_path, image_path, list_frames, read_calib, read_depth, read_image, sequence_cameras,
)
from reliocc.data.synthetic.config import SyntheticConfig
from reliocc.data.synthetic.writer import generate_dataset
from reliocc.data.synthetic.config import STREAM_SENSOR, STREAM_SENSOR_RIGHT, sequence_rng
from reliocc.data.synthetic.render import Renderer
from reliocc.data.synthetic.rig import kitti_calib
from reliocc.data.synthetic.writer import build_sequence_world

from .test_data_synthetic import _world_raw_at

CONFIG = SyntheticConfig(seed=0, sequences={"train": 0, "calib": 0, "val": 1}, frames_per_sequence=4, label_every=5,
                         image_width=610, image_height=185, grid=(64, 64, 8), sweep_step_m=4.0)
SEQ = "00"


@pytest.fixture(scope="module")
def tree(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("stereo") / "tree"
    generate_dataset(out, CONFIG)
    return out


@pytest.fixture(scope="module")
def renderer() -> Renderer:
    world = build_sequence_world(CONFIG, "val", 0)
    return Renderer.for_world(world, kitti_calib(CONFIG.image_width, CONFIG.image_height),
                              CONFIG.image_width, CONFIG.image_height)


def _rays(K: np.ndarray, width: int, height: int) -> np.ndarray:
    """(H, W, 3) unit rays of the pixels of a camera with intrinsics K, in its own coordinates."""
    u, v = np.meshgrid(np.arange(width, dtype=np.float64), np.arange(height, dtype=np.float64))
    rays = np.stack([u, v, np.ones_like(u)], axis=-1) @ np.linalg.inv(K).T
    return rays / np.linalg.norm(rays, axis=-1, keepdims=True)


def _velo_points(depth: np.ndarray, K: np.ndarray, velo_to_cam: np.ndarray, mask: np.ndarray) -> np.ndarray:
    """(N, 3) velodyne points of the pixels in ``mask`` of a depth map along the rays of (K, velo_to_cam)."""
    cam = _rays(K, depth.shape[1], depth.shape[0])[mask] * depth[mask][:, None]
    to_velo = np.linalg.inv(velo_to_cam)
    return cam @ to_velo[:3, :3].T + to_velo[:3, 3]


def test_depth_3_is_the_distance_along_camera_3_rays(tree: Path, renderer: Renderer) -> None:
    """depth_3 back-projected with calib.txt's P3 and Tr lies on the world's surfaces (exact to the mm).

    On every 20th pixel closer than 60 m of frames 0 and 3, measured: 100 % of the points have free
    space 3 mm in front and 99.96-99.98 % an occupied voxel 3 mm behind; the same depths put at
    camera 2's position give 91-92 % free in front and 39-44 % occupied behind.
    """
    world = renderer.world
    calib = read_calib(tree / f"sequences/{SEQ}/calib.txt")
    for frame in (0, 3):
        depth = read_depth(depth_path(tree, SEQ, frame, "image_3")).astype(np.float64)
        assert depth.shape == (185, 610)
        mask = np.isfinite(depth) & (depth < 60)
        assert mask.mean() > 0.5
        mask[:, np.arange(610) % 5 != 0] = False
        mask[np.arange(185) % 4 != 0] = False
        boxes = world.boxes_at(frame)
        fractions = []
        for velo_to_cam in (calib.velo_to_cam3, calib.velo_to_cam2):  # the right pose, then a wrong one
            pts = _velo_points(depth, calib.K3, velo_to_cam, mask)
            p = pts @ world.world_from_velo(frame)[:3, :3].T + world.world_from_velo(frame)[:3, 3]
            centre = world.world_from_velo(frame) @ np.linalg.inv(velo_to_cam) @ np.array([0, 0, 0, 1.0])
            dirs = p - centre[:3]
            dirs /= np.linalg.norm(dirs, axis=1, keepdims=True)
            before = _world_raw_at(p - 0.003 * dirs, boxes, world)
            after = _world_raw_at(p + 0.003 * dirs, boxes, world)
            fractions.append(((before == 0).mean(), (after != 0).mean()))
        (free, occupied), (_, occupied_wrong) = fractions
        assert free > 0.999 and occupied > 0.995, (frame, fractions)
        assert occupied_wrong < 0.7, (frame, fractions)


def test_points_projected_with_p3_land_where_depth_3_says(tree: Path) -> None:
    """Surface points of depth_2, projected with P3 @ Tr, find depth_3 equal to their distance from camera 3.

    Measured (bilinear depth_3 at the projection, frames 1 and 2): median relative difference
    2.2e-5 (the mm rounding), 93.9-94.1 % of the points within 0.1 % (the rest: occluded in camera
    3 or at depth edges). Rendering camera 3 with its x offset 3 % short (1.6 cm) gives a median of
    9.6e-5 and 83-84 % within 0.1 %; 10 % short, a median of 2.8e-4.
    """
    calib = read_calib(tree / f"sequences/{SEQ}/calib.txt")
    for frame in (1, 2):
        d2 = read_depth(depth_path(tree, SEQ, frame)).astype(np.float64)
        d3 = read_depth(depth_path(tree, SEQ, frame, "image_3")).astype(np.float64)
        h, w = d2.shape
        velo = _velo_points(d2, calib.K2, calib.velo_to_cam2, np.isfinite(d2) & (d2 < 40))
        homo = np.c_[velo, np.ones(len(velo))].T
        p = calib.P3 @ calib.Tr @ homo
        u3, v3 = p[0] / p[2], p[1] / p[2]
        dist3 = np.linalg.norm((calib.velo_to_cam3 @ homo)[:3], axis=0)
        u0, v0 = np.floor(u3).astype(int), np.floor(v3).astype(int)
        inside = (u0 >= 0) & (u0 < w - 1) & (v0 >= 0) & (v0 < h - 1)
        a, b, u0, v0 = u3[inside] - u0[inside], v3[inside] - v0[inside], u0[inside], v0[inside]
        with np.errstate(invalid="ignore"):  # inf (sky) next to a hit
            at = (d3[v0, u0] * (1 - a) * (1 - b) + d3[v0, u0 + 1] * a * (1 - b) + d3[v0 + 1, u0] * (1 - a) * b
                  + d3[v0 + 1, u0 + 1] * a * b)
            rel = np.abs(at - dist3[inside]) / dist3[inside]
        assert inside.sum() > 50_000
        assert np.nanmedian(rel) < 6e-5 and (rel < 1e-3).mean() > 0.9, (frame, np.nanmedian(rel), (rel < 1e-3).mean())


def test_noise_free_radiance_agrees_at_the_stereo_disparity(renderer: Renderer) -> None:
    """Camera 3's noise-free radiance at u - f B / Z equals camera 2's at u (B from P2, P3 alone).

    Measured on frame 2 of the synthetic-street-3 world (pixels closer than 40 m whose shifted
    position is within 0.15 px of a pixel centre): median relative difference 0.67 % at the
    disparity, 1.68 % / 2.07 % one pixel off (-1 / +1), 10.7 % with no shift (frames 1 and 3: 0.51 /
    0.63 % at the disparity). Version 2's world gave 0.136 %; version 3's finer ground textures (grass
    and asphalt speckle at 6-12 cycles a metre, point-sampled) differ more between the two
    cameras' pixels; a 0.05 px window gives the same median, and pixels whose depth agrees in both
    cameras have 0.64 %.
    """
    calib = renderer.calib
    K, fx, baseline = calib.K2, calib.K2[0, 0], calib.stereo_baseline_m
    r2, d2 = renderer.radiance(2, camera=2)
    r3, _ = renderer.radiance(2, camera=3)
    h, w = d2.shape
    u, v = np.meshgrid(np.arange(w), np.arange(h))
    z = d2 * _rays(K, w, h)[..., 2]  # depth along the optical axis
    near = np.isfinite(z) & (z < 40)

    def median_difference(shift: np.ndarray) -> float:
        u3 = u - shift
        iu = np.rint(u3).astype(int)
        m = near & (iu >= 0) & (iu < w) & (np.abs(u3 - iu) < 0.15)
        a, b = r2[m], r3[v[m], iu[m]]
        return float(np.median(np.abs(a - b).sum(-1) / np.maximum(a.sum(-1), 1e-6)))

    with np.errstate(divide="ignore"):
        disparity = np.where(near, fx * baseline / z, 0.0)
    right = median_difference(disparity)
    off = [median_difference(disparity + e) for e in (-1.0, 1.0)]
    assert right < 0.01, right
    assert min(off) > 2 * right and median_difference(np.zeros_like(disparity)) > 0.05, (right, off)


class _NoNoise:
    """Stands for a generator whose normal draws are all 0 (the noise-free image)."""

    def standard_normal(self, shape: tuple[int, ...], dtype: type = np.float64) -> np.ndarray:
        return np.zeros(shape, dtype=dtype)


def test_each_camera_draws_its_own_sensor_noise(tree: Path, renderer: Renderer) -> None:
    """image_2 uses stream STREAM_SENSOR (unchanged), image_3 STREAM_SENSOR_RIGHT; their noise is uncorrelated.

    Measured on frame 1: noise residuals of 1.57 grey levels (std) in both images, correlation
    0.004 at equal pixel indices (the same draw would give about 1).
    """
    frame = 1
    stream = {2: STREAM_SENSOR, 3: STREAM_SENSOR_RIGHT}
    residual = {}
    for camera in (2, 3):
        written = read_image(image_path(tree, SEQ, frame, f"image_{camera}"))
        again, _ = renderer.render(frame, sequence_rng(CONFIG.seed, "val", 0, stream[camera], frame), camera=camera)
        np.testing.assert_array_equal(written, again)
        clean, _ = renderer.render(frame, _NoNoise(), camera=camera)  # type: ignore[arg-type]
        residual[camera] = written.astype(np.float64) - clean
        assert 1.0 < residual[camera].std() < 8.0
    assert abs(np.corrcoef(residual[2].ravel(), residual[3].ravel())[0, 1]) < 0.1
    same_stream, _ = renderer.render(frame, sequence_rng(CONFIG.seed, "val", 0, STREAM_SENSOR, frame), camera=3)
    assert not np.array_equal(same_stream, read_image(image_path(tree, SEQ, frame, "image_3")))


def test_sgbm_depth_from_calib_alone_matches_depth_2(tree: Path) -> None:
    """OpenCV's semi-global matcher on (image_2, image_3), depth f B / d from calib.txt, against depth_2.

    StereoSGBM 3-way, blockSize 5, 64 disparities at 610 px (nearest matchable depth f B / 64 =
    3.1 m), P1 = 8*3*25, P2 = 32*3*25, uniqueness 10, speckle 50/2, disp12MaxDiff 1. Over the
    pixels closer than 40 m (depth_2) of the 4 frames, measured: median relative depth error
    2.64 % (per frame 2.1-3.0 %), coverage (a valid disparity) 89.3 % (per frame 87-91 %). On the
    default world (every 5th frame, 120 frames) the per-frame median error is 2.9 % (worst 4.7 %)
    and the coverage 78 % (worst 65 %).
    """
    errors, covered, near_total = [], 0, 0
    for frame in list_frames(tree, SEQ):
        calib = read_calib(tree / f"sequences/{SEQ}/calib.txt")
        fx, baseline = calib.P2[0, 0], (calib.P2[0, 3] - calib.P3[0, 3]) / calib.P2[0, 0]
        left = read_image(image_path(tree, SEQ, frame, "image_2"))
        right = read_image(image_path(tree, SEQ, frame, "image_3"))
        truth = read_depth(depth_path(tree, SEQ, frame))
        sgbm = cv2.StereoSGBM_create(minDisparity=0, numDisparities=64, blockSize=5, P1=8 * 3 * 25, P2=32 * 3 * 25,
                                     uniquenessRatio=10, speckleWindowSize=50, speckleRange=2, disp12MaxDiff=1,
                                     mode=cv2.STEREO_SGBM_MODE_SGBM_3WAY)
        disparity = sgbm.compute(left, right).astype(np.float64) / 16.0
        h, w = truth.shape
        u, v = np.meshgrid(np.arange(w), np.arange(h))
        ray_length = np.sqrt(((u - calib.P2[0, 2]) / fx) ** 2 + ((v - calib.P2[1, 2]) / calib.P2[1, 1]) ** 2 + 1)
        valid = disparity > 0
        depth = fx * baseline / np.where(valid, disparity, 1.0) * ray_length
        near = truth < 40
        ok = near & valid
        errors.append(np.abs(depth[ok] - truth[ok]) / truth[ok])
        covered += ok.sum()
        near_total += near.sum()
    error = float(np.median(np.concatenate(errors)))
    coverage = covered / near_total
    assert error < 0.05 and coverage > 0.7, (error, coverage)


def test_manifest_and_reader_list_both_cameras(tree: Path, tmp_path: Path) -> None:
    manifest = json.loads((tree / "manifest.json").read_text())
    assert manifest["cameras"] == {SEQ: ["image_2", "image_3"]}
    assert manifest["generator"]["version"] == "synthetic-street-3"
    assert cameras_for(*resolve_tree(tree)) == {SEQ: ["image_2", "image_3"]}
    assert sequence_cameras(tree, SEQ) == ["image_2", "image_3"]
    check_stereo_sequence(tree, SEQ)
    assert list_frames(tree, SEQ, "image_3") == list(range(CONFIG.frames_per_sequence))
    # a real tree: with image_3, then without (a manifest that records none is looked up in the tree)
    real = tmp_path / "kitti"
    shutil.copytree(tree / f"sequences/{SEQ}", real / "sequences/08")
    with_right = prepare_real_manifest(real, {"train": [], "calib": [], "val": ["08"]}, VoxelGrid())
    assert with_right["cameras"] == {"08": ["image_2", "image_3"]}
    shutil.rmtree(real / "sequences/08/image_3")
    left_only = prepare_real_manifest(real, {"train": [], "calib": [], "val": ["08"]}, VoxelGrid())
    assert left_only["cameras"] == {"08": ["image_2"]} and left_only["content_hash"] != with_right["content_hash"]
    old = {k: v for k, v in with_right.items() if k != "cameras"}
    assert cameras_for(real, old) == {"08": ["image_2"]}
