"""The synthetic world: exact ray casting of oriented boxes, depth that agrees with the voxels, a drive
that turns, pitches and rolls over ground that climbs, validity, determinism, configuration."""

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
from reliocc.data.semantickitti import read_bits, read_depth, read_poses, read_raw_labels
from reliocc.data.synthetic import transforms as tf
from reliocc.data.synthetic.boxes import BoxBuilder, BoxSet
from reliocc.data.synthetic.config import SyntheticConfig
from reliocc.data.synthetic.ego import ground_heights, TRACK_M, WHEELBASE_M
from reliocc.data.synthetic.raycast import FLOOR, NO_HIT, OrthoView, PinholeView, cast, cast_rays, surface
from reliocc.data.synthetic.render import render_frame
from reliocc.data.synthetic.rig import camera_view, kitti_calib
from reliocc.data.synthetic.roads import PlanCurve, Profile
from reliocc.data.synthetic.street import build_world
from reliocc.data.synthetic.writer import generate_dataset
from reliocc.errors import ConfigError

SMALL = dict(seed=3, sequences={"train": 1, "calib": 0, "val": 1}, frames_per_sequence={"train": 11, "calib": 11, "val": 8},
             first_label={"train": 0, "calib": 0, "val": 7}, label_every=5, image_width=160, image_height=48,
             grid=(64, 64, 8), sweep_step_m=4.0)


@pytest.fixture(scope="module")
def tree(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("synthetic") / "tree"
    generate_dataset(out, SyntheticConfig(**SMALL), workers=1)
    return out


def _random_boxes(rng: np.random.Generator, n: int) -> BoxSet:
    sets = []
    for _ in range(n):
        b = BoxBuilder()
        size = rng.uniform(0.1, 3.0, 3)
        b.add(-size / 2, size / 2, raw=10, material=0, colour=(0.5, 0.5, 0.5), seed=1)
        R = tf.rotation_zyx(rng.uniform(-3, 3), rng.uniform(-0.4, 0.4), rng.uniform(-0.4, 0.4))
        sets.append(b.build().placed(R, rng.uniform([2, -6, -1], [25, 6, 3])))
    return BoxSet.concat(sets)


def _world_raw_at(points: np.ndarray, boxes: BoxSet, world, step=None) -> np.ndarray:
    """Raw class of the world at points (N, 3): the last box holding the point, 'terrain' below the floor, else 0."""
    raw = np.zeros(len(points), dtype=np.int64)
    raw[points[:, 2] < world.floor_z] = RAW_ID["terrain"]
    lo, hi = boxes.bounds()
    for a in range(0, len(points), 256):
        p = points[a:a + 256]
        near = np.flatnonzero(np.all((lo[None] <= p[:, None]) & (p[:, None] <= hi[None]), axis=2).any(axis=0))
        if not near.size:
            continue
        local = tf.apply_rotation(np.swapaxes(boxes.rot[near], -1, -2)[None], p[:, None] - boxes.pos[near][None])
        inside = np.all((local >= boxes.lo[near][None]) & (local < boxes.hi[near][None]), axis=2)
        has = inside.any(axis=1)
        last = inside.shape[1] - 1 - np.argmax(inside[:, ::-1], axis=1)
        raw[a:a + 256][has] = boxes.raw[near[last[has]]]
    return raw


# ----------------------------------------------------------------------------- exact casting


def test_pinhole_cast_equals_brute_force() -> None:
    rng = np.random.default_rng(0)
    boxes = _random_boxes(rng, 60)
    K = np.array([[40.0, 0, 31.5], [0, 40.0, 15.5], [0, 0, 1]])
    M = tf.matmul(np.array([[0, -1.0, 0], [0, 0, -1.0], [1.0, 0, 0]]), tf.rotation_zyx(0.1, -0.05, 0.03).T)
    view = PinholeView(K=K, M=M, centre=np.array([0.0, 0.3, 1.7]), width=64, height=32)
    for small_area in (0, 64, 10**6):  # every box in the loop, the default split, every box in the vectorised pass
        hit = cast(view, boxes, small_area=small_area)
        t, index = cast_rays(hit.rays.origins.reshape(-1, 3), hit.rays.dirs.reshape(-1, 3), boxes)
        np.testing.assert_allclose(hit.t.reshape(-1), t, rtol=1e-12)
        assert (hit.index.reshape(-1) == index).mean() > 0.999  # ties at shared faces may go either way
    assert (hit.index >= 0).sum() > 500


def test_ortho_cast_equals_brute_force_and_continues_a_map() -> None:
    rng = np.random.default_rng(1)
    boxes = _random_boxes(rng, 40)
    view = OrthoView(base=np.array([0.0, -8.0, 20.0]), du=np.array([0.25, 0, 0]), dv=np.array([0, 0.25, 0]),
                     direction=np.array([0.3, 0.2, -1.0]), width=120, height=64)
    hit = cast(view, boxes)
    t, index = cast_rays(hit.rays.origins.reshape(-1, 3), hit.rays.dirs.reshape(-1, 3), boxes)
    np.testing.assert_allclose(hit.t.reshape(-1), t, rtol=1e-12)
    assert np.isfinite(t).mean() > 0.1
    first = cast(view, boxes.select(np.arange(20)))
    both = cast(view, boxes.select(np.arange(20, 40)), initial_t=first.t, rays=first.rays)
    np.testing.assert_allclose(both.t, hit.t, rtol=1e-12)


def test_surface_normals_are_the_hit_faces() -> None:
    b = BoxBuilder()
    b.add((-1, -1, 0), (1, 1, 2), raw=10, material=0, colour=(0.5, 0.5, 0.5), seed=1)
    box = b.build().placed(tf.rotation_zyx(0.5), np.array([5.0, 0.0, 0.0]))
    origins = np.array([[0.0, 0.0, 1.0], [5.0, 0.0, 9.0]])
    dirs = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0]])
    t, index = cast_rays(origins, dirs, box)
    assert (index == 0).all() and t[1] == pytest.approx(7.0)
    view = OrthoView(base=np.array([4.0, -0.5, 9.0]), du=np.array([0.5, 0, 0]), dv=np.array([0, 0.5, 0]),
                     direction=np.array([0.0, 0.0, -1.0]), width=3, height=3)
    s = surface(cast(view, box, floor_z=-1.0), box)
    on = s.index == 0
    assert on.sum() >= 6 and (s.index[~on] == FLOOR).all()
    np.testing.assert_allclose(s.normal, np.tile([0, 0, 1.0], (9, 1)), atol=1e-12)  # the top face, and the floor
    np.testing.assert_allclose(s.local[on, 2], 2.0, atol=1e-9)


def test_floor_catches_rays_between_boxes() -> None:
    view = OrthoView(base=np.array([0.0, 0.0, 5.0]), du=np.array([1.0, 0, 0]), dv=np.array([0, 1.0, 0]),
                     direction=np.array([0.0, 0.0, -1.0]), width=4, height=4)
    hit = cast(view, BoxSet.empty(), floor_z=-2.0)
    assert (hit.index == FLOOR).all() and np.allclose(hit.t, 7.0)
    assert (cast(view, BoxSet.empty()).index == NO_HIT).all()


# ----------------------------------------------------------------------------- streets and the drive


def test_plan_curve_maps_street_coordinates_both_ways() -> None:
    curve = PlanCurve((10.0, 5.0), 0.3, (40.0, 30.0, 50.0), (0.0, 1 / 60.0, -1 / 90.0))
    s = np.linspace(-10.0, 130.0, 200)
    d = np.linspace(-12.0, 12.0, 200)
    x, y = curve.point(s, d)
    s2, d2 = curve.locate(x, y)
    np.testing.assert_allclose(s2, s, atol=1e-9)
    np.testing.assert_allclose(d2, d, atol=1e-9)
    _, _, h = curve.at(np.array([0.0, 40.0, 70.0, 120.0]))
    np.testing.assert_allclose(h, [0.3, 0.3, 0.3 + 0.5, 0.3 + 0.5 - 50 / 90.0], atol=1e-12)


def test_profile_integrates_its_grade() -> None:
    p = Profile(z0=1.0, knots=(0.0, 20.0, 60.0, 100.0), grades=(0.05, 0.05, -0.03, -0.03))
    s = np.linspace(-5.0, 120.0, 5001)
    z = p.z(s)
    np.testing.assert_allclose(np.gradient(z, s)[1:-1], p.grade(s)[1:-1], atol=1e-4)
    assert p.z(20.0) == pytest.approx(2.0) and p.z(60.0) == pytest.approx(2.0 + 40 * 0.01)


def _attitude(poses: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    R = poses[:, :3, :3]
    yaw = np.degrees(np.unwrap(np.arctan2(R[:, 1, 0], R[:, 0, 0])))
    pitch = np.degrees(-np.arcsin(R[:, 2, 0]))
    roll = np.degrees(np.arctan2(R[:, 2, 1], R[:, 2, 2]))
    return yaw, pitch, roll


def test_the_car_turns_pitches_and_rolls_smoothly_on_the_ground() -> None:
    """Over many drives: heading changes of tens of degrees, pitch and roll of a few degrees that change
    by a fraction of a degree per frame, the velodyne 1.5-2 m above the tiles under the car."""
    turned = 0
    heights = []
    for seed in range(24):
        world = build_world(np.random.default_rng(seed), frames=30)
        yaw, pitch, roll = _attitude(world.poses)
        turned += (yaw.max() - yaw.min()) >= 15.0
        assert np.abs(pitch).max() < 9.0 and np.abs(roll).max() < 8.0, seed
        assert np.abs(np.diff(pitch)).max() < 1.5 and np.abs(np.diff(roll)).max() < 1.5, seed
        tiles = world.static.select(world.static.params[:, 3] <= -1.0)
        below = ground_heights(tiles, world.poses[:, :2, 3])
        assert np.isfinite(below).all(), seed
        heights.append(world.poses[:, 2, 3] - below)
        # the body rests on four wheels: none of them floats or sinks more than a few cm
        R, t = world.poses[:, :3, :3], world.poses[:, :3, 3]
        for fx, fy in ((1, 1), (1, -1), (-1, 1), (-1, -1)):
            wheel = t[:, :2] + fx * WHEELBASE_M / 2 * R[:, :2, 0] + fy * TRACK_M / 2 * R[:, :2, 1]
            assert np.isfinite(ground_heights(tiles, wheel)).all(), seed
    heights = np.concatenate(heights)
    assert 1.4 < heights.min() and heights.max() < 2.05
    assert turned >= 8


def test_val_streets_turn_and_their_ground_climbs() -> None:
    """The issue's pose checks on the default profile's val streets (params.yaml's ``data.synthetic``).

    Heading: >= 15 degrees within a street in >= 1/3 of the streets (measured: see docs/dataset.md).
    Ground: the height of the ground tiles under a 32 x 32 grid of columns over the labelled frame's
    grid, in that frame's velodyne coordinates, spreads (5th to 95th percentile) by >= 1 m in >= 1/3
    of the scans. Worlds only (poses and boxes; no images or labels): ~10 s for the 30 streets.
    """
    from reliocc.data.synthetic.config import sequence_rng

    config = _default_config()
    assert config.sequences["val"] >= 24  # the issue: >= 24 independent val streets
    xs = (np.arange(32) + 0.5) * 51.2 / 32
    ys = (np.arange(32) + 0.5) * 51.2 / 32 - 25.6
    cols = np.stack(np.meshgrid(xs, ys, indexing="ij"), axis=-1).reshape(-1, 2)
    turning, spreads = [], []
    for i in range(config.sequences["val"]):
        world = build_world(sequence_rng(config.seed, "val", i, "world"), frames=config.frames_of("val"))
        yaw, _, _ = _attitude(world.poses)
        turning.append(yaw.max() - yaw.min() >= 15.0)
        pose = world.poses[config.labelled_frames("val")[0]]
        points = tf.apply(pose, np.concatenate([cols, np.zeros((len(cols), 1))], axis=1))
        tiles = world.static.select(world.static.params[:, 3] <= -1.0)
        z_world = ground_heights(tiles, points[:, :2])
        ok = np.isfinite(z_world)
        local = tf.apply(tf.rigid_inverse(pose), np.concatenate([points[ok, :2], z_world[ok, None]], axis=1))
        spreads.append(np.percentile(local[:, 2], 95) - np.percentile(local[:, 2], 5))
    assert np.mean(turning) >= 1 / 3, np.mean(turning)
    assert np.mean(np.asarray(spreads) >= 1.0) >= 1 / 3, spreads


def _default_config() -> SyntheticConfig:
    import yaml

    from tests.params_sections import default_profile_text

    return SyntheticConfig(**yaml.safe_load(default_profile_text())["data"]["synthetic"])


def test_the_occupied_mass_is_not_mostly_ground() -> None:
    """The issue's class shares on the default world's first 8 val scans (labels only, no images; ~30 s).

    Ground (road, parking, sidewalk, other-ground, terrain) <= 45 % and vegetation >= 15 % of the valid
    occupied voxels of the model grid (stored grid / 2, SemanticKITTI's 1:N rule), as the evaluation
    counts them. All 30 val scans, by ``benchmarks/bench_world.py --truth-only``: docs/dataset.md.
    """
    from reliocc.classes import CLASS_NAMES, IGNORE, NUM_CLASSES
    from reliocc.data.downsample import downsample_labels
    from reliocc.data.synthetic.labels import label_frames
    from reliocc.data.synthetic.lidar import LidarSpec
    from reliocc.data.synthetic.writer import build_sequence_world

    config = _default_config()
    lut = remap_lut()
    support = np.zeros(NUM_CLASSES, dtype=np.int64)
    for i in range(8):
        world = build_sequence_world(config, "val", i)
        for fl in label_frames(world, config.stored_grid, config.labelled_frames("val"),
                               LidarSpec.for_voxel(config.stored_grid.voxel_size), fine_step=config.world_voxel):
            train = lut[fl.raw]
            train[fl.invalid] = IGNORE
            model = downsample_labels(train.astype(np.uint8), 2)
            support += np.bincount(model[model != IGNORE].astype(np.int64), minlength=NUM_CLASSES)[:NUM_CLASSES]
    occupied = support[1:].sum()
    ground = sum(support[CLASS_NAMES.index(n)] for n in ("road", "parking", "sidewalk", "other-ground", "terrain"))
    vegetation = support[CLASS_NAMES.index("vegetation")]
    assert occupied > 10_000
    assert ground / occupied <= 0.45 and vegetation / occupied >= 0.15, (ground / occupied, vegetation / occupied)


# ----------------------------------------------------------------------------- images, depth and voxels


@pytest.mark.parametrize("camera", [2, 3])
def test_rendered_depth_is_the_distance_to_the_first_surface(camera: int) -> None:
    world = build_world(np.random.default_rng(5), frames=20)
    calib = kitti_calib(122, 37)
    image, depth = render_frame(world, 10, calib, 122, 37, rng=np.random.default_rng(0), camera=camera)
    assert image.shape == (37, 122, 3) and image.dtype == np.uint8
    view = camera_view(calib, world.world_from_velo(10), 122, 37, camera=camera)
    velo = tf.apply(tf.rigid_inverse(world.world_from_velo(10)), view.centre[None])[0]
    np.testing.assert_allclose(tf.apply((calib.velo_to_cam3 if camera == 3 else calib.velo_to_cam2), velo[None])[0],
                               [0, 0, 0], atol=1e-9)  # the view's centre is the camera's origin of the calibration
    dirs = view.directions()
    hit = np.isfinite(depth)
    assert 0.5 < hit.mean() < 1.0  # ground and buildings, some sky
    p = view.centre + depth[hit][:, None] * dirs[hit]
    boxes = world.boxes_at(10)
    before = _world_raw_at(p - 1e-4 * dirs[hit], boxes, world)
    after = _world_raw_at(p + 1e-4 * dirs[hit], boxes, world)
    assert (before == 0).all(), "the ray crossed an occupied box before its depth"
    assert (after != 0).mean() > 0.998, "the point just behind the depth is not inside a box"


def test_depth_files_agree_with_stored_voxels(tree: Path) -> None:
    """Back-project every pixel's depth with the dataset's camera geometry into the stored label grid."""
    root, _ = resolve_tree(tree)
    for seq in ("00", "01"):
        ds = OccupancyDataset(root, [seq], window=1, image_size=(160, 48), grid_downsample=1)
        sample = ds[len(ds) - 1]
        frame = int(sample.frame)
        K = sample.intrinsics.double().numpy()
        raw = read_raw_labels(root / f"sequences/{seq}/voxels/{frame:06d}.label", ds.grid)
        depth = read_depth(root / f"sequences/{seq}/depth_2/{frame:06d}.png").astype(np.float64)
        v, u = np.nonzero(np.isfinite(depth) & (depth < 60))
        rays = np.linalg.solve(K, np.stack([u, v, np.ones_like(u)]).astype(np.float64)).T
        rays /= np.linalg.norm(rays, axis=1, keepdims=True)
        cam = rays * (depth[v, u][:, None] + 0.01)  # 1 cm behind the surface (depth is in whole mm)
        to_velo = np.linalg.inv(sample.velo_to_cam[-1].double().numpy())
        pts = cam @ to_velo[:3, :3].T + to_velo[:3, 3]
        idx = np.floor((pts - np.array(ds.grid.origin)) / ds.grid.voxel_size).astype(int)
        ok = np.all((idx >= 0) & (idx < np.array(ds.grid.shape)), axis=1)
        occupied = raw[idx[ok, 0], idx[ok, 1], idx[ok, 2]] != 0
        assert ok.sum() > 1000
        assert occupied.mean() > 0.999, (seq, occupied.mean())


def test_invalid_mask_hides_interiors_and_keeps_the_street(tree: Path) -> None:
    root, _ = resolve_tree(tree)
    grid = OccupancyDataset(root, ["00"], window=0, image_size=(160, 48), grid_downsample=1).grid
    train = remap_lut()[read_raw_labels(root / "sequences/00/voxels/000005.label", grid)]
    invalid = read_bits(root / "sequences/00/voxels/000005.invalid", grid)
    occupancy = read_bits(root / "sequences/00/voxels/000005.bin", grid)
    solid = train != 0
    building = train == 13
    interior = building.copy()
    for axis in range(3):
        for shift in (1, -1):
            interior &= np.roll(building, shift, axis=axis)
    assert interior.sum() > 20 and invalid[interior].mean() > 0.9, (interior.sum(), invalid[interior].mean())
    near = np.zeros(grid.shape, dtype=bool)
    near[:5, 29:35, :] = True  # just ahead of the car, 4 m long, 5 m wide
    assert (~invalid[near]).mean() > 0.95
    assert occupancy.any() and solid[occupancy].mean() > 0.95  # scan hits lie in occupied voxels
    assert 0.1 < invalid.mean() < 0.7


def test_poses_carry_heading_pitch_and_roll(tree: Path) -> None:
    root, _ = resolve_tree(tree)
    poses = read_poses(root / "sequences/00/poses.txt")
    np.testing.assert_allclose(poses[0], np.eye(4), atol=1e-9)
    R = poses[:, :3, :3]
    np.testing.assert_allclose(np.einsum("nij,nkj->nik", R, R), np.broadcast_to(np.eye(3), R.shape), atol=1e-6)
    assert np.abs(R[1:] - np.eye(3)).max() > 1e-3  # the camera turns or tilts between frames


def test_the_drive_never_runs_into_anything() -> None:
    """The ego's footprint (4.4 x 1.8 m around the velodyne) holds no box of another object in any frame."""
    for seed in range(6):
        world = build_world(np.random.default_rng(100 + seed), frames=30)
        for frame in range(0, 30, 3):
            boxes = world.boxes_at(frame)
            pose = world.poses[frame]
            xs, ys = np.meshgrid(np.linspace(-2.2, 2.2, 12), np.linspace(-0.9, 0.9, 5), indexing="ij")
            zs = np.linspace(-1.2, -0.3, 4)
            pts = np.stack(np.broadcast_arrays(xs[..., None], ys[..., None], zs), axis=-1).reshape(-1, 3)
            raw = _world_raw_at(tf.apply(pose, pts), boxes, world)
            ground = {RAW_ID[n] for n in ("road", "parking", "sidewalk", "terrain", "other-ground")}
            assert all(int(r) == 0 or int(r) in ground for r in raw), (seed, frame, set(raw.tolist()))


def test_moving_actors_never_overlap_each_other() -> None:
    for seed in range(4):
        world = build_world(np.random.default_rng(200 + seed), frames=30)
        for frame in (0, 15, 29):
            placed = [a.boxes for a in world.actors]
            boxes = world.dynamic_at(frame)
            owner = np.repeat(np.arange(len(placed)), [len(b) for b in placed])
            centres = tf.apply_rotation(boxes.rot, 0.5 * (boxes.lo + boxes.hi)) + boxes.pos
            raw = _world_raw_at(centres, boxes, world)
            assert (raw == boxes.raw).all()  # each box's centre is inside an actor's box of its own class
            for i in range(len(placed)):
                mine = owner == i
                others = boxes.select(~mine)
                if len(others):
                    assert (_world_raw_at(centres[mine], others, world) == 0).all(), (seed, frame, i)


# ----------------------------------------------------------------------------- determinism and the manifest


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


def test_another_seed_gives_another_world(tmp_path: Path, tree: Path) -> None:
    config = SyntheticConfig(**{**SMALL, "seed": 4, "sequences": {"train": 0, "calib": 0, "val": 1},
                                "frames_per_sequence": 1, "first_label": 0})
    manifest = generate_dataset(tmp_path / "s4", config)
    assert manifest["content_hash"] != json.loads((tree / "manifest.json").read_text())["content_hash"]
    assert manifest["splits"]["val"]["labelled_frames"] == 1


def test_manifest_records_grid_splits_and_histograms(tree: Path) -> None:
    m = json.loads((tree / "manifest.json").read_text())
    assert m["grid"] == {"shape": [64, 64, 8], "voxel_size": 0.8, "origin": [0.0, -25.6, -2.0]}
    assert m["splits"]["train"]["sequences"] == ["00"] and m["splits"]["val"]["sequences"] == ["01"]
    assert m["splits"]["train"]["frames"] == 11 and m["splits"]["train"]["labelled_frames"] == 3
    assert m["splits"]["val"]["frames"] == 8 and m["splits"]["val"]["labelled_frames"] == 1
    assert m["splits"]["calib"] == {"sequences": [], "frames": 0, "labelled_frames": 0,
                                    "class_histogram": {**{k: 0 for k in m["splits"]["calib"]["class_histogram"]}}}
    hist = m["splits"]["val"]["class_histogram"]
    assert sum(hist.values()) == 64 * 64 * 8 and hist["road"] > 0 and hist["ignore"] > 0
    assert m["generator"]["seed"] == 3 and "workers" not in m["generator"]
    assert m["generator"]["frames_per_sequence"] == {"train": 11, "calib": 11, "val": 8}
    assert m["num_files"] == len([p for p in tree.rglob("*") if p.is_file()]) - 2  # the manifest and the owner marker
    assert m["cameras"] == {"00": ["image_2", "image_3"], "01": ["image_2", "image_3"]}
    for seq, n in (("00", 11), ("01", 8)):
        for folder in ("image_2", "depth_2", "image_3", "depth_3"):
            assert len(list((tree / "sequences" / seq / folder).glob("*.png"))) == n, (seq, folder)


@pytest.mark.parametrize(
    ("change", "message"),
    [
        ({"grid": (128, 128, 8)}, "non-cubic"),
        ({"grid": (96, 96, 12)}, "whole multiple"),
        ({"seed": -1}, "seed"),
        ({"sequences": {"train": 1, "val": 1}}, "calib"),
        ({"image_width": 4}, "too small"),
        ({"frames_per_sequence": {"train": 5, "val": 5}}, "frames_per_sequence must be one number"),
        ({"first_label": {"train": 0, "calib": 0, "val": 8}}, r"first_label \(val: 8\)"),
        ({"frames_per_sequence": 0, "first_label": 0}, "frames_per_sequence"),
    ],
)
def test_config_errors(change: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        SyntheticConfig(**{**SMALL, **change})


def test_labelled_frames_per_split() -> None:
    config = SyntheticConfig(**SMALL)
    assert config.labelled_frames("train") == [0, 5, 10] and config.labelled_frames("val") == [7]
    assert config.frames_of("val") == 8
    assert SyntheticConfig(seed=0, frames_per_sequence=30, first_label=4).labelled_frames("calib") == [4, 9, 14, 19, 24, 29]
