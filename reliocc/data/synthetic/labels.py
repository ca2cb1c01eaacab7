"""Voxel ground truth of a sequence: labels, invalid mask and scan occupancy in each labelled frame.

The world's boxes are voxelised on the 0.2 m lattice over the region every labelled frame's grid
covers, then downsampled to the stored grid with the occupancy-preserving rule (a stored voxel is
occupied when any of its lattice voxels is; its class is their most frequent one). Validity
follows SemanticKITTI: a voxel is valid when the LiDAR, swept along the street (the drive itself
extended ``sweep_before_m`` behind and ``sweep_after_m`` ahead, like SemanticKITTI's accumulation
over a long sequence), ever observes it; voxels of moving objects are valid when the frame's own
scan sees them. Stored labels are raw SemanticKITTI ids.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from reliocc.classes import CLASS_NAMES, RAW_ID, remap_lut
from reliocc.data.downsample import downsample_labels
from reliocc.data.grid import VoxelGrid
from reliocc.data.synthetic.boxes import BoxSet
from reliocc.data.synthetic.lidar import LidarSpec, Scanner, VisibilityTable
from reliocc.data.synthetic.rig import VELODYNE_HEIGHT_M
from reliocc.data.synthetic.world import World
from reliocc.errors import ConfigError

__all__ = ["FrameLabels", "SweepSpec", "label_frames"]

_RAW_TO_TRAIN = remap_lut()
_TRAIN_TO_RAW = np.array([RAW_ID[name] for name in CLASS_NAMES], dtype=np.uint16)


@dataclass(frozen=True, slots=True, kw_only=True)
class SweepSpec:
    """The LiDAR and the positions it is swept over (every ``step_m`` metres along the ego's lane)."""

    lidar: LidarSpec = LidarSpec()
    step_m: float = 2.0
    before_m: float = 20.0
    after_m: float = 40.0


@dataclass(frozen=True, slots=True, kw_only=True)
class FrameLabels:
    """Stored ground truth of one frame: raw ids (X, Y, Z) uint16, invalid and scan occupancy (X, Y, Z) bool."""

    frame: int
    raw: np.ndarray
    invalid: np.ndarray
    occupancy: np.ndarray


def _paint(volume: np.ndarray, boxes: BoxSet, origin: tuple[int, int, int], touched: np.ndarray | None = None) -> None:
    """Write each box's training id into ``volume`` (lattice indices from ``origin``), later boxes on top."""
    shape = volume.shape
    for i in range(len(boxes)):
        lo = boxes.lo[i] - origin
        hi = boxes.hi[i] - origin
        a = np.maximum(lo, 0)
        b = np.minimum(hi, shape)
        if np.any(b <= a):
            continue
        volume[a[0]:b[0], a[1]:b[1], a[2]:b[2]] = _RAW_TO_TRAIN[boxes.raw[i]]
        if touched is not None:
            touched[a[0]:b[0], a[1]:b[1], a[2]:b[2]] = True


def label_frames(world: World, grid: VoxelGrid, frames: list[int], sweep: SweepSpec) -> Iterator[FrameLabels]:
    """Ground truth of ``frames`` (labelled frames, ascending) in each frame's velodyne coordinates."""
    step = world.step
    factor = int(round(grid.voxel_size / step))
    if abs(factor * step - grid.voxel_size) > 1e-6 or factor < 1:
        raise ConfigError(f"stored voxel {grid.voxel_size} m is not a whole number of world voxels ({step} m)")
    first = frames[0]
    x0 = world.ego_x(first)
    offsets = [int(round((world.ego_x(f) - x0) / grid.voxel_size)) for f in frames]
    for f, off in zip(frames, offsets):
        if abs(world.ego_x(f) - x0 - off * grid.voxel_size) > 1e-6:
            raise ConfigError(f"frame {f} is not a whole number of grid voxels from frame {first}")
    fine_origin = (int(round(x0 / step)) + int(round(grid.origin[0] / step)),
                   int(round(world.ego_y / step)) + int(round(grid.origin[1] / step)),
                   int(round((VELODYNE_HEIGHT_M + grid.origin[2]) / step)))
    coarse_shape = (offsets[-1] + grid.shape[0], grid.shape[1], grid.shape[2])
    fine = np.zeros(tuple(n * factor for n in coarse_shape), dtype=np.uint8)
    ground_z = -1 - fine_origin[2]
    if 0 <= ground_z < fine.shape[2]:
        layer = world.ground.layer((fine_origin[0], fine_origin[0] + fine.shape[0]),
                                   (fine_origin[1], fine_origin[1] + fine.shape[1]))
        fine[:, :, ground_z] = _RAW_TO_TRAIN[layer]
    _paint(fine, world.static, fine_origin)
    coarse = downsample_labels(fine, factor, empty_fraction=1.0)

    scanner = Scanner(sweep.lidar)
    sensor_yz = (-grid.origin[1], -grid.origin[2])
    table = VisibilityTable.build(scanner, coarse_shape, grid.voxel_size, sensor_yz)
    tolerance = 0.25 * grid.voxel_size + 0.02
    observed = np.zeros(coarse_shape, dtype=bool)
    stride = max(1, int(round(sweep.step_m / grid.voxel_size)))
    last_x = world.ego_x(max(frames[-1], 0))
    j_lo = int(np.floor(-sweep.before_m / grid.voxel_size))
    j_hi = int(np.ceil((last_x - x0 + sweep.after_m) / grid.voxel_size))
    for j in range(j_lo - (j_lo % stride), j_hi + 1, stride):
        position = np.array([x0 + j * grid.voxel_size, world.ego_y, VELODYNE_HEIGHT_M])
        ranges = scanner.ranges(world.static, position, step)
        observed.reshape(-1)[table.seen(ranges, j, tolerance)] = True

    nx = grid.shape[0]
    for f, off in zip(frames, offsets):
        labels = coarse[off: off + nx].copy()
        dynamic = world.dynamic_at(f)
        crop_origin = (fine_origin[0] + off * factor, fine_origin[1], fine_origin[2])
        crop = fine[off * factor: (off + nx) * factor].copy()
        touched = np.zeros(crop.shape, dtype=bool)
        _paint(crop, dynamic, crop_origin, touched)
        moving = touched.reshape(nx, factor, grid.shape[1], factor, grid.shape[2], factor).any(axis=(1, 3, 5))
        if moving.any():
            xs, ys, zs = (np.flatnonzero(moving.any(axis=axes)) for axes in ((1, 2), (0, 2), (0, 1)))
            sl = tuple(slice(int(v[0]), int(v[-1]) + 1) for v in (xs, ys, zs))
            fine_sl = tuple(slice(s.start * factor, s.stop * factor) for s in sl)
            labels[sl] = downsample_labels(crop[fine_sl], factor, empty_fraction=1.0)
        position = np.array([world.ego_x(f), world.ego_y, VELODYNE_HEIGHT_M])
        ranges = scanner.ranges(BoxSet.concat([world.static, dynamic]), position, step)
        seen_now = np.zeros(coarse_shape, dtype=bool)
        seen_now.reshape(-1)[table.seen(ranges, off, tolerance)] = True
        seen_now = seen_now[off: off + nx]
        invalid = ~observed[off: off + nx]
        invalid[moving] = ~seen_now[moving]
        occupancy = np.zeros(grid.shape, dtype=bool)
        pts = scanner.hit_points(ranges)
        idx = np.floor((pts - np.asarray(grid.origin)) / grid.voxel_size).astype(np.int64)
        ok = np.all((idx >= 0) & (idx < np.asarray(grid.shape)), axis=1)
        occupancy[idx[ok, 0], idx[ok, 1], idx[ok, 2]] = True
        yield FrameLabels(frame=f, raw=_TRAIN_TO_RAW[labels], invalid=invalid, occupancy=occupancy)
