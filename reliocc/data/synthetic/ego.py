"""The ego car: its path through the streets, its speed over the frames and the attitude of its body.

The path is a polyline sampled every ``PATH_STEP_M``: a lane of the main street (the car keeps a
lateral offset in its lane and may change lanes with a smooth S-curve), and, at a junction, a
circular turn into a lane of the side street. The speed is drawn per drive: cruising, speeding up
from a stop, braking, or standing. The body rests on the ground tiles (four wheel contacts found
by casting down), so it pitches and rolls with the grade and the crossfall; the suspension adds
pitch from the acceleration (the nose dips when braking), a static load offset and a slow
bounce, all within about +-2 degrees. The velodyne sits ``sensor_height`` above the ground along
the body's up axis; its height is drawn per drive.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reliocc.data.synthetic import exactmath as em
from reliocc.data.synthetic import transforms as tf
from reliocc.data.synthetic.boxes import BoxSet
from reliocc.data.synthetic.raycast import cast_rays

__all__ = ["PATH_STEP_M", "Polyline", "Motion", "draw_motion", "ground_heights", "body_poses", "WHEELBASE_M", "TRACK_M"]

PATH_STEP_M = 0.25
WHEELBASE_M = 2.7
TRACK_M = 1.55
_DROP_FROM_M = 300.0


@dataclass(frozen=True, slots=True)
class Polyline:
    """A planar path: points (K, 2) with their arclength (K,); queried by arclength with linear interpolation."""

    xy: np.ndarray
    u: np.ndarray

    @staticmethod
    def through(xy: np.ndarray) -> Polyline:
        xy = np.asarray(xy, dtype=np.float64)
        seg = xy[1:] - xy[:-1]
        length = np.sqrt(seg[:, 0] * seg[:, 0] + seg[:, 1] * seg[:, 1])
        return Polyline(xy=xy, u=np.concatenate([[0.0], np.cumsum(length)]))

    @property
    def length(self) -> float:
        return float(self.u[-1])

    def at(self, u) -> tuple[np.ndarray, np.ndarray]:
        """Points (..., 2) and unit tangents (..., 2) at arclengths ``u`` (clamped to the path)."""
        u = np.clip(np.asarray(u, dtype=np.float64), 0.0, self.length)
        x = np.interp(u, self.u, self.xy[:, 0])
        y = np.interp(u, self.u, self.xy[:, 1])
        # tangents from central differences at the samples, interpolated
        t = np.gradient(self.xy, axis=0)
        tx = np.interp(u, self.u, t[:, 0])
        ty = np.interp(u, self.u, t[:, 1])
        n = np.sqrt(tx * tx + ty * ty)
        return np.stack([x, y], axis=-1), np.stack([tx / n, ty / n], axis=-1)


@dataclass(frozen=True, slots=True, kw_only=True)
class Motion:
    """Per-frame arclength along the path and the suspension state of one drive.

    Attributes:
        u: (F,) metres along the path; ``accel``: (F,) m/s^2 (10 frames a second).
        sensor_height: velodyne above the ground, metres; ``pitch0``, ``roll0``: static load offsets, radians.
        bounce: (amplitude pitch, amplitude roll, amplitude height m, period frames, phase) of the slow body motion.
    """

    u: np.ndarray
    accel: np.ndarray
    sensor_height: float
    pitch0: float
    roll0: float
    bounce: tuple[float, float, float, float, float]


def draw_motion(rng: np.random.Generator, frames: int, *, u_start: float, turning: bool) -> Motion:
    """A speed profile (m per frame at 10 Hz) and the body's suspension for ``frames`` frames from ``u_start``."""
    kind = rng.choice(["cruise", "accelerate", "brake", "stand"], p=[0.5, 0.2, 0.22, 0.08] if not turning
                      else [0.6, 0.2, 0.2, 0.0])  # nobody stops in the middle of a turn
    v_max = float(rng.uniform(0.45, 0.8)) if turning else float(rng.uniform(0.6, 1.5))
    if kind == "cruise":
        v0, a = v_max, float(rng.uniform(-0.004, 0.004))
    elif kind == "accelerate":
        v0, a = float(rng.uniform(0.0, 0.4)) * v_max, float(rng.uniform(0.01, 0.025))
    elif kind == "brake":
        v0, a = v_max, -float(rng.uniform(0.01, 0.03))
    else:
        v0, a = 0.0, 0.0
    v = np.clip(v0 + a * np.arange(frames), 0.0, max(v_max, v0))
    accel = np.where((v > 0) & (v < max(v_max, v0)), a, 0.0) * 100.0  # m/frame^2 -> m/s^2
    u = u_start + np.concatenate([[0.0], np.cumsum(v[:-1])])
    return Motion(u=u, accel=accel, sensor_height=float(rng.uniform(1.55, 1.9)),
                  pitch0=float(em.radians(rng.uniform(-0.8, 0.8))), roll0=float(em.radians(rng.uniform(-0.5, 0.5))),
                  bounce=(float(em.radians(rng.uniform(0.1, 0.5))), float(em.radians(rng.uniform(0.05, 0.3))),
                          float(rng.uniform(0.0, 0.02)), float(rng.uniform(5.0, 9.0)), float(rng.uniform(0, 2 * em.PI))))


def ground_heights(tiles: BoxSet, xy: np.ndarray) -> np.ndarray:
    """Height (M,) of the top of the ground tiles under points (M, 2): a ray cast straight down."""
    xy = np.asarray(xy, dtype=np.float64).reshape(-1, 2)
    origins = np.concatenate([xy, np.full((xy.shape[0], 1), _DROP_FROM_M)], axis=1)
    dirs = np.zeros_like(origins)
    dirs[:, 2] = -1.0
    t, _ = cast_rays(origins, dirs, tiles)
    return np.where(np.isfinite(t), _DROP_FROM_M - t, np.nan)


def body_poses(path: Polyline, u: np.ndarray, tiles: BoxSet, *, sensor_height: float, pitch=0.0, roll=0.0,
               lift=0.0) -> np.ndarray:
    """World-from-velodyne poses (F, 4, 4) of a car at arclengths ``u`` on ``path`` resting on ``tiles``.

    ``pitch``, ``roll`` (F,) or scalars: suspension angles (radians; pitch > 0 nose down) added to the
    attitude of the four wheel contacts; ``lift`` (F,) metres added to the sensor height.
    """
    xy, t = path.at(u)
    n = np.stack([-t[:, 1], t[:, 0]], axis=-1)
    hb, ht = WHEELBASE_M / 2, TRACK_M / 2
    contacts = np.concatenate([xy + hb * t + ht * n, xy + hb * t - ht * n, xy - hb * t + ht * n, xy - hb * t - ht * n])
    z = ground_heights(tiles, contacts).reshape(4, -1)
    if np.isnan(z).any():
        z = np.where(np.isnan(z), np.nanmin(z), z)
    fl, fr, bl, br = z
    slope_f = ((fl + fr) - (bl + br)) * 0.5 / WHEELBASE_M
    slope_l = ((fl + bl) - (fr + br)) * 0.5 / TRACK_M
    R = tf.frame_from_axes(np.stack([t[:, 0], t[:, 1], slope_f], axis=-1), np.stack([n[:, 0], n[:, 1], slope_l], axis=-1))
    F = xy.shape[0]
    suspension = tf.rotation_zyx(np.zeros(F), np.broadcast_to(np.asarray(pitch, dtype=np.float64), (F,)),
                                 np.broadcast_to(np.asarray(roll, dtype=np.float64), (F,)))
    R = tf.matmul(R, suspension)
    base = np.stack([xy[:, 0], xy[:, 1], 0.25 * (fl + fr + bl + br)], axis=-1)
    up = R[:, :, 2] * (sensor_height + np.broadcast_to(np.asarray(lift, dtype=np.float64), (F,)))[:, None]
    return tf.pose(R, base + up)


def suspension(motion: Motion, frames: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(pitch, roll, lift) per frame: load offset + braking dip (0.3 deg per m/s^2) + slow bounce."""
    ap, ar, ah, period, phase = motion.bounce
    s = em.sin(2 * em.PI * frames / period + phase)
    c = em.cos(2 * em.PI * frames / (period * 1.37) + phase)
    pitch = motion.pitch0 - float(em.radians(0.3)) * motion.accel[frames] + ap * s
    roll = motion.roll0 + ar * c
    return pitch, roll, ah * s


__all__ += ["suspension"]
