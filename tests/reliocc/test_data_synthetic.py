"""The synthetic world: exact ray casting, depth that agrees with the voxels, determinism, validity."""

from __future__ import annotations

import json
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from reliocc.classes import RAW_ID, remap_lut
from reliocc.data.dataset import OccupancyDataset
from reliocc.data.manifest import resolve_tree
from reliocc.data.semantickitti import read_bits, read_depth, read_raw_labels
from reliocc.data.synthetic.config import SyntheticConfig
from reliocc.data.synthetic.writer import generate_dataset
from reliocc.data.synthetic.boxes import BoxBuilder, BoxSet
from reliocc.data.synthetic.raycast import GROUND, NO_HIT, OrthoView, PinholeView, cast
from reliocc.data.synthetic.render import render_frame
from reliocc.data.synthetic.rig import kitti_calib
from reliocc.data.synthetic.street import build_world
from reliocc.errors import ConfigError

SMALL = dict(seed=3, sequences={"train": 1, "calib": 0, "val": 1}, frames_per_sequence=6, label_every=5,
             image_width=160, image_height=48, grid=(64, 64, 8), sweep_step_m=4.0)


@pytest.fixture(scope="module")
def tree(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("synthetic") / "tree"
    generate_dataset(out, SyntheticConfig(**SMALL), workers=1)
    return out


def _random_boxes(rng: np.random.Generator, n: int) -> BoxSet:
    b = BoxBuilder(step=0.2)
    for _ in range(n):
        lo = rng.uniform([2, -6, 0], [20, 6, 3])
        b.add(tuple(lo), tuple(lo + rng.uniform(0.2, 3, 3)), raw=10, material=0, colour=(0.5, 0.5, 0.5), seed=1)
    return b.build()


def _naive_cast(origins: np.ndarray, dirs: np.ndarray, boxes: BoxSet, step: float
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Every ray against every box: (t, index, graze) where graze marks hits that only touch an edge."""
    t = np.full(dirs.shape[:-1], np.inf)
    graze = np.zeros(dirs.shape[:-1], dtype=bool)
    down = dirs[..., 2] < 0
    tg = np.where(down & (origins[..., 2] > 0), -origins[..., 2] / np.where(down, dirs[..., 2], -1), np.inf)
    t = np.where(np.isfinite(tg), tg, t)
    index = np.where(np.isfinite(tg), GROUND, NO_HIT)
    for i in range(len(boxes)):
        lo, hi = boxes.lo[i] * step, boxes.hi[i] * step
        with np.errstate(divide="ignore", invalid="ignore"):
            t0, t1 = (lo - origins) / dirs, (hi - origins) / dirs
        near = np.nanmax(np.minimum(t0, t1), axis=-1)
        far = np.nanmin(np.maximum(t0, t1), axis=-1)
        touches = np.abs(far - near) < 1e-9 * np.maximum(1.0, np.abs(near))
        graze |= touches & (near > 0) & (near < t + 1e-9)
        hit = (near <= far) & (near > 0) & (near < t)
        t = np.where(hit, near, t)
        index = np.where(hit, i, index)
    return t, index, graze


def _assert_same_hits(hit, t: np.ndarray, index: np.ndarray, graze: np.ndarray) -> None:
    """Equal depth and box everywhere but where a ray merely grazes a box edge (rounding decides)."""
    differ = ~np.isclose(hit.t, t, rtol=1e-12, atol=0) | ((hit.index != index) & ~np.isclose(hit.t, t))
    assert not (differ & ~graze).any()
    assert differ.mean() < 0.01


def test_pinhole_cast_equals_brute_force() -> None:
    rng = np.random.default_rng(0)
    boxes = _random_boxes(rng, 40)
    K = np.array([[40.0, 0, 31.5], [0, 40.0, 15.5], [0, 0, 1]])
    M = np.array([[0, -1.0, 0], [0, 0, -1.0], [1.0, 0, 0]])  # looking along +x
    view = PinholeView(K=K, M=M, centre=np.array([0.0, 0.3, 1.7]), width=64, height=32)
    hit = cast(view, boxes, 0.2)
    t, index, graze = _naive_cast(np.broadcast_to(view.centre, hit.dirs.shape), hit.dirs, boxes, 0.2)
    _assert_same_hits(hit, t, index, graze)
    assert (hit.index >= 0).sum() > 200


def test_ortho_cast_equals_brute_force() -> None:
    rng = np.random.default_rng(1)
    boxes = _random_boxes(rng, 30)
    view = OrthoView(base=np.array([0.0, -8.0, 20.0]), du=np.array([0.5, 0, 0]), dv=np.array([0, 0.5, 0]),
                     direction=np.array([0.3, 0.2, -1.0]) / np.linalg.norm([0.3, 0.2, -1.0]), width=50, height=32)
    hit = cast(view, boxes, 0.2)
    t, index, graze = _naive_cast(hit.origins, hit.dirs, boxes, 0.2)
    _assert_same_hits(hit, t, index, graze)
    assert (hit.index >= 0).sum() > 200


def _world_raw_at(points: np.ndarray, boxes: BoxSet, world, step: float) -> np.ndarray:
    """Raw class of the world at points: the box containing it, the ground layer below z = 0, else 0."""
    raw = np.zeros(len(points), dtype=np.int64)
    below = points[:, 2] < 0
    raw[below] = world.ground.raw_at(points[below, 0], points[below, 1], step)
    inside = np.all((points[:, None] >= boxes.lo[None] * step) & (points[:, None] < boxes.hi[None] * step), axis=2)
    has = inside.any(axis=1)
    raw[has] = boxes.raw[inside[has].argmax(axis=1)]
    return raw


@pytest.mark.parametrize("camera", [2, 3])
def test_rendered_depth_is_the_distance_to_the_first_occupied_voxel(camera: int) -> None:
    world = build_world(np.random.default_rng(5), frames=20, label_every=5, grid_voxel=0.4)
    calib = kitti_calib(122, 37)
    image, depth = render_frame(world, 10, calib, 122, 37, rng=np.random.default_rng(0), camera=camera)
    assert image.shape == (37, 122, 3) and image.dtype == np.uint8
    from reliocc.data.synthetic.rig import camera_view

    view = camera_view(calib, world.world_from_velo(10), 122, 37, camera=camera)
    velo = np.linalg.inv(world.world_from_velo(10)) @ np.append(view.centre, 1.0)
    np.testing.assert_allclose((calib.velo_to_cam3 if camera == 3 else calib.velo_to_cam2) @ velo, [0, 0, 0, 1],
                               atol=1e-9)  # the view's centre is the camera's origin of the calibration
    dirs = view.directions()
    hit = np.isfinite(depth)
    assert 0.5 < hit.mean() < 1.0  # ground and buildings, some sky
    p = view.centre + depth[hit][:, None] * dirs[hit]
    boxes = world.boxes_at(10)
    before = _world_raw_at(p - 1e-4 * dirs[hit], boxes, world, world.step)
    after = _world_raw_at(p + 1e-4 * dirs[hit], boxes, world, world.step)
    assert (before == 0).all(), "the ray crossed an occupied voxel before its depth"
    assert (after != 0).all(), "the voxel just behind the depth is not occupied"
    # sky pixels look up and hit nothing
    assert (dirs[~hit][:, 2] > -1e-9).all()


def test_depth_files_agree_with_stored_voxels(tree: Path) -> None:
    """Back-project every pixel's depth with the dataset's camera geometry into the stored label grid."""
    root, _ = resolve_tree(tree)
    ds = OccupancyDataset(root, ["01"], window=1, image_size=(160, 48), grid_downsample=1)
    sample = ds[1]  # frame 5, with frame 4 before it
    K = sample.intrinsics.double().numpy()
    raw = read_raw_labels(root / "sequences/01/voxels/000005.label", ds.grid)
    for t, frame in enumerate((4, 5)):
        depth = read_depth(root / f"sequences/01/depth_2/{frame:06d}.png").astype(np.float64)
        v, u = np.nonzero(np.isfinite(depth) & (depth < 60))
        rays = np.linalg.solve(K, np.stack([u, v, np.ones_like(u)]).astype(np.float64)).T
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        cam = rays * (depth[v, u][:, None] + 0.01)  # 1 cm behind the surface (depth is in whole mm)
        to_velo = np.linalg.inv(sample.velo_to_cam[t].double().numpy())
        pts = cam @ to_velo[:3, :3].T + to_velo[:3, 3]
        idx = np.floor((pts - np.array(ds.grid.origin)) / ds.grid.voxel_size).astype(int)
        ok = np.all((idx >= 0) & (idx < np.array(ds.grid.shape)), axis=1)
        occupied = raw[idx[ok, 0], idx[ok, 1], idx[ok, 2]] != 0
        assert ok.sum() > 1000
        # the current frame holds every object where it is; one frame earlier, moving ones were elsewhere
        assert occupied.mean() > (0.999 if frame == 5 else 0.95), (frame, occupied.mean())


def test_invalid_mask_hides_interiors_and_keeps_the_street(tree: Path) -> None:
    root, _ = resolve_tree(tree)
    grid = OccupancyDataset(root, ["00"], window=0, image_size=(160, 48), grid_downsample=1).grid
    lut = remap_lut()
    raw = read_raw_labels(root / "sequences/00/voxels/000000.label", grid)
    invalid = read_bits(root / "sequences/00/voxels/000000.invalid", grid)
    occupancy = read_bits(root / "sequences/00/voxels/000000.bin", grid)
    train = lut[raw]
    building = train == 13
    interior = building.copy()
    for axis in range(3):
        for shift in (1, -1):
            interior &= np.roll(building, shift, axis=axis)
    assert interior.sum() > 50 and invalid[interior].mean() > 0.9
    near = np.zeros(grid.shape, dtype=bool)
    near[:8, 28:36, :] = True  # the road ahead of the car, 6 m wide, 6 m long
    assert (~invalid[near]).mean() > 0.95
    assert occupancy.any() and (raw[occupancy] != 0).mean() > 0.95  # scan hits lie in occupied voxels
    assert {RAW_ID["road"], RAW_ID["building"]} <= set(np.unique(raw).tolist())


def test_objects_of_the_street_never_overlap() -> None:
    for seed in range(3):
        world = build_world(np.random.default_rng(seed), frames=30, label_every=5, grid_voxel=0.4)
        end = int(round(world.x_range[1] / world.step)) - 40
        for frame in (-10, 0, 29, 50):
            b = world.boxes_at(frame)
            lo, hi = b.lo.copy(), b.hi.copy()
            lo[:, 0], hi[:, 0] = np.maximum(lo[:, 0], 40), np.minimum(hi[:, 0], end)  # the end walls aside
            overlap = (np.minimum(hi[:, None], hi[None]) - np.maximum(lo[:, None], lo[None])).clip(0).prod(-1) > 0
            np.fill_diagonal(overlap, False)
            assert not (overlap & (b.seed[:, None] != b.seed[None])).any(), (seed, frame)


def test_same_seed_same_bytes_across_processes_and_worker_counts(tree: Path, tmp_path: Path) -> None:
    other = tmp_path / "other"
    code = ("import sys; from reliocc.data.synthetic.config import SyntheticConfig; "
            "from reliocc.data.synthetic.writer import generate_dataset; "
            f"generate_dataset(sys.argv[1], SyntheticConfig(**{SMALL!r}), workers=2)")
    subprocess.run([sys.executable, "-c", code, str(other)], check=True)
    a = json.loads((tree / "manifest.json").read_text())
    b = json.loads((other / "manifest.json").read_text())
    assert a == b and a["content_hash"].startswith("sha256:")
    assert (tree / "manifest.json").read_bytes() == (other / "manifest.json").read_bytes()
    for rel in ("sequences/01/image_2/000003.png", "sequences/01/image_3/000003.png", "sequences/00/depth_3/000004.png",
                "sequences/00/voxels/000005.label", "sequences/00/poses.txt"):
        assert (tree / rel).read_bytes() == (other / rel).read_bytes()


def test_another_seed_gives_another_world(tmp_path: Path, tree: Path) -> None:
    config = SyntheticConfig(**{**SMALL, "seed": 4, "sequences": {"train": 0, "calib": 0, "val": 1},
                                "frames_per_sequence": 1})
    manifest = generate_dataset(tmp_path / "s4", config)
    assert manifest["content_hash"] != json.loads((tree / "manifest.json").read_text())["content_hash"]
    assert manifest["splits"]["val"]["labelled_frames"] == 1


def test_manifest_records_grid_splits_and_histograms(tree: Path) -> None:
    m = json.loads((tree / "manifest.json").read_text())
    assert m["grid"] == {"shape": [64, 64, 8], "voxel_size": 0.8, "origin": [0.0, -25.6, -2.0]}
    assert m["splits"]["train"]["sequences"] == ["00"] and m["splits"]["val"]["sequences"] == ["01"]
    assert m["splits"]["calib"] == {"sequences": [], "frames": 0, "labelled_frames": 0,
                                    "class_histogram": {**{k: 0 for k in m["splits"]["calib"]["class_histogram"]}}}
    hist = m["splits"]["val"]["class_histogram"]
    assert sum(hist.values()) == 2 * 64 * 64 * 8 and hist["road"] > 0 and hist["ignore"] > 0
    assert m["generator"]["seed"] == 3 and "workers" not in m["generator"]
    assert m["num_files"] == len([p for p in tree.rglob("*") if p.is_file()]) - 2  # the manifest and the owner marker
    assert m["cameras"] == {"00": ["image_2", "image_3"], "01": ["image_2", "image_3"]}
    for seq in ("00", "01"):
        for folder in ("image_2", "depth_2", "image_3", "depth_3"):
            assert len(list((tree / "sequences" / seq / folder).glob("*.png"))) == 6, (seq, folder)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"grid": (128, 128, 8)}, "non-cubic"),
        ({"grid": (96, 96, 12)}, "whole multiple"),
        ({"seed": -1}, "seed"),
        ({"sequences": {"train": 1, "val": 1}}, "calib"),
        ({"image_width": 4}, "too small"),
    ],
)
def test_config_errors(change: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        SyntheticConfig(**{**SMALL, **change})
