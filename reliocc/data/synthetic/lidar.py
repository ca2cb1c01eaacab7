"""A simulated 360-degree LiDAR: range images, scan occupancy and which voxels it ever observes.

A scan is four axis-aligned pinhole range images (90 degrees each) cast exactly against the world,
limited to a vertical field of view and a maximum range. The field of view reaches lower than
KITTI's HDL-64E looks up (-24.8 to +10 degrees instead of +2): SemanticKITTI accumulates thousands
of scans, from far away too, so the upper parts of its grid are observed; a 60-frame synthetic
drive would otherwise leave every voxel more than about 1 m above the sensor invalid.
A voxel counts as observed from a position when the ray from the sensor towards the voxel's
centre reaches the voxel before it hits anything (its range-image pixel's range >= the distance
at which that ray enters the voxel). SemanticKITTI marks voxels never observed in any scan of a
sequence as invalid; ``observed_volume`` does the same for a sweep of positions along the street.

Sensor positions sit on voxel boundaries along x, so the geometry of voxels relative to the
sensor is computed once (``VisibilityTable``) and reused for every position.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reliocc.data.synthetic.boxes import BoxSet
from reliocc.data.synthetic.raycast import PinholeView, Rays, cast, rays_for

__all__ = ["LidarSpec", "Scanner", "VisibilityTable"]


@dataclass(frozen=True, slots=True, kw_only=True)
class LidarSpec:
    """Vertical field of view (degrees), maximum range (metres) and range-image width per 90-degree face."""

    fov_down_deg: float = -24.8
    fov_up_deg: float = 10.0
    max_range_m: float = 80.0
    face_width: int = 192

    @staticmethod
    def for_voxel(voxel_m: float) -> LidarSpec:
        """Range images fine enough that a voxel 40 m away covers a pixel (about 157 px per face at 0.4 m)."""
        pixel_rad = voxel_m / 40.0
        return LidarSpec(face_width=int(np.clip(np.ceil((np.pi / 2) / pixel_rad), 64, 512)))


def _face_matrix(k: int) -> np.ndarray:
    """World -> camera rotation of face k, looking along azimuth k * 90 degrees (x right, y down, z forward)."""
    a = k * np.pi / 2
    c, s = round(np.cos(a)), round(np.sin(a))
    return np.array([[s, -c, 0.0], [0.0, 0.0, -1.0], [c, s, 0.0]])


class Scanner:
    """Range images of the four faces from any sensor position (the rays are prepared once)."""

    def __init__(self, spec: LidarSpec) -> None:
        self.spec = spec
        w = spec.face_width
        f = w / 2.0
        tan_up = np.tan(np.radians(spec.fov_up_deg)) * np.sqrt(2) + 2.0 / f
        tan_down = np.tan(np.radians(-spec.fov_down_deg)) * np.sqrt(2) + 2.0 / f
        self.height = int(np.ceil((tan_up + tan_down) * f))
        self.K = np.array([[f, 0.0, (w - 1) / 2.0], [0.0, f, tan_up * f], [0.0, 0.0, 1.0]])
        self.faces = [PinholeView(K=self.K, M=_face_matrix(k), centre=np.zeros(3), width=w, height=self.height)
                      for k in range(4)]
        self._rays = [rays_for(v) for v in self.faces]
        dirs = np.stack([r.dirs for r in self._rays])  # (4, H, W, 3)
        elevation = np.degrees(np.arcsin(np.clip(dirs[..., 2], -1, 1)))
        self.in_fov = (elevation >= spec.fov_down_deg) & (elevation <= spec.fov_up_deg)
        self.dirs = dirs

    def ranges(self, boxes: BoxSet, position: np.ndarray, step: float) -> np.ndarray:
        """(4, H, W) metres to the first hit from ``position`` (inf: nothing within range)."""
        position = np.asarray(position, dtype=np.float64)
        out = np.empty((4, self.height, self.spec.face_width))
        for k, (view, base) in enumerate(zip(self.faces, self._rays)):
            moved = PinholeView(K=view.K, M=view.M, centre=position, width=view.width, height=view.height)
            rays = Rays(origins=np.broadcast_to(position, base.dirs.shape), dirs=base.dirs, inv=base.inv,
                        org=list(position), origin_point=position)
            out[k] = cast(moved, boxes, step, max_distance=self.spec.max_range_m, rays=rays).t
        return out

    def hit_points(self, ranges: np.ndarray) -> np.ndarray:
        """(N, 3) hit points relative to the sensor (1 cm behind the surface), inside the field of view."""
        finite = np.isfinite(ranges) & self.in_fov
        return self.dirs[finite] * (ranges[finite][:, None] + 0.01)  # 1 cm inside the surface


@dataclass(frozen=True, slots=True, kw_only=True)
class VisibilityTable:
    """Voxels of a (X, Y, Z) volume seen from a sensor on the voxel boundary x = j * voxel.

    For every voxel within range and field of view, relative to a sensor at j = 0: its flat index
    ``base`` (add ``j * Y * Z`` for the sensor at j), its x index ``rel_x`` (add j), the flat
    range-image pixel of its centre's direction and the distance at which that ray enters it.
    """

    base: np.ndarray
    rel_x: np.ndarray
    pixel: np.ndarray
    t_entry: np.ndarray
    shape: tuple[int, int, int]

    @staticmethod
    def build(scanner: Scanner, shape: tuple[int, int, int], voxel: float, sensor_yz: tuple[float, float]) -> VisibilityTable:
        """``sensor_yz``: the sensor's y and z in metres from the volume's low corner."""
        spec = scanner.spec
        reach = int(np.ceil(spec.max_range_m / voxel)) + 1
        rx = np.arange(-reach, reach, dtype=np.int64)
        iy = np.arange(shape[1], dtype=np.int64)
        iz = np.arange(shape[2], dtype=np.int64)
        gx, gy, gz = np.meshgrid(rx, iy, iz, indexing="ij")
        gx, gy, gz = gx.reshape(-1), gy.reshape(-1), gz.reshape(-1)
        centre = np.stack([(gx + 0.5) * voxel, (gy + 0.5) * voxel - sensor_yz[0], (gz + 0.5) * voxel - sensor_yz[1]], axis=1)
        dist = np.linalg.norm(centre, axis=1)
        d = centre / np.maximum(dist, 1e-9)[:, None]
        elevation = np.degrees(np.arcsin(np.clip(d[:, 2], -1, 1)))
        half = voxel / 2
        safe = np.where(np.abs(d) < 1e-12, 1e-12, d)
        t0 = (centre - half) / safe
        t1 = (centre + half) / safe
        t_entry = np.maximum(np.minimum(t0, t1).max(axis=1), 0.0)
        azimuth = np.arctan2(d[:, 1], d[:, 0])
        face = np.mod(np.rint(azimuth / (np.pi / 2)).astype(np.int64), 4)
        M = np.stack([_face_matrix(k) for k in range(4)])[face]  # (N, 3, 3)
        cam = np.einsum("nij,nj->ni", M, d)
        K = scanner.K
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.rint(K[0, 0] * cam[:, 0] / cam[:, 2] + K[0, 2]).astype(np.int64)
            v = np.rint(K[1, 1] * cam[:, 1] / cam[:, 2] + K[1, 2]).astype(np.int64)
        keep = ((elevation >= spec.fov_down_deg) & (elevation <= spec.fov_up_deg) & (t_entry <= spec.max_range_m)
                & (u >= 0) & (u < spec.face_width) & (v >= 0) & (v < scanner.height))
        pixel = (face * scanner.height + v) * spec.face_width + u
        base = (gx * shape[1] + gy) * shape[2] + gz
        return VisibilityTable(base=base[keep], rel_x=gx[keep], pixel=pixel[keep], t_entry=t_entry[keep],
                               shape=shape)

    def seen(self, ranges: np.ndarray, j: int, tolerance: float) -> np.ndarray:
        """Flat indices of voxels observed by a scan ``ranges`` (4, H, W) from the sensor at x boundary ``j``."""
        x = self.rel_x + j
        inside = (x >= 0) & (x < self.shape[0])
        flat = ranges.reshape(-1)
        seen = inside & (flat[self.pixel] >= self.t_entry - tolerance)
        return self.base[seen] + j * self.shape[1] * self.shape[2]
