"""The synthetic world of one sequence: streets, static boxes, moving actors, the ego's poses, light.

World frame: x, y horizontal (metres), z up; streets run in any direction and follow their own
profile. Everything is an oriented box (``boxes``); the ground is a set of tiles among the static
boxes. The velodyne of frame t sits at ``poses[t]`` (world-from-velodyne, 4 x 4, with heading,
pitch and roll); ``sweep`` holds the poses the LiDAR is swept over to decide which voxels are ever
observed.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reliocc.data.synthetic import exactmath as em
from reliocc.data.synthetic import transforms as tf
from reliocc.data.synthetic.boxes import BoxSet
from reliocc.data.synthetic.ground import Markings
from reliocc.data.synthetic.layout import Street

__all__ = ["Actor", "Lighting", "World", "draw_lighting"]


@dataclass(frozen=True, slots=True, kw_only=True)
class Actor:
    """Boxes (in their own frame) moving along a street: lateral offset ``d``, ``s0`` at frame 0, ``speed`` m/frame.

    ``speed`` is signed along the street's s; the actor faces its direction of travel (``facing``
    +1 along s, -1 against). ``lift`` raises it above the street surface at its position (people
    on a sidewalk stand on the walk height, which ``on_walk`` selects).
    """

    boxes: BoxSet
    street: int
    d: float
    s0: float
    speed: float
    facing: int
    on_walk: bool = False

    def s_at(self, frame: float) -> float:
        return self.s0 + self.speed * frame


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
        phase = 2 * em.PI * frame / self.exposure_period + self.exposure_phase
        return float(self.exposure * (1 + self.exposure_wobble * float(em.sin(phase))))


@dataclass(frozen=True, slots=True, kw_only=True)
class World:
    """One sequence's world (see the module docstring); ``bounds`` = (x0, y0, x1, y1) of the ground, metres."""

    static: BoxSet
    streets: tuple[Street, ...]
    markings: tuple[Markings, ...]
    actors: tuple[Actor, ...]
    poses: np.ndarray
    sweep: np.ndarray
    lighting: Lighting
    bounds: tuple[float, float, float, float]
    floor_z: float
    sky_seed: int

    def world_from_velo(self, frame: int) -> np.ndarray:
        """(4, 4) pose of the velodyne of ``frame`` in the world."""
        return self.poses[frame].copy()

    def dynamic_at(self, frame: float) -> BoxSet:
        """The actors' boxes at ``frame``, each on its street's surface with the street's grade."""
        placed = []
        for a in self.actors:
            street = self.streets[a.street]
            s = a.s_at(frame)
            (xy, tangent, _) = street.plan.frame(s)
            z = float(street.walk_height(s, a.d) if a.on_walk else street.road_height(s, a.d))
            grade = float(street.profile.grade(s)) * a.facing
            fx, fy = float(tangent[0]) * a.facing, float(tangent[1]) * a.facing
            R = tf.frame_from_axes(np.array([fx, fy, grade]), np.array([-fy, fx, 0.0]))
            x, y = street.plan.point(s, a.d)
            placed.append(a.boxes.placed(R, np.array([float(x), float(y), z])))
        return BoxSet.concat(placed)

    def boxes_at(self, frame: float) -> BoxSet:
        """Static and moving boxes at ``frame``."""
        return BoxSet.concat([self.static, self.dynamic_at(frame)])


def draw_lighting(rng: np.random.Generator) -> Lighting:
    """Sun direction and colour, ambient light, sky and camera response of a sequence."""
    overcast = rng.random() < 0.3
    elevation = float(em.radians(rng.uniform(15.0, 65.0)))
    azimuth = float(rng.uniform(0, 2 * em.PI))
    (se, ce), (sa, ca) = em.sincos(elevation), em.sincos(azimuth)
    sun = np.array([float(ce * ca), float(ce * sa), float(se)])
    warm = max(0.0, (float(em.radians(30.0)) - elevation) / float(em.radians(15.0)))
    sun_rgb = np.array([1.0, 0.93 - 0.1 * warm, 0.85 - 0.2 * warm]) * (float(rng.uniform(0.6, 1.0)) if overcast
                                                                       else float(rng.uniform(2.6, 3.4)))
    ambient = np.array([0.62, 0.68, 0.80]) * (float(rng.uniform(1.1, 1.4)) if overcast else float(rng.uniform(0.55, 0.8)))
    zenith = np.array([0.55, 0.57, 0.60]) if overcast else np.array([0.18, 0.32, 0.68]) * float(rng.uniform(0.8, 1.1))
    horizon = np.array([0.78, 0.79, 0.80]) if overcast else np.array([0.62, 0.70, 0.82]) * float(rng.uniform(0.9, 1.05))
    return Lighting(sun=sun, sun_rgb=sun_rgb, ambient_rgb=ambient, sky_horizon=horizon, sky_zenith=zenith,
                    cloud_cover=float(rng.uniform(0.6, 1.0) if overcast else rng.uniform(0.0, 0.5)),
                    exposure=float(rng.uniform(1.6, 2.2)), exposure_wobble=float(rng.uniform(0.03, 0.12)),
                    exposure_period=float(rng.uniform(20.0, 60.0)), exposure_phase=float(rng.uniform(0, 2 * em.PI)),
                    noise_sigma=float(rng.uniform(0.006, 0.02)))
