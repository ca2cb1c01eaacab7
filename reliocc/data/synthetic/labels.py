"""Voxel ground truth of a sequence: labels, invalid mask and scan occupancy in each labelled frame.

Each labelled frame's grid lives in that frame's velodyne coordinates, which turn and tilt with
the car, so the world's oriented boxes are voxelised in the grid's own frame: every box is tested
on the centres of a fine lattice (``world_voxel``, 0.2 m: SemanticKITTI's voxel) inside the block of
the grid its bounds cover, ground tiles first and later boxes on top; the fine labels are then
downsampled to the stored grid with the occupancy-preserving rule (a stored voxel is occupied
when any of its lattice voxels is; its class is their most frequent one). Validity follows
SemanticKITTI: a voxel is valid when the LiDAR, swept along the drive (``World.sweep``, the drive
itself extended behind and ahead, like SemanticKITTI's accumulation over a long sequence), ever
observes it; voxels of moving objects are valid when the frame's own scan sees them. Stored labels
are raw SemanticKITTI ids.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from reliocc.classes import CLASS_NAMES, RAW_ID, remap_lut
from reliocc.data.downsample import downsample_labels
from reliocc.data.grid import VoxelGrid
from reliocc.data.synthetic import transforms as tf
from reliocc.data.synthetic.boxes import BoxSet
from reliocc.data.synthetic.lidar import LidarSpec, Scanner
from reliocc.data.synthetic.world import World
from reliocc.errors import ConfigError

__all__ = ["FrameLabels", "label_frames", "rasterise"]

_RAW_TO_TRAIN = remap_lut()
_TRAIN_TO_RAW = np.array([RAW_ID[name] for name in CLASS_NAMES], dtype=np.uint16)


@dataclass(frozen=True, slots=True, kw_only=True)
class FrameLabels:
    """Stored ground truth of one frame: raw ids (X, Y, Z) uint16, invalid and scan occupancy (X, Y, Z) bool."""

    frame: int
    raw: np.ndarray
    invalid: np.ndarray
    occupancy: np.ndarray


def rasterise(volume: np.ndarray, boxes: BoxSet, grid_pose: np.ndarray, origin: np.ndarray, step: float,
              touched: np.ndarray | None = None) -> None:
    """Write each box's training id into the voxels of ``volume`` (X, Y, Z) it overlaps, in order (later on top).

    The lattice lives in the frame ``grid_pose`` (world-from-grid 4 x 4): voxel (i, j, k) is the cube
    of side ``step`` at ``origin + (i, j, k) * step`` there. A voxel is the box's when its cube
    overlaps the box on each of the box's own axes (the separating-axis test on the box's faces: a
    voxel a surface passes through is occupied, as a LiDAR point in it would make it, and a
    10 cm fence or pole still fills a line of voxels whatever its angle to the grid). A ground tile
    (``params[:, 3] <= -1``) counts only from ``-1 - params[:, 3]`` metres below its top up: its top face
    and the sides it shows above its neighbours, not the slab under the ground.
    """
    if not len(boxes):
        return
    shape = np.asarray(volume.shape)
    Rg, tg = grid_pose[:3, :3], grid_pose[:3, 3]
    Rgt = np.ascontiguousarray(Rg.T)
    corners = tf.apply_rotation(Rgt, boxes.corners() - tg)          # (N, 8, 3) in the grid frame
    lo_i = np.floor((corners.min(axis=1) - origin) / step).astype(np.int64)
    hi_i = np.floor((corners.max(axis=1) - origin) / step).astype(np.int64) + 1
    lo_i = np.maximum(lo_i, 0)
    hi_i = np.minimum(hi_i, shape)
    keep = np.flatnonzero(np.all(hi_i > lo_i, axis=1))
    if not keep.size:
        return
    A = tf.matmul(np.swapaxes(boxes.rot[keep], -1, -2), Rg)            # grid -> box local rotation
    b = tf.apply_rotation(np.swapaxes(boxes.rot[keep], -1, -2), tg - boxes.pos[keep])
    ids = _RAW_TO_TRAIN[boxes.raw[keep]]
    reach = 0.5 * step * np.abs(A).sum(axis=2) - 1e-9                   # (K, 3) a voxel's half extent on each box axis
    lo = boxes.lo[keep].copy()
    tile = boxes.params[keep, 3] <= -1.0
    lo[tile, 2] = np.maximum(lo[tile, 2], boxes.hi[keep][tile, 2] - (-1.0 - boxes.params[keep][tile, 3]) - 1e-3)
    for n, i in enumerate(keep):
        (x0, y0, z0), (x1, y1, z1) = lo_i[i], hi_i[i]
        gx = origin[0] + (np.arange(x0, x1) + 0.5) * step
        gy = origin[1] + (np.arange(y0, y1) + 0.5) * step
        gz = origin[2] + (np.arange(z0, z1) + 0.5) * step
        inside = None
        for a in range(3):
            la = (A[n, a, 0] * gx)[:, None, None] + (A[n, a, 1] * gy)[None, :, None] + (A[n, a, 2] * gz + b[n, a])[None, None, :]
            m = (la > lo[n, a] - reach[n, a]) & (la < boxes.hi[i, a] + reach[n, a])
            inside = m if inside is None else inside & m
        block = volume[x0:x1, y0:y1, z0:z1]
        block[inside] = ids[n]
        if touched is not None:
            touched[x0:x1, y0:y1, z0:z1] |= inside


def label_frames(world: World, grid: VoxelGrid, frames: list[int], lidar: LidarSpec, *, fine_step: float = 0.2
                 ) -> Iterator[FrameLabels]:
    """Ground truth of ``frames`` (labelled frames) in each frame's velodyne coordinates."""
    factor = int(round(grid.voxel_size / fine_step))
    if abs(factor * fine_step - grid.voxel_size) > 1e-6 or factor < 1:
        raise ConfigError(f"stored voxel {grid.voxel_size} m is not a whole number of world voxels ({fine_step} m)")
    scanner = Scanner(lidar)
    origin = np.asarray(grid.origin, dtype=np.float64)
    shape = tuple(int(n) for n in grid.shape)
    fine_shape = tuple(n * factor for n in shape)
    half = grid.voxel_size / 2
    tolerance = 0.25 * grid.voxel_size + 0.02
    ii, jj, kk = np.meshgrid(*(np.arange(n) for n in shape), indexing="ij")
    centres = origin + (np.stack([ii, jj, kk], axis=-1).reshape(-1, 3) + 0.5) * grid.voxel_size  # grid frame
    faces: dict[tuple[int, int], np.ndarray] = {}

    def sweep_face(p: int):
        def get(k: int) -> np.ndarray:
            if (p, k) not in faces:
                faces[(p, k)] = scanner.face(world.static, world.sweep[p], k)
            return faces[(p, k)]
        return get

    for f in frames:
        pose = world.poses[f]
        fine = np.zeros(fine_shape, dtype=np.uint8)
        rasterise(fine, world.static, pose, origin, fine_step)
        dynamic = world.dynamic_at(f)
        touched = np.zeros(fine_shape, dtype=bool)
        rasterise(fine, dynamic, pose, origin, fine_step, touched)
        labels = downsample_labels(fine, factor, empty_fraction=1.0)
        moving = touched.reshape(shape[0], factor, shape[1], factor, shape[2], factor).any(axis=(1, 3, 5))
        # which voxels the sweep ever observes (nearest poses first; observed voxels leave the active set)
        world_centres = tf.apply(pose, centres)
        order = np.argsort(_distances(world.sweep[:, :3, 3], pose[:3, 3]), kind="stable")
        observed = np.zeros(centres.shape[0], dtype=bool)
        active = np.arange(centres.shape[0])
        for p in order:
            if not active.size:
                break
            sp = world.sweep[p]
            rel = tf.apply_rotation(np.ascontiguousarray(sp[:3, :3].T), world_centres[active] - sp[:3, 3])
            entry = _entry(centres[active], tf.apply(tf.rigid_inverse(pose), sp[:3, 3][None])[0], half)
            hit = scanner.seen(sweep_face(p), rel, entry, tolerance)
            observed[active[hit]] = True
            active = active[~hit]
        own = scanner.ranges(BoxSet.concat([world.static, dynamic]), pose)
        seen_now = scanner.seen(own, centres, _entry(centres, np.zeros(3), half), tolerance)
        invalid = ~observed.reshape(shape)
        invalid[moving] = ~seen_now.reshape(shape)[moving]
        occupancy = np.zeros(shape, dtype=bool)
        pts = scanner.hit_points(own)
        idx = np.floor((pts - origin) / grid.voxel_size).astype(np.int64)
        ok = np.all((idx >= 0) & (idx < np.asarray(shape)), axis=1)
        occupancy[idx[ok, 0], idx[ok, 1], idx[ok, 2]] = True
        yield FrameLabels(frame=f, raw=_TRAIN_TO_RAW[labels], invalid=invalid, occupancy=occupancy)


def _distances(points: np.ndarray, p: np.ndarray) -> np.ndarray:
    d = points - p
    return np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])


def _entry(centres: np.ndarray, sensor: np.ndarray, half: float) -> np.ndarray:
    """Distance at which the ray from ``sensor`` to each cube centre (grid frame) enters the cube of half size ``half``."""
    d = centres - sensor
    dist = np.sqrt(d[:, 0] * d[:, 0] + d[:, 1] * d[:, 1] + d[:, 2] * d[:, 2])
    m = np.maximum(np.maximum(np.abs(d[:, 0]), np.abs(d[:, 1])), np.abs(d[:, 2]))
    return np.maximum(dist * (1.0 - half / np.maximum(m, 1e-9)), 0.0)
