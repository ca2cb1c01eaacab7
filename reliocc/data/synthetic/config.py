"""The synthetic world's parameters, validated, and the seeds every sequence draws from."""

from __future__ import annotations

from dataclasses import asdict, dataclass, field

import numpy as np

from reliocc.data.grid import SEMANTICKITTI_ORIGIN_M, SEMANTICKITTI_SHAPE, SEMANTICKITTI_VOXEL_M, VoxelGrid
from reliocc.errors import ConfigError
from reliocc.seeds import numpy_rng

__all__ = ["SPLITS", "SyntheticConfig", "GENERATOR_VERSION", "sequence_rng", "STREAM_WORLD",
           "STREAM_SENSOR", "STREAM_SENSOR_RIGHT", "SENSOR_STREAMS"]

SPLITS = ("train", "calib", "val")
GENERATOR_VERSION = "synthetic-street-3"
"""3: streets that bend, climb and meet at junctions, a car that turns, pitches and rolls, oriented boxes,
bytes independent of the CPU's instruction set (2: the right camera; 1: straight flat streets)."""
STREAM_WORLD = "world"
"""The world of a sequence: ``sequence_rng(seed, split, index, STREAM_WORLD)``."""
STREAM_SENSOR = "sensor_2"
"""Camera 2's sensor noise of frame t: ``sequence_rng(seed, split, index, STREAM_SENSOR, t)``."""
STREAM_SENSOR_RIGHT = "sensor_3"
"""Camera 3's sensor noise of frame t: ``sequence_rng(seed, split, index, STREAM_SENSOR_RIGHT, t)``."""
SENSOR_STREAMS = {2: STREAM_SENSOR, 3: STREAM_SENSOR_RIGHT}
"""Sensor-noise stream of each camera (KITTI camera id)."""
_EXTENT_M = tuple(n * SEMANTICKITTI_VOXEL_M for n in SEMANTICKITTI_SHAPE)


@dataclass(frozen=True, slots=True, kw_only=True)
class SyntheticConfig:
    """What the generator makes; the output depends on these values only (not on the worker count).

    Attributes:
        seed: data seed; sequence i of split s draws from the stream ("synthetic", s, i, ...) of it (``reliocc.seeds``).
        sequences: number of sequences per split (train, calib, val).
        frames_per_sequence: frames of each sequence (10 a second, 0-1.5 m apart), one number or one per split.
        label_every: a labelled frame every this many frames, 5 as in SemanticKITTI.
        first_label: the first labelled frame (one number or one per split): ``window`` or more gives every
            labelled frame a full history of earlier frames.
        image_width, image_height: rendered image size in pixels.
        grid: stored voxel grid shape (X, Y, Z) over SemanticKITTI's extent (51.2 x 51.2 x 6.4 m).
        world_voxel: the lattice the labels are voxelised on, metres (SemanticKITTI's 0.2 m); the stored voxel
            must be a whole multiple of it.
        sweep_step_m: spacing of the LiDAR poses along the drive that decide which voxels are observed.
    """

    seed: int
    sequences: dict[str, int] = field(default_factory=lambda: {"train": 6, "calib": 2, "val": 2})
    frames_per_sequence: int | dict[str, int] = 60
    label_every: int = 5
    first_label: int | dict[str, int] = 0
    image_width: int = 610
    image_height: int = 185
    grid: tuple[int, int, int] = (128, 128, 16)
    world_voxel: float = 0.2
    sweep_step_m: float = 4.0

    def __post_init__(self) -> None:
        if self.seed < 0:
            raise ConfigError(f"seed must be >= 0, got {self.seed}")
        if set(self.sequences) != set(SPLITS):
            raise ConfigError(f"sequences must give a count for each of {', '.join(SPLITS)}; got {sorted(self.sequences)}")
        for split, n in self.sequences.items():
            if n < 0:
                raise ConfigError(f"sequences.{split} must be >= 0, got {n}")
        if sum(self.sequences.values()) > 100:
            raise ConfigError("at most 100 sequences in all (two-digit names 00..99)")
        for name in ("frames_per_sequence", "first_label"):
            value = getattr(self, name)
            if isinstance(value, dict) and set(value) != set(SPLITS):
                raise ConfigError(f"{name} must be one number or give one for each of {', '.join(SPLITS)}; "
                                  f"got {sorted(value)}")
        for split in SPLITS:
            if self.frames_of(split) < 1 or self.label_every < 1:
                raise ConfigError(f"frames_per_sequence ({split}: {self.frames_of(split)}) and label_every must be >= 1")
            first = self._first_label(split)
            if first < 0 or first >= self.frames_of(split):
                raise ConfigError(f"first_label ({split}: {first}) must be in 0..frames_per_sequence - 1 "
                                  f"({self.frames_of(split) - 1})")
        if self.image_width < 16 or self.image_height < 8:
            raise ConfigError(f"image size {self.image_width}x{self.image_height} is too small (>= 16x8)")
        if len(self.grid) != 3 or min(self.grid) < 1:
            raise ConfigError(f"grid must be three positive voxel counts, got {self.grid}")
        sizes = [e / n for e, n in zip(_EXTENT_M, self.grid)]
        if max(sizes) - min(sizes) > 1e-9:
            raise ConfigError(f"grid {tuple(self.grid)} gives non-cubic voxels over 51.2 x 51.2 x 6.4 m ({sizes})")
        ratio = sizes[0] / self.world_voxel
        if abs(ratio - round(ratio)) > 1e-6 or round(ratio) < 1:
            raise ConfigError(f"grid voxel {sizes[0]:g} m must be a whole multiple of world_voxel {self.world_voxel:g} m")
        if self.sweep_step_m <= 0:
            raise ConfigError("sweep_step_m must be > 0")

    @property
    def stored_grid(self) -> VoxelGrid:
        return VoxelGrid(shape=tuple(int(n) for n in self.grid), voxel_size=_EXTENT_M[0] / self.grid[0],  # type: ignore[arg-type]
                         origin=SEMANTICKITTI_ORIGIN_M)

    def frames_of(self, split: str) -> int:
        """Frames of each sequence of ``split``."""
        f = self.frames_per_sequence
        return int(f[split]) if isinstance(f, dict) else int(f)

    def _first_label(self, split: str) -> int:
        f = self.first_label
        return int(f[split]) if isinstance(f, dict) else int(f)

    def labelled_frames(self, split: str) -> list[int]:
        """The labelled frames of each sequence of ``split``."""
        return list(range(self._first_label(split), self.frames_of(split), self.label_every))

    def sequence_plan(self) -> list[tuple[str, str, int]]:
        """(name, split, index in split) of every sequence: names 00, 01, ... over train, calib, val."""
        plan = []
        for split in SPLITS:
            for i in range(self.sequences[split]):
                plan.append((f"{len(plan):02d}", split, i))
        return plan

    def as_dict(self) -> dict:
        d = asdict(self)
        d["grid"] = list(self.grid)
        for name in ("frames_per_sequence", "first_label"):
            if isinstance(d[name], dict):
                d[name] = {split: int(d[name][split]) for split in SPLITS}
        return d


def sequence_rng(seed: int, split: str, index: int, stream: str, *extra: int) -> np.random.Generator:
    """The generator of one stream (world, sensor noise of a frame, ...) of one sequence."""
    return numpy_rng(seed, "synthetic", split, index, stream, *extra)
