"""The LiDAR reference: scan occupancy on the model grid, the network, its method, checkpoints and training."""

from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest
import torch

from reliocc.classes import NUM_CLASSES
from reliocc.data.dataset import OccupancyDataset, collate_samples, scan_occupancy
from reliocc.data.grid import VoxelGrid
from reliocc.data.semantickitti import read_bits
from reliocc.data.synthetic.config import SyntheticConfig
from reliocc.data.synthetic.writer import generate_dataset
from reliocc.errors import CheckpointError, ConfigError
from reliocc.losses.objective import Objective, loss_terms
from reliocc.methods.registry import parse_method
from reliocc.models.checkpoint import load_checkpoint, save_checkpoint
from reliocc.models.factory import build_model
from reliocc.models.lidar import LidarOccupancyNet

SETTINGS = {"method": "lidar", "voxel_channels": 4, "bev_channels": 8, "bev_blocks": 1, "column_channels": 4,
            "feature_dim": 8, "norm_groups": 4, "location_prior": True}
CONFIG = SyntheticConfig(seed=1, sequences={"train": 1, "calib": 0, "val": 1}, frames_per_sequence=7, label_every=5,
                         image_width=160, image_height=48, grid=(64, 64, 8), sweep_step_m=4.0)


@pytest.fixture(scope="module")
def tree(tmp_path_factory: pytest.TempPathFactory) -> Path:
    out = tmp_path_factory.mktemp("dataset") / "tree"
    generate_dataset(out, CONFIG)
    return out


def _dataset(tree: Path, **kw) -> OccupancyDataset:
    return OccupancyDataset(tree, ["00"], window=1, image_size=(80, 24), grid_downsample=2, **kw)


def test_scan_occupancy_is_the_occupied_fraction_of_each_block() -> None:
    stored = np.zeros((4, 4, 2), dtype=bool)
    stored[0, 0, 0] = True                      # one of 8 in block (0, 0, 0)
    stored[2:4, 2:4, 0:2] = True                # all 8 in block (1, 1, 0)
    stored[2, 0, 1] = stored[3, 1, 0] = True    # 2 of 8 in block (1, 0, 0)
    out = scan_occupancy(stored, 2)
    assert out.dtype == np.float32 and out.shape == (2, 2, 1)
    assert out[:, :, 0].tolist() == [[0.125, 0.0], [0.25, 1.0]]
    assert np.array_equal(out > 0, stored.reshape(2, 2, 2, 2, 1, 2).any(axis=(1, 3, 5)))  # the any-occupied rule
    assert np.array_equal(scan_occupancy(stored, 1), stored.astype(np.float32))
    with pytest.raises(ConfigError, match="cannot be downsampled"):
        scan_occupancy(stored, 3)


def test_the_dataset_reads_the_scan_and_leaves_the_camera_sample_as_it_was(tree: Path) -> None:
    plain, scanned = _dataset(tree), _dataset(tree, with_scan=True)
    a, b = plain[1], scanned[1]
    assert a.scan is None and b.scan is not None and b.scan.shape == scanned.model_grid.shape
    for field in dataclasses.fields(a):
        if field.name != "scan":
            left, right = getattr(a, field.name), getattr(b, field.name)
            assert (torch.equal(left, right) if isinstance(left, torch.Tensor) else left == right), field.name
    sequence, frame = scanned.items[1]
    stored = read_bits(tree / "sequences" / sequence / "voxels" / f"{frame:06d}.bin", scanned.grid)
    assert torch.equal(b.scan, torch.from_numpy(scan_occupancy(stored, 2)))
    assert 0 < float((b.scan > 0).float().mean()) < 0.5  # a scan hits some voxels, not most
    batch = collate_samples([scanned[0], scanned[1]])
    assert batch.scan.shape == (2, *scanned.model_grid.shape) and batch.to("cpu").scan is not None
    with pytest.raises(ConfigError, match="every sample has scan or none"):
        collate_samples([a, b])


def test_the_lidar_method_and_its_checks() -> None:
    method = parse_method("lidar", SETTINGS)
    assert method.sensor == "lidar" and parse_method("baseline", {"method": "baseline"}).sensor == "camera"
    assert loss_terms(method) == ("ce", "geo_scal", "sem_scal") and not method.has_sigma and method.test_passes == 1
    with pytest.raises(ConfigError, match="multiple of norm_groups"):
        parse_method("lidar", {**SETTINGS, "bev_channels": 6})
    with pytest.raises(ConfigError, match="voxel_channels must be > 0"):
        parse_method("lidar", {**SETTINGS, "voxel_channels": 0})


def _batch(grid: VoxelGrid, b: int = 2, seed: int = 0):
    g = torch.Generator().manual_seed(seed)
    scan = (torch.rand((b, *grid.shape), generator=g) < 0.2).float() * 0.5
    labels = torch.randint(0, NUM_CLASSES, (b, *grid.shape), generator=g)
    return type("ScanBatch", (), {"scan": scan, "labels": labels})()


def test_network_shapes_determinism_and_its_scan_input() -> None:
    grid = VoxelGrid(shape=(128, 128, 16), voxel_size=0.4).downsampled(8)
    net = build_model("lidar", grid, method=SETTINGS, seed=3)
    assert isinstance(net, LidarOccupancyNet) and net.head.in_features == net.feature_dim == 8 + NUM_CLASSES
    out = net(_batch(grid))
    assert out.logits.shape == (2, NUM_CLASSES, *grid.shape) and out.features.shape == (2, net.feature_dim, *grid.shape)
    assert out.sigma is None
    again = build_model("lidar", grid, method=SETTINGS, seed=3)
    other = build_model("lidar", grid, method=SETTINGS, seed=4)
    assert all(torch.equal(p, q) for p, q in zip(net.state_dict().values(), again.state_dict().values()))
    assert not all(torch.equal(p, q) for p, q in zip(net.state_dict().values(), other.state_dict().values()))
    # The scan matters: another scan, other logits.
    batch = _batch(grid)
    moved = type("ScanBatch", (), {"scan": torch.roll(batch.scan, 3, dims=1), "labels": batch.labels})()
    assert not torch.equal(net(batch).logits, net(moved).logits)
    with pytest.raises(ConfigError, match="reads the LiDAR scan"):
        net(type("CameraBatch", (), {"scan": None})())
    with pytest.raises(ConfigError, match="scan must be"):
        net(type("ScanBatch", (), {"scan": torch.zeros(1, 3, 3, 3)})())


def test_checkpoint_round_trip_and_mismatch(tmp_path: Path) -> None:
    grid = VoxelGrid(shape=(128, 128, 16), voxel_size=0.4).downsampled(8)
    net = build_model("lidar", grid, method=SETTINGS, seed=1).eval()
    path = tmp_path / "lidar.pt"
    save_checkpoint(path, net, data_manifest_sha256="sha256:" + "a" * 64)
    loaded, meta = load_checkpoint(path, name="lidar", method=parse_method("lidar", SETTINGS), grid=grid)
    assert meta["architecture"] is None and meta["method"]["method"] == "lidar"
    batch = _batch(grid)
    with torch.no_grad():
        assert torch.equal(loaded(batch).logits, net(batch).logits)
    with pytest.raises(CheckpointError, match="method.bev_channels"):
        load_checkpoint(path, method=parse_method("lidar", {**SETTINGS, "bev_channels": 16}))


def test_training_steps_lower_the_objective() -> None:
    """The same objective as the camera models (L_occ), through the LiDAR network: it learns from the scan."""
    grid = VoxelGrid(shape=(128, 128, 16), voxel_size=0.4).downsampled(8)
    net = build_model("lidar", grid, method=SETTINGS, seed=0)
    batch = _batch(grid, b=2, seed=1)
    labels = (batch.scan > 0).long() * 9  # occupied where the scan hits: learnable from the input
    batch = type("ScanBatch", (), {"scan": batch.scan, "labels": labels})()
    objective = Objective(net, None)
    optimiser = torch.optim.AdamW(net.parameters(), lr=0.01)
    losses = []
    for _ in range(30):
        loss, _ = objective(batch, torch.Generator().manual_seed(0))
        optimiser.zero_grad()
        loss.backward()
        optimiser.step()
        losses.append(float(loss.detach()))
    assert losses[-1] < 0.5 * losses[0]
