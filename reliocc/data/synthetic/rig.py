"""The synthetic car's sensor rig: KITTI's calibration (sequences 04-10), scaled to the image size.

The colour cameras (left P2, right P3) and the velodyne -> camera 0 transform (Tr) are KITTI
odometry's published values; both cameras are rendered exactly where their projections put them
(P3 = K [I | t3] with P2's K; camera 3's centre 0.535 m right of camera 2's). Intrinsics refer to
the 1220 x 370 crop SSC methods use (a top-left crop, so the numbers are those of the 1241 x 376
image) and are scaled to the rendered size. The velodyne's height above the road is drawn per
drive (``ego``); KITTI's is about 1.73 m. Views are built without BLAS (``transforms``), so they
are the same on every CPU.
"""

from __future__ import annotations

import numpy as np

from reliocc.data.camera import scale_projection
from reliocc.data.semantickitti import Calib
from reliocc.data.synthetic import transforms as tf
from reliocc.data.synthetic.raycast import PinholeView
from reliocc.errors import ConfigError

__all__ = ["KITTI_IMAGE_SIZE", "CAMERA_IDS", "kitti_calib", "camera_view", "projection_view"]

KITTI_IMAGE_SIZE = (1220, 370)
"""(W, H) of the crop the KITTI intrinsics below are quoted for."""
CAMERA_IDS = (2, 3)
"""KITTI's colour cameras: 2 (left, ``P2``, ``image_2/``) and 3 (right, ``P3``, ``image_3/``)."""

_P0 = np.array([[7.070912e02, 0.0, 6.018873e02, 0.0], [0.0, 7.070912e02, 1.831104e02, 0.0], [0.0, 0.0, 1.0, 0.0]])
_P1 = np.array([[7.070912e02, 0.0, 6.018873e02, -3.798145e02], [0.0, 7.070912e02, 1.831104e02, 0.0], [0.0, 0.0, 1.0, 0.0]])
_P2 = np.array([[7.070912e02, 0.0, 6.018873e02, 4.688783e01], [0.0, 7.070912e02, 1.831104e02, 1.178601e-01],
                [0.0, 0.0, 1.0, 6.203223e-03]])
_P3 = np.array([[7.070912e02, 0.0, 6.018873e02, -3.334597e02], [0.0, 7.070912e02, 1.831104e02, 1.930130e00],
                [0.0, 0.0, 1.0, 3.318498e-03]])
_TR = np.array([
    [-1.857739385241e-03, -9.999659513510e-01, -8.039975204516e-03, -4.784029760483e-03],
    [-6.481465826011e-03, 8.051860151134e-03, -9.999466081774e-01, -7.337429464231e-02],
    [9.999773098287e-01, -1.805528627661e-03, -6.496203536139e-03, -3.339968064433e-01],
    [0.0, 0.0, 0.0, 1.0],
])


def kitti_calib(width: int, height: int) -> Calib:
    """KITTI's calibration with every projection scaled to a ``width`` x ``height`` image."""
    size = (width, height)
    return Calib(P0=scale_projection(_P0, KITTI_IMAGE_SIZE, size), P1=scale_projection(_P1, KITTI_IMAGE_SIZE, size),
                 P2=scale_projection(_P2, KITTI_IMAGE_SIZE, size), P3=scale_projection(_P3, KITTI_IMAGE_SIZE, size),
                 Tr=_TR.copy())


def camera_view(calib: Calib, world_from_velo: np.ndarray, width: int, height: int, *, camera: int = 2) -> PinholeView:
    """Camera ``camera`` (2: ``P2``, 3: ``P3``) as a pinhole view in the world, for the velodyne pose (4, 4)."""
    if camera not in CAMERA_IDS:
        raise ConfigError(f"camera must be one of {CAMERA_IDS}, got {camera!r}")
    return projection_view(calib.P2 if camera == 2 else calib.P3, calib.Tr, world_from_velo, width, height)


def projection_view(P: np.ndarray, Tr: np.ndarray, world_from_velo: np.ndarray, width: int, height: int) -> PinholeView:
    """The pinhole view of a rectified KITTI projection ``P = K [I | t]`` (3, 4) of camera-0 coordinates.

    A world point X projects to ``P @ Tr @ inv(world_from_velo) @ X``; writing that 3x4 matrix as
    ``[A | b]`` gives ``K @ M @ (X - c)`` with ``K = P[:, :3]``, ``M = inv(K) @ A`` and ``c = -inv(A) @ b``.
    """
    K = np.asarray(P, dtype=np.float64)[:, :3]
    if np.any(K[2] != (0.0, 0.0, 1.0)) or K[1, 0] != 0.0:
        raise ConfigError(f"expected a rectified projection K [I | t] (K upper triangular, last row 0 0 1), got {K.tolist()}")
    full = tf.matmul(tf.matmul(np.asarray(P, dtype=np.float64), np.asarray(Tr, dtype=np.float64)),
                     tf.rigid_inverse(world_from_velo))
    A, b = full[:, :3], full[:, 3]
    return PinholeView(K=K.copy(), M=tf.solve(K, A), centre=-tf.solve(A, b), width=width, height=height)
