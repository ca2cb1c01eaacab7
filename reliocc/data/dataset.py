"""Samples for the models: a labelled frame with its previous frames, camera geometry and voxel labels.

``OccupancyDataset`` has one item per labelled frame of the given sequences. A ``Sample`` holds
``images`` (T, 3, H, W) float32 in [0, 1], oldest first and the current frame last (T = window + 1;
frames before the sequence's first repeat it), ``intrinsics`` (3, 3) of the resized image,
``velo_to_cam`` (T, 4, 4) mapping a point of the current velodyne frame to camera 2 of frame t,
``labels`` (X, Y, Z) int64 on the model grid (255 = ignore), with ``with_depth`` ``depth``
(T, H, W) metres along the ray (inf = sky; the rendered depth, an oracle for experiments) and with
``stereo_root`` ``stereo`` (T, H, W) metres along the ray from the stereo pair (inf = no depth;
``reliocc stereo``), and with ``with_scan`` ``scan`` (X, Y, Z) float32: the LiDAR scan's voxelised
occupancy ``voxels/FFFFFF.bin`` on the model grid, each model voxel holding the fraction of its
``grid_downsample``^3 stored voxels the scan occupies (``scan_occupancy``: > 0 is the any-occupied
rule). Images are resized with ``cv2.INTER_AREA`` and the intrinsics scaled with pixel
centres at integers; depth maps are resized by nearest neighbour (so inf stays inf). The
``evidence*`` fields stay None here: a caller that keeps samples may store a network's stereo
evidence in them (``reliocc.engine.train.CachedSamples``), computed once instead of every epoch.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, fields
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
from torch.utils.data import Dataset

from reliocc.data.camera import scale_intrinsics
from reliocc.data.downsample import downsample_labels
from reliocc.data.grid import VoxelGrid
from reliocc.data.manifest import MANIFEST_NAME, data_fingerprint, grid_from_manifest, read_manifest, resolve_tree, splits_for
from reliocc.data.semantickitti import (
    Calib, frame_name, list_frames, list_labelled_frames, read_bits, read_calib, read_depth, read_image, read_poses,
    read_voxels, sequence_dir, stereo_path,
)
from reliocc.errors import ConfigError, DataFormatError

__all__ = ["Sample", "Batch", "collate_samples", "OccupancyDataset", "open_split", "scan_occupancy"]


def scan_occupancy(occupied: np.ndarray, factor: int) -> np.ndarray:
    """(X, Y, Z) bool scan occupancy on the stored grid -> (X/f, Y/f, Z/f) float32: the fraction of each block's
    f^3 voxels that are occupied (multiples of 1/f^3; > 0 wherever any is, the any-occupied rule)."""
    occupied = np.asarray(occupied, dtype=bool)
    if occupied.ndim != 3 or factor < 1 or any(n % factor for n in occupied.shape):
        raise ConfigError(f"scan occupancy {occupied.shape} cannot be downsampled by {factor}")
    x, y, z = (n // factor for n in occupied.shape)
    blocks = occupied.reshape(x, factor, y, factor, z, factor)
    return (np.count_nonzero(blocks, axis=(1, 3, 5)) / float(factor ** 3)).astype(np.float32)


@dataclass(frozen=True, slots=True, kw_only=True)
class Sample:
    """One labelled frame and its history (shapes in the module docstring)."""

    images: torch.Tensor
    intrinsics: torch.Tensor
    velo_to_cam: torch.Tensor
    labels: torch.Tensor
    depth: torch.Tensor | None
    sequence: str
    frame: int
    stereo: torch.Tensor | None = None
    evidence: torch.Tensor | None = None
    evidence_weights: torch.Tensor | None = None
    evidence_key: str | None = None
    scan: torch.Tensor | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class Batch:
    """Samples stacked along a leading batch dim B; ``sequence`` a tuple of B names, ``frame`` (B,) int64."""

    images: torch.Tensor
    intrinsics: torch.Tensor
    velo_to_cam: torch.Tensor
    labels: torch.Tensor
    depth: torch.Tensor | None
    sequence: tuple[str, ...]
    frame: torch.Tensor
    stereo: torch.Tensor | None = None
    evidence: torch.Tensor | None = None
    evidence_weights: torch.Tensor | None = None
    evidence_key: str | None = None
    scan: torch.Tensor | None = None

    def to(self, device: torch.device | str, non_blocking: bool = False) -> Batch:
        """The batch with every tensor on ``device``."""
        moved: dict[str, Any] = {}
        for f in fields(self):
            value = getattr(self, f.name)
            moved[f.name] = value.to(device, non_blocking=non_blocking) if isinstance(value, torch.Tensor) else value
        return Batch(**moved)

    def __len__(self) -> int:
        return int(self.images.shape[0])


def collate_samples(samples: list[Sample]) -> Batch:
    """Stack samples into a ``Batch`` (usable as a DataLoader ``collate_fn``)."""
    if not samples:
        raise ConfigError("collate_samples needs at least one sample")
    for key in ("depth", "stereo", "scan"):
        given = getattr(samples[0], key) is not None
        if any((getattr(s, key) is not None) != given for s in samples):
            raise ConfigError(f"collate_samples: either every sample has {key} or none has")
    with_depth, with_stereo = samples[0].depth is not None, samples[0].stereo is not None
    key = samples[0].evidence_key  # precomputed stereo evidence only when every sample has the same kind
    evidence = key is not None and all(s.evidence_key == key for s in samples)
    weights = evidence and all(s.evidence_weights is not None for s in samples)
    return Batch(
        images=torch.stack([s.images for s in samples]),
        intrinsics=torch.stack([s.intrinsics for s in samples]),
        velo_to_cam=torch.stack([s.velo_to_cam for s in samples]),
        labels=torch.stack([s.labels for s in samples]),
        depth=torch.stack([s.depth for s in samples]) if with_depth else None,  # type: ignore[misc]
        sequence=tuple(s.sequence for s in samples),
        frame=torch.tensor([s.frame for s in samples], dtype=torch.int64),
        stereo=torch.stack([s.stereo for s in samples]) if with_stereo else None,  # type: ignore[misc]
        evidence=torch.stack([s.evidence for s in samples]) if evidence else None,  # type: ignore[misc]
        evidence_weights=torch.stack([s.evidence_weights for s in samples]) if weights else None,  # type: ignore[misc]
        evidence_key=key if evidence else None,
        scan=torch.stack([s.scan for s in samples]) if samples[0].scan is not None else None,  # type: ignore[misc]
    )


@dataclass(frozen=True, slots=True)
class _SequenceInfo:
    calib: Calib
    poses: np.ndarray
    first_frame: int


class OccupancyDataset(Dataset):
    """One ``Sample`` per labelled frame of ``sequences`` under ``root`` (a folder holding ``sequences/``).

    Args:
        root: the SemanticKITTI tree.
        sequences: sequence names, e.g. ["08"].
        window: previous frames per sample (T = window + 1).
        image_size: (W, H) of the images handed to the model.
        grid_downsample: model grid = stored grid / this (labels by the SemanticKITTI 1:N rule).
        image_root: read images from ``image_root/sequences/SS/image_2`` instead (a corrupted copy).
        with_depth: also load ``depth_2`` per-pixel depth.
        stereo_root: also load the stereo depth ``stereo_root/sequences/SS/stereo_2`` of every frame.
        grid: the stored voxel grid; ``None`` reads it from ``root/manifest.json`` when there is
            one, else SemanticKITTI's 256 x 256 x 32 at 0.2 m.
        cache_labels: keep each frame's model-grid labels in memory after the first read.
        with_scan: also load the labelled frame's scan occupancy ``voxels/FFFFFF.bin`` (``Sample.scan``).
    """

    def __init__(self, root: str | os.PathLike[str], sequences: list[str] | tuple[str, ...], *, window: int,
                 image_size: tuple[int, int], grid_downsample: int, image_root: str | os.PathLike[str] | None = None,
                 with_depth: bool = False, stereo_root: str | os.PathLike[str] | None = None,
                 grid: VoxelGrid | None = None, cache_labels: bool = True, with_scan: bool = False) -> None:
        self.root = Path(root)
        if window < 0:
            raise ConfigError(f"window must be >= 0, got {window}")
        if len(image_size) != 2 or min(image_size) < 1:
            raise ConfigError(f"image_size must be (W, H) > 0, got {image_size}")
        self.window = int(window)
        self.image_size = (int(image_size[0]), int(image_size[1]))
        self.image_root = Path(image_root) if image_root is not None else None
        self.with_depth = with_depth
        self.stereo_root = Path(stereo_root) if stereo_root is not None else None
        if grid is None:
            grid = grid_from_manifest(read_manifest(self.root)) if (self.root / MANIFEST_NAME).is_file() else VoxelGrid()
        self.grid = grid
        self.grid_downsample = int(grid_downsample)
        self.model_grid = grid.downsampled(self.grid_downsample)
        self.cache_labels = cache_labels
        self.with_scan = with_scan
        self._labels: dict[tuple[str, int], np.ndarray] = {}
        self._info: dict[str, _SequenceInfo] = {}
        self.items: list[tuple[str, int]] = []
        for seq in sequences:
            folder = sequence_dir(self.root, seq)
            if not folder.is_dir():
                raise DataFormatError(f"{folder}: sequence folder not found")
            frames = list_frames(self.root, seq)
            if not frames:
                raise DataFormatError(f"{folder / 'image_2'}: no frames")
            poses = read_poses(folder / "poses.txt")
            if len(poses) <= frames[-1]:
                raise DataFormatError(f"{folder / 'poses.txt'}: {len(poses)} poses, expected at least {frames[-1] + 1}")
            self._info[seq] = _SequenceInfo(calib=read_calib(folder / "calib.txt"), poses=poses, first_frame=frames[0])
            self.items.extend((seq, f) for f in list_labelled_frames(self.root, seq))

    def __len__(self) -> int:
        return len(self.items)

    def frame_window(self, frame: int, first: int = 0) -> list[int]:
        """Frames of a sample, oldest first: ``frame - window .. frame``, clamped at ``first``."""
        return [max(first, frame - k) for k in range(self.window, -1, -1)]

    def image_path(self, sequence: str, frame: int) -> Path:
        base = self.image_root if self.image_root is not None else self.root
        return sequence_dir(base, sequence) / "image_2" / f"{frame_name(frame)}.png"

    def labels(self, sequence: str, frame: int) -> np.ndarray:
        """Model-grid labels (X, Y, Z) uint8 of a labelled frame (255 = ignore)."""
        key = (sequence, frame)
        if key in self._labels:
            return self._labels[key]
        stored = read_voxels(sequence_dir(self.root, sequence) / "voxels" / frame_name(frame), self.grid)
        labels = downsample_labels(stored, self.grid_downsample)
        if self.cache_labels:
            self._labels[key] = labels
        return labels

    def __getitem__(self, index: int) -> Sample:
        sequence, frame = self.items[index]
        info = self._info[sequence]
        frames = self.frame_window(frame, info.first_frame)
        images, depths, stereo = [], [], []
        source_size = None
        for t in frames:
            rgb = read_image(self.image_path(sequence, t))
            source_size = (rgb.shape[1], rgb.shape[0])
            if source_size != self.image_size:
                rgb = cv2.resize(rgb, self.image_size, interpolation=cv2.INTER_AREA)
            images.append(rgb)
            if self.with_depth:
                depths.append(self._resized_depth(read_depth(sequence_dir(self.root, sequence) / "depth_2" / f"{frame_name(t)}.png")))
            if self.stereo_root is not None:
                stereo.append(self._resized_depth(read_depth(stereo_path(self.stereo_root, sequence, t))))
        image_array = np.stack(images).astype(np.float32) / 255.0
        K = scale_intrinsics(info.calib.K2, source_size, self.image_size)  # type: ignore[arg-type]
        cam0_to_cam2 = info.calib.cam0_to_cam2
        current = info.poses[frame]
        velo_to_cam = np.stack([cam0_to_cam2 @ np.linalg.inv(info.poses[t]) @ current @ info.calib.Tr for t in frames])
        labels = self.labels(sequence, frame)
        return Sample(
            images=torch.from_numpy(np.ascontiguousarray(image_array.transpose(0, 3, 1, 2))),
            intrinsics=torch.from_numpy(K.astype(np.float32)),
            velo_to_cam=torch.from_numpy(velo_to_cam.astype(np.float32)),
            labels=torch.from_numpy(labels.astype(np.int64)),
            depth=torch.from_numpy(np.stack(depths).astype(np.float32)) if self.with_depth else None,
            sequence=sequence,
            frame=int(frame),
            stereo=torch.from_numpy(np.stack(stereo).astype(np.float32)) if self.stereo_root is not None else None,
            scan=torch.from_numpy(self.scan(sequence, frame)) if self.with_scan else None,
        )

    def scan(self, sequence: str, frame: int) -> np.ndarray:
        """The labelled frame's scan occupancy on the model grid, (X, Y, Z) float32 (``scan_occupancy``)."""
        stored = read_bits(sequence_dir(self.root, sequence) / "voxels" / f"{frame_name(frame)}.bin", self.grid)
        return scan_occupancy(stored, self.grid_downsample)

    def _resized_depth(self, depth: np.ndarray) -> np.ndarray:
        """A depth map at the model's image size, nearest neighbour (inf stays inf)."""
        if (depth.shape[1], depth.shape[0]) != self.image_size:
            depth = cv2.resize(depth, self.image_size, interpolation=cv2.INTER_NEAREST)
        return depth


def open_split(dataset_dir: str | os.PathLike[str], split: str, *, window: int, image_size: tuple[int, int],
               grid_downsample: int, image_root: str | os.PathLike[str] | None = None,
               with_depth: bool = False, stereo_root: str | os.PathLike[str] | None = None,
               with_scan: bool = False) -> tuple[OccupancyDataset, str]:
    """The ``OccupancyDataset`` of one split of a dataset folder (synthetic tree or prepared manifest),
    and the data's fingerprint (``manifest.data_fingerprint``) that checkpoints are checked against."""
    root, manifest = resolve_tree(dataset_dir)
    dataset = OccupancyDataset(root, splits_for(root, manifest, split), window=window, image_size=image_size,
                               grid_downsample=grid_downsample, image_root=image_root, with_depth=with_depth,
                               stereo_root=stereo_root, grid=grid_from_manifest(manifest), with_scan=with_scan)
    return dataset, data_fingerprint(manifest)
