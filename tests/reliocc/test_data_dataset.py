"""OccupancyDataset: sample contents, window, geometry, corrupted copies, depth, batching, splits."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
import torch

from reliocc.data.dataset import Batch, OccupancyDataset, collate_samples, open_split
from reliocc.data.downsample import downsample_labels
from reliocc.data.grid import VoxelGrid
from reliocc.data.manifest import grid_from_manifest, prepare_real_manifest, resolve_tree, splits_for
from reliocc.data.semantickitti import read_calib, read_image, read_voxels, write_image
from reliocc.data.synthetic.config import SyntheticConfig
from reliocc.data.synthetic.writer import generate_dataset
from reliocc.errors import ConfigError, DataFormatError, GridMismatchError

CONFIG = SyntheticConfig(seed=1, sequences={"train": 1, "calib": 0, "val": 1}, frames_per_sequence=7, label_every=5,
                         image_width=160, image_height=48, grid=(64, 64, 8), sweep_step_m=4.0)


@pytest.fixture(scope="module")
def tree(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("dataset") / "tree"
    generate_dataset(out, CONFIG)
    return out


def _dataset(tree: Path, **kw) -> OccupancyDataset:
    args = dict(window=2, image_size=(80, 24), grid_downsample=2)
    args.update(kw)
    return OccupancyDataset(tree, ["00"], **args)


def test_sample_shapes_and_types(tree: Path) -> None:
    ds = _dataset(tree)
    assert len(ds) == 2 and ds.items == [("00", 0), ("00", 5)]
    s = ds[1]
    assert s.images.shape == (3, 3, 24, 80) and s.images.dtype == torch.float32
    assert 0.0 <= float(s.images.min()) and float(s.images.max()) <= 1.0
    assert s.intrinsics.shape == (3, 3) and s.velo_to_cam.shape == (3, 4, 4)
    assert s.labels.shape == (32, 32, 4) and s.labels.dtype == torch.int64
    assert s.depth is None and s.sequence == "00" and s.frame == 5
    assert ds.grid == VoxelGrid(shape=(64, 64, 8), voxel_size=0.8) and ds.model_grid.shape == (32, 32, 4)


def test_window_repeats_the_first_frame_and_ends_with_the_current(tree: Path) -> None:
    ds = _dataset(tree, image_size=(160, 48))
    assert ds.frame_window(0) == [0, 0, 0] and ds.frame_window(5) == [3, 4, 5]
    first = ds[0]
    assert torch.equal(first.images[0], first.images[2]) and torch.equal(first.velo_to_cam[0], first.velo_to_cam[2])
    current = read_image(tree / "sequences/00/image_2/000005.png")
    assert torch.equal(ds[1].images[-1], torch.from_numpy(current.transpose(2, 0, 1).astype(np.float32) / 255.0))


def test_images_resized_with_inter_area_and_intrinsics_scaled(tree: Path) -> None:
    ds = _dataset(tree)
    s = ds[1]
    rgb = read_image(tree / "sequences/00/image_2/000005.png")
    expected = cv2.resize(rgb, (80, 24), interpolation=cv2.INTER_AREA).astype(np.float32) / 255.0
    np.testing.assert_array_equal(s.images[-1].numpy().transpose(1, 2, 0), expected)
    K = read_calib(tree / "sequences/00/calib.txt").K2
    # a point's pixel in the full image maps to (u + 0.5) * s - 0.5 in the resized one
    sx, sy = 80 / 160, 24 / 48
    np.testing.assert_allclose(s.intrinsics[0, 0].item(), K[0, 0] * sx, rtol=1e-6)
    np.testing.assert_allclose(s.intrinsics[0, 2].item(), (K[0, 2] + 0.5) * sx - 0.5, rtol=1e-6)
    np.testing.assert_allclose(s.intrinsics[1, 2].item(), (K[1, 2] + 0.5) * sy - 0.5, rtol=1e-6)


def test_velo_to_cam_composes_poses_and_calibration(tree: Path) -> None:
    ds = _dataset(tree, image_size=(160, 48))
    s = ds[1]
    calib = read_calib(tree / "sequences/00/calib.txt")
    np.testing.assert_allclose(s.velo_to_cam[-1].double().numpy(), calib.velo_to_cam2, atol=1e-6)
    # the car drives forward: a point fixed in the world is farther from the camera in older frames
    point = torch.tensor([10.0, 0.0, 0.0, 1.0])
    depths = [float((s.velo_to_cam[t] @ point)[2]) for t in range(3)]
    assert depths[0] > depths[1] > depths[2] > 9.0


def test_labels_are_the_downsampled_stored_voxels(tree: Path) -> None:
    ds = _dataset(tree)
    stored = read_voxels(tree / "sequences/00/voxels/000005", ds.grid)
    np.testing.assert_array_equal(ds[1].labels.numpy(), downsample_labels(stored, 2))
    assert set(np.unique(stored).tolist()) >= {0, 9, 255}


def test_image_root_reads_a_corrupted_copy(tree: Path, tmp_path: Path) -> None:
    for f in (3, 4, 5):
        write_image(tmp_path / f"sequences/00/image_2/{f:06d}.png", np.full((48, 160, 3), 7, np.uint8))
    s = _dataset(tree, image_root=tmp_path, image_size=(160, 48))[1]
    assert torch.allclose(s.images, torch.full_like(s.images, 7 / 255.0))
    with pytest.raises(DataFormatError, match=r"000000\.png: image not found"):
        _dataset(tree, image_root=tmp_path)[0]


def test_with_depth_keeps_sky_infinite(tree: Path) -> None:
    s = _dataset(tree, with_depth=True)[1]
    assert s.depth is not None and s.depth.shape == (3, 24, 80)
    assert torch.isinf(s.depth).any() and (s.depth[torch.isfinite(s.depth)] > 0).all()


def test_collate_and_to(tree: Path) -> None:
    ds = _dataset(tree, with_depth=True)
    batch = collate_samples([ds[0], ds[1]])
    assert isinstance(batch, Batch) and len(batch) == 2
    assert batch.images.shape == (2, 3, 3, 24, 80) and batch.labels.shape == (2, 32, 32, 4)
    assert batch.frame.tolist() == [0, 5] and batch.sequence == ("00", "00") and batch.depth.shape == (2, 3, 24, 80)
    moved = batch.to("cpu")
    assert torch.equal(moved.labels, batch.labels) and moved.sequence == batch.sequence
    loader = torch.utils.data.DataLoader(ds, batch_size=2, collate_fn=collate_samples)
    assert torch.equal(next(iter(loader)).images, batch.images)
    with pytest.raises(ConfigError):
        collate_samples([])


def test_grid_mismatch_is_reported(tree: Path) -> None:
    ds = _dataset(tree, grid=VoxelGrid())
    with pytest.raises(GridMismatchError, match=r"256x256x32"):
        ds[0]
    with pytest.raises(ConfigError, match="does not divide"):
        _dataset(tree, grid_downsample=3)


def test_splits_and_resolve_tree(tree: Path, tmp_path: Path) -> None:
    root, manifest = resolve_tree(tree)
    assert root == tree and splits_for(root, manifest, "val") == ["01"] and splits_for(root, manifest, "calib") == []
    assert grid_from_manifest(manifest).shape == (64, 64, 8)
    ds, fingerprint = open_split(tree, "val", window=1, image_size=(80, 24), grid_downsample=2)
    assert ds.items == [("01", 0), ("01", 5)] and fingerprint == manifest["content_hash"]
    with pytest.raises(DataFormatError, match="no split 'test'"):
        splits_for(root, manifest, "test")
    with pytest.raises(DataFormatError, match="no manifest"):
        resolve_tree(tmp_path)
    with pytest.raises(DataFormatError, match="dataset folder not found"):
        resolve_tree(tmp_path / "missing")
    broken = json.loads((tree / "manifest.json").read_text())
    broken["splits"]["val"]["sequences"] = ["07"]
    (tmp_path / "manifest.json").write_text(json.dumps(broken))
    shutil.copytree(tree / "sequences", tmp_path / "sequences")
    with pytest.raises(DataFormatError, match=r"sequences/07: sequence of split 'val' not found"):
        splits_for(*resolve_tree(tmp_path), "val")


def test_real_tree_manifest_and_its_errors(tree: Path, tmp_path: Path) -> None:
    real = tmp_path / "dataset"
    shutil.copytree(tree / "sequences/00", real / "sequences/08")
    shutil.copytree(tree / "sequences/01", real / "sequences/00")
    manifest = prepare_real_manifest(real, {"train": ["00"], "calib": [], "val": ["08"]}, VoxelGrid())
    assert manifest["kind"] == "real" and manifest["root"] == str(real.resolve())
    assert manifest["splits"]["val"] == {"sequences": ["08"], "frames": 7, "labelled_frames": 2, "class_histogram": None}
    again = prepare_real_manifest(real, {"train": ["00"], "calib": [], "val": ["08"]}, VoxelGrid())
    assert again["content_hash"] == manifest["content_hash"]
    (real / "sequences/08/poses.txt").write_text((real / "sequences/08/poses.txt").read_text() + "\n")
    changed = prepare_real_manifest(real, {"train": ["00"], "calib": [], "val": ["08"]}, VoxelGrid())
    assert changed["content_hash"] != manifest["content_hash"]
    with pytest.raises(DataFormatError, match="folder not found"):
        prepare_real_manifest(tmp_path / "nope", {"train": [], "calib": [], "val": ["08"]}, VoxelGrid())
    with pytest.raises(DataFormatError, match=r"sequence 09 of split 'val' not found"):
        prepare_real_manifest(real, {"train": [], "calib": [], "val": ["09"]}, VoxelGrid())
    shutil.rmtree(real / "sequences/08/voxels")
    with pytest.raises(DataFormatError, match=r"no voxel labels.*split 'val'"):
        prepare_real_manifest(real, {"train": ["00"], "calib": [], "val": ["08"]}, VoxelGrid())
    (real / "sequences/00/calib.txt").unlink()
    with pytest.raises(DataFormatError, match=r"calib\.txt: calibration file not found"):
        prepare_real_manifest(real, {"train": ["00"], "calib": [], "val": []}, VoxelGrid())


def test_cached_stereo_evidence_is_the_networks_own(tree: Path, tmp_path: Path) -> None:
    from reliocc.engine.train import CachedSamples
    from tests.reliocc.fake_camera_batch import SMALL_ARCH, small_model

    stereo = tmp_path / "stereo"  # the rendered depth stands in for the stereo depth
    shutil.copytree(tree / "sequences" / "00" / "depth_2", stereo / "sequences" / "00" / "stereo_2")
    ds = _dataset(tree, stereo_root=stereo)
    net = small_model("baseline", grid=ds.model_grid).eval()
    cached = CachedSamples(ds).use_evidence(net, collate_samples)
    batch = collate_samples([cached[0], cached[1]])
    assert batch.evidence_key == net.evidence_key and batch.evidence.shape[:2] == (2, 11)
    fresh = collate_samples([ds[0], ds[1]])
    assert fresh.evidence is None
    channels, weights = net.stereo_evidence(fresh)
    torch.testing.assert_close(batch.evidence, channels)
    torch.testing.assert_close(batch.evidence_weights, weights)
    with torch.no_grad():
        torch.testing.assert_close(net(batch, with_sigma=False).logits, net(fresh, with_sigma=False).logits)
    other = small_model("baseline", grid=ds.model_grid, arch={**SMALL_ARCH, "min_depth_m": 5.0}).eval()
    assert other.evidence_key != net.evidence_key
    cached.use_evidence(other, collate_samples)  # other geometry settings: computed again, not re-used
    assert cached[0].evidence_key == other.evidence_key
    torch.testing.assert_close(cached[0].evidence, other.stereo_evidence(collate_samples([ds[0]]))[0][0])
