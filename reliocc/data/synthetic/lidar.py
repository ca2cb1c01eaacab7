"""A simulated 360-degree LiDAR on the car: range images, and which voxels a scan observes.

A scan is four pinhole range images (90 degrees each, in the sensor's frame, which turns and
tilts with the car) cast exactly against the world, limited to a vertical field of view and a
maximum range. The field of view reaches higher than KITTI's HDL-64E (-24.8 to +10 degrees instead
of +2): SemanticKITTI accumulates thousands of scans, from far away too, so the upper parts of
its grid are observed; a short synthetic drive would otherwise leave every voxel more than about
1 m above the sensor invalid. A voxel counts as observed from a pose when the ray from the sensor
towards the voxel's centre reaches the voxel before it hits anything (its range-image pixel's
range >= the distance at which that ray enters the voxel). SemanticKITTI marks voxels never
observed in any scan of a sequence as invalid; ``label_frames`` does the same for a sweep of poses
along the drive.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reliocc.data.synthetic import exactmath as em
from reliocc.data.synthetic import transforms as tf
from reliocc.data.synthetic.boxes import BoxSet
from reliocc.data.synthetic.raycast import PinholeView, cast, rays_for

__all__ = ["LidarSpec", "Scanner"]

_SMALL_AREA = 256
"""Range-image pixels under which a box is cast in the vectorised pass (faster for the LiDAR's small images)."""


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
        return LidarSpec(face_width=int(np.clip(np.ceil((em.PI / 2) / pixel_rad), 64, 512)))


def _face_matrix(k: int) -> np.ndarray:
    """Sensor -> face-camera rotation of face k, looking along azimuth k * 90 degrees (x right, y down, z forward)."""
    c, s = ((1, 0), (0, 1), (-1, 0), (0, -1))[k]
    return np.array([[s, -c, 0.0], [0.0, 0.0, -1.0], [c, s, 0.0]])


class Scanner:
    """Range images of the four faces from any sensor pose (the rays are prepared once in the sensor frame)."""

    def __init__(self, spec: LidarSpec) -> None:
        self.spec = spec
        w = spec.face_width
        f = w / 2.0
        tan_up = float(em.tan(em.radians(spec.fov_up_deg))) * float(np.sqrt(2.0)) + 2.0 / f
        tan_down = float(em.tan(em.radians(-spec.fov_down_deg))) * float(np.sqrt(2.0)) + 2.0 / f
        self.height = int(np.ceil((tan_up + tan_down) * f))
        self.K = np.array([[f, 0.0, (w - 1) / 2.0], [0.0, f, tan_up * f], [0.0, 0.0, 1.0]])
        self.faces = [_face_matrix(k) for k in range(4)]
        self.dirs = np.stack([PinholeView(K=self.K, M=M, centre=np.zeros(3), width=w, height=self.height).directions()
                              for M in self.faces])  # (4, H, W, 3) in the sensor frame
        self.sin_down = float(em.sin(em.radians(spec.fov_down_deg)))
        self.sin_up = float(em.sin(em.radians(spec.fov_up_deg)))
        z = self.dirs[..., 2]
        self.in_fov = (z >= self.sin_down) & (z <= self.sin_up)

    def face(self, boxes: BoxSet, pose: np.ndarray, k: int) -> np.ndarray:
        """(H, W) metres to the first hit on face ``k`` from the sensor at ``pose`` (world-from-sensor 4 x 4; inf: none)."""
        R, t = pose[:3, :3], pose[:3, 3]
        view = PinholeView(K=self.K, M=tf.matmul(self.faces[k], np.ascontiguousarray(R.T)), centre=t,
                           width=self.spec.face_width, height=self.height)
        rays = rays_for(view, tf.apply_rotation(R, self.dirs[k]))
        return cast(view, boxes, max_distance=self.spec.max_range_m, rays=rays, small_area=_SMALL_AREA).t

    def ranges(self, boxes: BoxSet, pose: np.ndarray) -> np.ndarray:
        """(4, H, W) metres to the first hit from the sensor at ``pose`` (world-from-sensor 4 x 4; inf: nothing in range)."""
        return np.stack([self.face(boxes, pose, k) for k in range(4)])

    def hit_points(self, ranges: np.ndarray) -> np.ndarray:
        """(N, 3) hit points in the sensor frame (1 cm behind the surface), inside the field of view."""
        finite = np.isfinite(ranges) & self.in_fov
        return self.dirs[finite] * (ranges[finite][:, None] + 0.01)

    def seen(self, ranges, points: np.ndarray, entry: np.ndarray, tolerance: float) -> np.ndarray:
        """Whether the scan reaches ``points`` (N, 3, sensor frame) before depth ``entry`` (N,) - tolerance.

        ``ranges``: the scan (4, H, W), or a function face k -> (H, W) called only for the faces the points fall on.
        """
        x, y, z = points[:, 0], points[:, 1], points[:, 2]
        dist = np.sqrt(x * x + y * y + z * z)
        forward = np.stack([x, y, -x, -y])
        face = forward.argmax(axis=0)
        cz = np.take_along_axis(forward, face[None], axis=0)[0]
        c = np.array([1.0, 0.0, -1.0, 0.0])[face]
        s = np.array([0.0, 1.0, 0.0, -1.0])[face]
        cx = s * x - c * y
        with np.errstate(divide="ignore", invalid="ignore"):
            u = np.rint(self.K[0, 0] * cx / cz + self.K[0, 2]).astype(np.int64)
            v = np.rint(self.K[1, 1] * (-z) / cz + self.K[1, 2]).astype(np.int64)
        ok = ((z >= self.sin_down * dist) & (z <= self.sin_up * dist) & (entry <= self.spec.max_range_m)
              & (u >= 0) & (u < self.spec.face_width) & (v >= 0) & (v < self.height) & (cz > 0))
        out = np.zeros(points.shape[0], dtype=bool)
        for k in range(4):
            i = np.flatnonzero(ok & (face == k))
            if i.size:
                image = ranges[k] if isinstance(ranges, np.ndarray) else ranges(k)
                out[i] = image[v[i], u[i]] >= entry[i] - tolerance
        return out
