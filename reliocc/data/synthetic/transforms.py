"""Rotations, rigid poses and small matrix algebra without BLAS, so every bit is the same on every CPU.

``@`` and ``np.linalg`` call BLAS / LAPACK kernels chosen per CPU (their sums run in another order
on AVX-512 than on AVX2); the generator's poses, camera views and voxel transforms use these
instead: explicit products summed in a fixed order, Gauss-Jordan elimination in Python floats and
angles through ``exactmath``.
"""

from __future__ import annotations

import numpy as np

from reliocc.data.synthetic import exactmath as em

__all__ = ["matmul", "apply", "apply_rotation", "rotation_zyx", "frame_from_axes", "pose", "rigid_inverse",
           "inverse", "solve", "normalize", "cross"]


def matmul(a, b) -> np.ndarray:
    """``a @ b`` for stacks of small matrices (..., n, m) x (..., m, k), summed over m in index order."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    out = a[..., :, 0, None] * b[..., None, 0, :]
    for j in range(1, a.shape[-1]):
        out = out + a[..., :, j, None] * b[..., None, j, :]
    return out


def apply_rotation(R, v) -> np.ndarray:
    """``v @ R.T`` for points or directions (..., 3) and one rotation (3, 3) or one per point (..., 3, 3)."""
    R = np.asarray(R, dtype=np.float64)
    v = np.asarray(v, dtype=np.float64)
    x, y, z = v[..., 0], v[..., 1], v[..., 2]
    return np.stack([R[..., i, 0] * x + R[..., i, 1] * y + R[..., i, 2] * z for i in range(3)], axis=-1)


def apply(T, points) -> np.ndarray:
    """Points (..., 3) mapped by the affine (3, 4) or (4, 4) matrix ``T`` (``R p + t``)."""
    T = np.asarray(T, dtype=np.float64)
    return apply_rotation(T[..., :3, :3], points) + T[..., :3, 3]


def normalize(v) -> np.ndarray:
    v = np.asarray(v, dtype=np.float64)
    n = np.sqrt(v[..., 0] * v[..., 0] + v[..., 1] * v[..., 1] + v[..., 2] * v[..., 2])
    return v / n[..., None]


def cross(a, b) -> np.ndarray:
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    return np.stack([a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1], a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2],
                     a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]], axis=-1)


def rotation_zyx(yaw, pitch=0.0, roll=0.0) -> np.ndarray:
    """Rotation (..., 3, 3) = Rz(yaw) Ry(pitch) Rx(roll), radians: heading about z, then nose down for pitch > 0, then roll."""
    (sy, cy), (sp, cp), (sr, cr) = em.sincos(yaw), em.sincos(pitch), em.sincos(roll)
    sy, cy, sp, cp, sr, cr = np.broadcast_arrays(sy, cy, sp, cp, sr, cr)
    return np.stack([
        np.stack([cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr], axis=-1),
        np.stack([sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr], axis=-1),
        np.stack([-sp, cp * sr, cp * cr], axis=-1),
    ], axis=-2)


def frame_from_axes(forward, left) -> np.ndarray:
    """Rotation (..., 3, 3) whose columns are ``forward`` normalised, ``left`` made orthogonal to it, and up."""
    x = normalize(forward)
    left = np.asarray(left, dtype=np.float64)
    dot = left[..., 0] * x[..., 0] + left[..., 1] * x[..., 1] + left[..., 2] * x[..., 2]
    y = normalize(left - dot[..., None] * x)
    z = cross(x, y)
    return np.stack([x, y, z], axis=-1)


def pose(R, t) -> np.ndarray:
    """(..., 4, 4) homogeneous pose from a rotation (..., 3, 3) and a translation (..., 3)."""
    R = np.asarray(R, dtype=np.float64)
    t = np.asarray(t, dtype=np.float64)
    shape = np.broadcast_shapes(R.shape[:-2], t.shape[:-1])
    out = np.zeros(shape + (4, 4))
    out[..., :3, :3] = R
    out[..., :3, 3] = t
    out[..., 3, 3] = 1.0
    return out


def rigid_inverse(T) -> np.ndarray:
    """Inverse of rigid poses (..., 4, 4): (R^T, -R^T t)."""
    T = np.asarray(T, dtype=np.float64)
    Rt = np.swapaxes(T[..., :3, :3], -1, -2)
    return pose(Rt, -apply_rotation(Rt, T[..., :3, 3]))


def inverse(M) -> np.ndarray:
    """Inverse of one small square matrix (n <= 8) by Gauss-Jordan elimination with partial pivoting."""
    A = [[float(v) for v in row] for row in np.asarray(M, dtype=np.float64)]
    n = len(A)
    inv = [[1.0 if i == j else 0.0 for j in range(n)] for i in range(n)]
    for col in range(n):
        pivot = max(range(col, n), key=lambda r: abs(A[r][col]))
        if A[pivot][col] == 0.0:
            raise np.linalg.LinAlgError("singular matrix")  # exact-ok: only the exception type
        A[col], A[pivot] = A[pivot], A[col]
        inv[col], inv[pivot] = inv[pivot], inv[col]
        p = A[col][col]
        A[col] = [v / p for v in A[col]]
        inv[col] = [v / p for v in inv[col]]
        for r in range(n):
            if r != col and A[r][col] != 0.0:
                f = A[r][col]
                A[r] = [a - f * b for a, b in zip(A[r], A[col])]
                inv[r] = [a - f * b for a, b in zip(inv[r], inv[col])]
    return np.array(inv, dtype=np.float64)


def solve(A, b) -> np.ndarray:
    """``inverse(A) @ b`` for one small system; ``b`` (n,) or (n, k)."""
    b = np.asarray(b, dtype=np.float64)
    a_inv = inverse(A)
    return matmul(a_inv, b[:, None])[:, 0] if b.ndim == 1 else matmul(a_inv, b)
