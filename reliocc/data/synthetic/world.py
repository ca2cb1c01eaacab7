"""The synthetic world of one sequence: static boxes, a ground map, moving actors, the ego path, light.

World frame: x along the street (the ego drives towards +x), y to the left, z up, the road surface
at z = 0. Everything lies on a lattice of ``step`` metres. The ground is the plane z = 0 with a
class map (road, parking, terrain, ...): its voxels are the layer just below the plane; raised
ground (sidewalks) and everything else are boxes. The velodyne of frame t sits at
``(ego_x0 + ego_speed * t, ego_y, VELODYNE_HEIGHT_M)`` with its axes along the world's.
"""

from __future__ import annotations

from dataclasses import dataclass

import math

import numpy as np

from reliocc.classes import RAW_ID
from reliocc.data.synthetic.boxes import BoxSet
from reliocc.data.synthetic.rig import VELODYNE_HEIGHT_M

__all__ = ["GroundMap", "Actor", "Lighting", "World", "draw_lighting"]


@dataclass(frozen=True, slots=True, kw_only=True)
class GroundMap:
    """Raw class of the ground layer per lattice cell and road paint.

    Attributes:
        raw: (GX, GY) uint16 raw ids of cells [x0 + i, x0 + i + 1) x [y0 + j, ...) (lattice units).
        origin: (x0, y0) lattice indices of cell (0, 0); cells outside the map are terrain.
        paint: (PX, PY) bool, road markings at ``paint_step`` metres from ``paint_origin`` (metres).
        colours: raw id -> (3,) linear albedo of that ground class in this sequence.
        seed: texture salt of the ground.
    """

    raw: np.ndarray
    origin: tuple[int, int]
    paint: np.ndarray
    paint_origin: tuple[float, float]
    paint_step: float
    colours: dict[int, np.ndarray]
    seed: int

    def raw_at(self, x_m: np.ndarray, y_m: np.ndarray, step: float) -> np.ndarray:
        """Raw ground class under points (metres)."""
        i = np.floor(x_m / step).astype(np.int64) - self.origin[0]
        j = np.floor(y_m / step).astype(np.int64) - self.origin[1]
        inside = (i >= 0) & (i < self.raw.shape[0]) & (j >= 0) & (j < self.raw.shape[1])
        out = np.full(np.shape(x_m), RAW_ID["terrain"], dtype=np.uint16)
        out[inside] = self.raw[i[inside], j[inside]]
        return out

    def paint_at(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Whether points (metres) lie on a road marking."""
        i = np.floor((x_m - self.paint_origin[0]) / self.paint_step).astype(np.int64)
        j = np.floor((y_m - self.paint_origin[1]) / self.paint_step).astype(np.int64)
        inside = (i >= 0) & (i < self.paint.shape[0]) & (j >= 0) & (j < self.paint.shape[1])
        out = np.zeros(np.shape(x_m), dtype=bool)
        out[inside] = self.paint[i[inside], j[inside]]
        return out

    def layer(self, x_range: tuple[int, int], y_range: tuple[int, int]) -> np.ndarray:
        """Raw ids of the ground cells over lattice ranges [x0, x1) x [y0, y1), (X, Y) uint16."""
        (a, b), (c, d) = x_range, y_range
        out = np.full((b - a, d - c), RAW_ID["terrain"], dtype=np.uint16)
        ia0, ia1 = max(a, self.origin[0]), min(b, self.origin[0] + self.raw.shape[0])
        jc0, jc1 = max(c, self.origin[1]), min(d, self.origin[1] + self.raw.shape[1])
        if ia1 > ia0 and jc1 > jc0:
            out[ia0 - a: ia1 - a, jc0 - c: jc1 - c] = self.raw[ia0 - self.origin[0]: ia1 - self.origin[0],
                                                              jc0 - self.origin[1]: jc1 - self.origin[1]]
        return out


@dataclass(frozen=True, slots=True, kw_only=True)
class Actor:
    """Boxes that move at a constant ``velocity`` (vx, vy) metres per frame; ``boxes`` are at frame 0."""

    boxes: BoxSet
    velocity: tuple[float, float]

    def offset(self, frame: float, step: float) -> np.ndarray:
        """Lattice offset (3,) int64 of the actor at ``frame`` (rounded to whole steps)."""
        return np.array([np.floor(self.velocity[0] * frame / step + 0.5), np.floor(self.velocity[1] * frame / step + 0.5),
                         0], dtype=np.int64)


@dataclass(frozen=True, slots=True, kw_only=True)
class Lighting:
    """Light of a sequence (linear RGB): sun direction (towards the sun), sun and ambient colour, sky, camera."""

    sun: np.ndarray
    sun_rgb: np.ndarray
    ambient_rgb: np.ndarray
    sky_horizon: np.ndarray
    sky_zenith: np.ndarray
    cloud_cover: float
    exposure: float
    exposure_wobble: float
    exposure_period: float
    exposure_phase: float
    noise_sigma: float

    def exposure_at(self, frame: int) -> float:
        return float(self.exposure * (1 + self.exposure_wobble * np.sin(2 * np.pi * frame / self.exposure_period
                                                                         + self.exposure_phase)))


@dataclass(frozen=True, slots=True, kw_only=True)
class World:
    step: float
    static: BoxSet
    ground: GroundMap
    actors: tuple[Actor, ...]
    ego_x0: float
    ego_y: float
    ego_speed: float
    lighting: Lighting
    x_range: tuple[float, float]

    def ego_x(self, frame: float) -> float:
        return self.ego_x0 + self.ego_speed * frame

    def world_from_velo(self, frame: float) -> np.ndarray:
        """(4, 4) pose of the velodyne of ``frame`` in the world (a translation)."""
        pose = np.eye(4)
        pose[:3, 3] = (self.ego_x(frame), self.ego_y, VELODYNE_HEIGHT_M)
        return pose

    def dynamic_at(self, frame: float) -> BoxSet:
        """The actors' boxes at ``frame``."""
        return BoxSet.concat([a.boxes.shifted(a.offset(frame, self.step)) for a in self.actors])

    def boxes_at(self, frame: float) -> BoxSet:
        """Static and moving boxes at ``frame``."""
        return BoxSet.concat([self.static, self.dynamic_at(frame)])


def draw_lighting(rng: np.random.Generator) -> Lighting:
    """Sun direction and colour, ambient light, sky and camera response of a sequence."""
    overcast = rng.random() < 0.3
    elevation = math.radians(float(rng.uniform(15.0, 65.0)))
    azimuth = float(rng.uniform(0, 2 * math.pi))
    sun = np.array([math.cos(elevation) * math.cos(azimuth), math.cos(elevation) * math.sin(azimuth), math.sin(elevation)])
    warm = max(0.0, (math.radians(30) - elevation) / math.radians(15))
    sun_rgb = np.array([1.0, 0.93 - 0.1 * warm, 0.85 - 0.2 * warm]) * (float(rng.uniform(0.6, 1.0)) if overcast
                                                                       else float(rng.uniform(2.6, 3.4)))
    ambient = np.array([0.62, 0.68, 0.80]) * (float(rng.uniform(1.1, 1.4)) if overcast else float(rng.uniform(0.55, 0.8)))
    zenith = np.array([0.55, 0.57, 0.60]) if overcast else np.array([0.18, 0.32, 0.68]) * float(rng.uniform(0.8, 1.1))
    horizon = np.array([0.78, 0.79, 0.80]) if overcast else np.array([0.62, 0.70, 0.82]) * float(rng.uniform(0.9, 1.05))
    return Lighting(sun=sun, sun_rgb=sun_rgb, ambient_rgb=ambient, sky_horizon=horizon, sky_zenith=zenith,
                    cloud_cover=float(rng.uniform(0.6, 1.0) if overcast else rng.uniform(0.0, 0.5)),
                    exposure=float(rng.uniform(1.6, 2.2)), exposure_wobble=float(rng.uniform(0.03, 0.12)),
                    exposure_period=float(rng.uniform(20.0, 60.0)), exposure_phase=float(rng.uniform(0, 2 * math.pi)),
                    noise_sigma=float(rng.uniform(0.006, 0.02)))
