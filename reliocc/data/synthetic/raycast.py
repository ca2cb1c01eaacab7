"""Exact ray casting of oriented boxes (and an optional floor plane), for pinhole and orthographic views.

A ray hits the nearest of: every box (the slab test in the box's own frame) and, when asked, the
horizontal plane ``z = floor_z``. Each box is only tested on the pixels of its projected screen
rectangle (exact culling: the rectangle bounds the projection of the box clipped to the near
plane), and boxes are drawn nearest first so that a box whose rectangle is already covered by
nearer hits is skipped. The result is the exact first hit of every pixel's ray, in metres along
the (unit) ray. Only IEEE basic operations are used (no BLAS, no SIMD-dispatched transcendental),
so the hits are the same on every CPU.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reliocc.data.synthetic import transforms as tf
from reliocc.data.synthetic.boxes import BoxSet

__all__ = ["PinholeView", "OrthoView", "Hit", "Rays", "Surface", "rays_for", "cast", "surface", "cast_rays",
           "FLOOR", "NO_HIT"]

FLOOR = -2
"""``Hit.index`` of a ray that ends on the floor plane."""
NO_HIT = -1
"""``Hit.index`` of a ray that hits nothing (sky)."""

_EDGES = np.array([(0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6), (3, 7)])
_SMALL_AREA = 64
"""Boxes covering at most this many pixels are cast together in one vectorised pass."""


@dataclass(frozen=True, slots=True, kw_only=True)
class PinholeView:
    """A pinhole camera: a world point X maps to pixel ``K @ M @ (X - centre)`` (then divided by depth).

    ``M`` (3, 3) need not be orthonormal (it is ``R`` of a calibration); pixel centres sit at
    integer (u, v); ``width`` x ``height`` pixels.
    """

    K: np.ndarray
    M: np.ndarray
    centre: np.ndarray
    width: int
    height: int
    near: float = 0.05

    def directions(self) -> np.ndarray:
        """(H, W, 3) unit ray directions in the world frame."""
        u, v = np.meshgrid(np.arange(self.width, dtype=np.float64), np.arange(self.height, dtype=np.float64))
        pix = np.stack([u, v, np.ones_like(u)], axis=-1)
        return tf.normalize(tf.apply_rotation(tf.inverse(tf.matmul(self.K, self.M)), pix))

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(..., 3) world points -> (u, v, depth along the optical axis)."""
        cam = tf.apply_rotation(self.M, np.asarray(points, dtype=np.float64) - self.centre)
        z = cam[..., 2]
        pix = tf.apply_rotation(self.K, cam)
        with np.errstate(divide="ignore", invalid="ignore"):
            return pix[..., 0] / z, pix[..., 1] / z, z


@dataclass(frozen=True, slots=True, kw_only=True)
class OrthoView:
    """Parallel rays of direction ``direction`` from the plane ``base + u * du + v * dv`` (u, v pixels)."""

    base: np.ndarray
    du: np.ndarray
    dv: np.ndarray
    direction: np.ndarray
    width: int
    height: int

    def origins(self) -> np.ndarray:
        u, v = np.meshgrid(np.arange(self.width, dtype=np.float64), np.arange(self.height, dtype=np.float64))
        return self.base + u[..., None] * self.du + v[..., None] * self.dv

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(..., 3) world points -> (u, v, distance along the rays from the origin plane)."""
        basis = np.stack([self.du, self.dv, self.direction], axis=1)  # columns
        coords = tf.apply_rotation(tf.inverse(basis), np.asarray(points, dtype=np.float64) - self.base)
        return coords[..., 0], coords[..., 1], coords[..., 2]


@dataclass(frozen=True, slots=True)
class Rays:
    """The rays of a view: unit directions and origins, each as three (H, W) components or scalars.

    A pinhole view has one origin (``point``, and scalar ``o``); an orthographic view one direction
    (scalar ``d``) and an origin per pixel.
    """

    o: tuple
    d: tuple
    point: np.ndarray | None
    shape: tuple[int, int]

    @property
    def dirs(self) -> np.ndarray:
        return np.stack(np.broadcast_arrays(*self.d, np.zeros(self.shape)), axis=-1)[..., :3]

    @property
    def origins(self) -> np.ndarray:
        return np.stack(np.broadcast_arrays(*self.o, np.zeros(self.shape)), axis=-1)[..., :3]

    def moved(self, point: np.ndarray, dirs: np.ndarray | None = None) -> Rays:
        """The same pinhole rays from another centre (and, given, other directions (H, W, 3))."""
        point = np.asarray(point, dtype=np.float64)
        d = self.d if dirs is None else tuple(np.ascontiguousarray(dirs[..., a]) for a in range(3))
        return Rays(o=tuple(float(v) for v in point), d=d, point=point, shape=self.shape)


def rays_for(view: PinholeView | OrthoView, dirs: np.ndarray | None = None) -> Rays:
    """The rays of ``view`` (pinhole ``dirs`` (H, W, 3) when already known, e.g. rotated from a camera frame)."""
    shape = (view.height, view.width)
    if isinstance(view, PinholeView):
        dirs = view.directions() if dirs is None else dirs
        point = np.asarray(view.centre, dtype=np.float64)
        return Rays(o=tuple(float(v) for v in point), d=tuple(np.ascontiguousarray(dirs[..., a]) for a in range(3)),
                    point=point, shape=shape)
    origins = view.origins()
    direction = tf.normalize(view.direction)
    return Rays(o=tuple(np.ascontiguousarray(origins[..., a]) for a in range(3)), d=tuple(float(v) for v in direction),
                point=None, shape=shape)


@dataclass(frozen=True, slots=True, kw_only=True)
class Hit:
    """Per-pixel first hit: ``t`` (H, W) metres along the ray (inf = none), ``index`` (H, W) box, FLOOR or NO_HIT."""

    t: np.ndarray
    index: np.ndarray
    rays: Rays

    def points(self) -> np.ndarray:
        """(H, W, 3) hit points in metres (inf / nan where nothing was hit)."""
        with np.errstate(invalid="ignore"):
            return self.rays.origins + self.t[..., None] * self.rays.dirs


def _local(rt: np.ndarray, o: tuple, pos: np.ndarray, d: tuple):
    """Ray origin and direction components in a box frame (rt = rot^T rows), broadcasting scalars and arrays."""
    ol, dl = [], []
    for a in range(3):
        r0, r1, r2 = rt[a]
        ol.append(r0 * (o[0] - pos[0]) + r1 * (o[1] - pos[1]) + r2 * (o[2] - pos[2]))
        dl.append(r0 * d[0] + r1 * d[1] + r2 * d[2])
    return ol, dl


def _slab(lo, hi, ol, dl):
    tnear = tfar = None
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for a in range(3):
            inv = 1.0 / dl[a]
            t0 = (lo[a] - ol[a]) * inv
            t1 = (hi[a] - ol[a]) * inv
            mn, mx = np.minimum(t0, t1), np.maximum(t0, t1)
            tnear = mn if tnear is None else np.maximum(tnear, mn)
            tfar = mx if tfar is None else np.minimum(tfar, mx)
    return tnear, tfar


def _slab_pinhole(rows, ol, lo, hi, dx, dy, dz):
    """``_slab`` for one box and a block of pinhole rays, with fewer temporaries (the same operations)."""
    tnear = tfar = None
    with np.errstate(divide="ignore", invalid="ignore", over="ignore"):
        for a in range(3):
            r0, r1, r2 = rows[a]
            dl = dx * r0
            dl += dy * r1
            dl += dz * r2
            np.divide(1.0, dl, out=dl)
            t0 = dl * (lo[a] - ol[a])
            dl *= hi[a] - ol[a]
            if tnear is None:
                tnear = np.minimum(t0, dl)
                tfar = np.maximum(t0, dl, out=t0)
            else:
                np.maximum(tnear, np.minimum(t0, dl), out=tnear)
                np.minimum(tfar, np.maximum(t0, dl, out=t0), out=tfar)
    return tnear, tfar


def cast(view: PinholeView | OrthoView, boxes: BoxSet, *, floor_z: float | None = None,
         max_distance: float = np.inf, initial_t: np.ndarray | None = None, rays: Rays | None = None,
         small_area: int = _SMALL_AREA) -> Hit:
    """Cast every pixel's ray of ``view`` against ``boxes`` and, when ``floor_z`` is given, the plane z = floor_z.

    ``initial_t`` (H, W) continues an earlier cast (its hits keep index NO_HIT): used to add moving
    boxes to a precomputed shadow map. ``rays`` are ``rays_for(view)`` when already prepared. Boxes
    covering at most ``small_area`` pixels are cast together in one vectorised pass (the hits do not
    depend on it).
    """
    if rays is None:
        rays = rays_for(view)
    h, w = rays.shape
    t = np.full((h, w), np.inf) if initial_t is None else np.array(initial_t, dtype=np.float64)
    index = np.full((h, w), NO_HIT, dtype=np.int32)
    if floor_z is not None and initial_t is None:
        oz, dz = np.broadcast_arrays(rays.o[2], rays.d[2], np.zeros((h, w)))[:2]
        with np.errstate(divide="ignore", invalid="ignore"):
            tg = np.where((dz < -1e-12) & (oz > floor_z), (floor_z - oz) / dz, np.inf)
        hit = np.isfinite(tg) & (tg <= max_distance)
        t[hit] = tg[hit]
        index[hit] = FLOOR
    if not len(boxes):
        return Hit(t=t, index=index, rays=rays)
    candidates = np.arange(len(boxes))
    pinhole = rays.point is not None
    if pinhole and np.isfinite(max_distance):
        candidates = np.flatnonzero(_distance(boxes, rays.point) <= max_distance)
    sub = boxes.select(candidates)
    rects, dmin = _screen_rects(view, sub, rays.point)
    area = (rects[:, 1] - rects[:, 0]) * (rects[:, 3] - rects[:, 2])
    visible = (rects[:, 1] > rects[:, 0]) & (rects[:, 3] > rects[:, 2]) & (dmin <= max_distance)
    large = visible & (area > small_area)
    rt = np.swapaxes(sub.rot, -1, -2)
    order = np.flatnonzero(large)[np.argsort(dmin[large], kind="stable")]
    rows_all, lo_all, hi_all = rt[order].tolist(), sub.lo[order].tolist(), sub.hi[order].tolist()
    pos_all, rect_all, dmin_all = sub.pos[order].tolist(), rects[order].tolist(), dmin[order].tolist()
    for n, k in enumerate(order):
        u0, u1, v0, v1 = rect_all[n]
        zb = t[v0:v1, u0:u1]
        if zb.max() <= dmin_all[n]:
            continue  # everything in its rectangle is already nearer
        sl = (slice(v0, v1), slice(u0, u1))
        if pinhole:
            rows, p = rows_all[n], pos_all[n]
            o = rays.o
            ol = [r[0] * (o[0] - p[0]) + r[1] * (o[1] - p[1]) + r[2] * (o[2] - p[2]) for r in rows]
            tnear, tfar = _slab_pinhole(rows, ol, lo_all[n], hi_all[n], rays.d[0][sl], rays.d[1][sl], rays.d[2][sl])
        else:
            ol, dl = _local(rt[k], tuple(c[sl] for c in rays.o), sub.pos[k], rays.d)
            tnear, tfar = _slab(sub.lo[k], sub.hi[k], ol, dl)
        hit = (tnear <= tfar) & (tnear > 0.0) & (tnear < zb)
        if max_distance < np.inf:
            hit &= tnear <= max_distance
        zb[hit] = tnear[hit]
        index[v0:v1, u0:u1][hit] = candidates[k]
    small = np.flatnonzero(visible & ~large)
    if small.size:
        _cast_small(t, index, candidates, small[np.argsort(dmin[small], kind="stable")], rects, sub, rt, rays,
                    max_distance)
    return Hit(t=t, index=index, rays=rays)


def _cast_small(t, index, candidates, ks, rects, sub: BoxSet, rt, rays: Rays, max_distance: float) -> None:
    """Cast many small boxes at once: every (box, pixel of its rectangle) pair, the nearest hit per pixel kept.

    Ties between boxes at equal distance go to the box earlier in ``ks`` (nearer first), as in the loop.
    """
    r = rects[ks]
    widths = r[:, 1] - r[:, 0]
    areas = widths * (r[:, 3] - r[:, 2])
    pair_box = np.repeat(np.arange(ks.size), areas)
    local = np.arange(pair_box.size) - np.repeat(np.cumsum(areas) - areas, areas)
    u = r[pair_box, 0] + local % widths[pair_box]
    v = r[pair_box, 2] + local // widths[pair_box]
    k = ks[pair_box]
    pinhole = rays.point is not None
    o = rays.o if pinhole else tuple(c[v, u] for c in rays.o)
    d = tuple(c[v, u] for c in rays.d) if pinhole else rays.d
    rtk = rt[k]                                     # (P, 3, 3)
    pos = sub.pos[k]
    ol, dl = _local(np.moveaxis(rtk, 0, -1), o, (pos[:, 0], pos[:, 1], pos[:, 2]), d)
    lo, hi = sub.lo[k], sub.hi[k]
    tnear, tfar = _slab((lo[:, 0], lo[:, 1], lo[:, 2]), (hi[:, 0], hi[:, 1], hi[:, 2]), ol, dl)
    hit = (tnear <= tfar) & (tnear > 0.0) & (tnear < t[v, u]) & (tnear <= max_distance)
    if not hit.any():
        return
    pix = v[hit] * t.shape[1] + u[hit]
    th, bh, rank = tnear[hit], candidates[k[hit]], pair_box[hit]
    order = np.lexsort((rank, th, pix))  # per pixel: nearest, then the earlier box
    pix, th, bh = pix[order], th[order], bh[order]
    first = np.ones(pix.size, dtype=bool)
    first[1:] = pix[1:] != pix[:-1]
    flat_t, flat_i = t.reshape(-1), index.reshape(-1)
    flat_t[pix[first]] = th[first]
    flat_i[pix[first]] = bh[first]


def _distance(boxes: BoxSet, point: np.ndarray) -> np.ndarray:
    """(N,) distance from ``point`` (3,) to each box (0 inside)."""
    local = tf.apply_rotation(np.swapaxes(boxes.rot, -1, -2), point - boxes.pos)
    gap = local - np.clip(local, boxes.lo, boxes.hi)
    return np.sqrt(gap[:, 0] * gap[:, 0] + gap[:, 1] * gap[:, 1] + gap[:, 2] * gap[:, 2])


def _screen_rects(view, boxes: BoxSet, origin_point: np.ndarray | None):
    """Pixel rectangles [u0, u1) x [v0, v1) bounding each box's projection, and a lower bound of its distance."""
    n = len(boxes)
    corners = boxes.corners()  # (N, 8, 3)
    if isinstance(view, PinholeView):
        u, v, z = view.project(corners)
        near = view.near
        front = z >= near
        a, b = corners[:, _EDGES[:, 0]], corners[:, _EDGES[:, 1]]
        za, zb = z[:, _EDGES[:, 0]], z[:, _EDGES[:, 1]]
        crosses = (za - near) * (zb - near) < 0
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(crosses, (near - za) / (zb - za), 0.0)
        cu, cv, _ = view.project(a + s[..., None] * (b - a))
        us = np.concatenate([np.where(front, u, np.nan), np.where(crosses, cu, np.nan)], axis=1)
        vs = np.concatenate([np.where(front, v, np.nan), np.where(crosses, cv, np.nan)], axis=1)
        any_front = front.any(axis=1)
        with np.errstate(invalid="ignore"):
            umin = np.where(any_front, np.nanmin(np.where(any_front[:, None], us, 0.0), axis=1), 0.0)
            umax = np.where(any_front, np.nanmax(np.where(any_front[:, None], us, 0.0), axis=1), -1.0)
            vmin = np.where(any_front, np.nanmin(np.where(any_front[:, None], vs, 0.0), axis=1), 0.0)
            vmax = np.where(any_front, np.nanmax(np.where(any_front[:, None], vs, 0.0), axis=1), -1.0)
        dmin = _distance(boxes, origin_point)
        width, height = view.width, view.height
    else:
        u, v, z = view.project(corners)
        umin, umax, vmin, vmax = u.min(1), u.max(1), v.min(1), v.max(1)
        any_front = np.ones(n, dtype=bool)
        dmin = z.min(axis=1)
        width, height = view.width, view.height
    big = 1e7
    umin, umax = np.clip(umin, -big, big), np.clip(umax, -big, big)
    vmin, vmax = np.clip(vmin, -big, big), np.clip(vmax, -big, big)
    u0 = np.clip(np.floor(umin).astype(np.int64), 0, width)
    u1 = np.clip(np.floor(umax).astype(np.int64) + 2, 0, width)
    v0 = np.clip(np.floor(vmin).astype(np.int64), 0, height)
    v1 = np.clip(np.floor(vmax).astype(np.int64) + 2, 0, height)
    u1 = np.where(any_front, u1, 0)
    return np.stack([u0, u1, v0, v1], axis=1), dmin


@dataclass(frozen=True, slots=True, kw_only=True)
class Surface:
    """What the rays of ``mask`` hit: world points, box-local points, the face and its world normal.

    Attributes:
        points: (N, 3) world hit points; ``local``: (N, 3) the same in the hit box's frame (world for the floor).
        axis: (N,) int8 local axis of the face's normal; ``sign``: (N,) int8 its direction (+1 / -1).
        normal: (N, 3) world unit normal; ``index``: (N,) box index or FLOOR.
    """

    points: np.ndarray
    local: np.ndarray
    axis: np.ndarray
    sign: np.ndarray
    normal: np.ndarray
    index: np.ndarray


def surface(hit: Hit, boxes: BoxSet, mask: np.ndarray | None = None) -> Surface:
    """The surface at the hits of ``mask`` (H, W) bool (default: every finite hit)."""
    if mask is None:
        mask = np.isfinite(hit.t)
    index = hit.index[mask]
    tt = hit.t[mask]
    rays = hit.rays
    if rays.point is not None:  # one origin: no per-pixel gather of it
        points = np.stack([rays.o[a] + tt * rays.d[a][mask] for a in range(3)], axis=-1)
    else:
        points = np.stack([rays.o[a][mask] + tt * rays.d[a] for a in range(3)], axis=-1)
    axis = np.full(index.shape, 2, dtype=np.int8)
    sign = np.ones(index.shape, dtype=np.int8)
    normal = np.zeros(points.shape)
    normal[:, 2] = 1.0
    on_box = index >= 0
    if on_box.all():
        local = np.empty_like(points)
    else:
        local = points.copy()
    if on_box.any():
        idx = index[on_box]
        rot = boxes.rot[idx]                                    # (N, 3, 3) world-from-local
        q = points[on_box] - boxes.pos[idx]
        p = np.stack([rot[:, 0, a] * q[:, 0] + rot[:, 1, a] * q[:, 1] + rot[:, 2, a] * q[:, 2] for a in range(3)],
                     axis=-1)                                   # R^T q, as BoxSet.to_local
        local[on_box] = p
        d_lo, d_hi = np.abs(p - boxes.lo[idx]), np.abs(p - boxes.hi[idx])
        near_lo = d_lo < d_hi
        a = np.where(near_lo, d_lo, d_hi).argmin(axis=1)
        rows = np.arange(a.size)
        s = np.where(near_lo[rows, a], -1, 1)
        axis[on_box] = a
        sign[on_box] = s
        normal[on_box] = rot[rows, :, a] * s[:, None]
    return Surface(points=points, local=local, axis=axis, sign=sign, normal=normal, index=index)


def cast_rays(origins: np.ndarray, dirs: np.ndarray, boxes: BoxSet) -> tuple[np.ndarray, np.ndarray]:
    """Every ray (M, 3) against every box (no culling): (M,) first-hit distance (inf = none) and box (-1)."""
    origins = np.asarray(origins, dtype=np.float64)
    dirs = np.asarray(dirs, dtype=np.float64)
    t = np.full(origins.shape[0], np.inf)
    index = np.full(origins.shape[0], NO_HIT, dtype=np.int64)
    if not len(boxes) or not origins.shape[0]:
        return t, index
    rt = np.moveaxis(np.swapaxes(boxes.rot, -1, -2), 0, -1)[..., None, :]   # (3, 3, 1, N)
    o = tuple(origins[:, a, None] for a in range(3))
    d = tuple(dirs[:, a, None] for a in range(3))
    pos = tuple(boxes.pos[None, :, a] for a in range(3))
    ol, dl = _local(rt, o, pos, d)
    tnear, tfar = _slab(tuple(boxes.lo[None, :, a] for a in range(3)), tuple(boxes.hi[None, :, a] for a in range(3)), ol, dl)
    ok = (tnear <= tfar) & (tnear > 0.0)
    tn = np.where(ok, tnear, np.inf)
    best = tn.argmin(axis=1)
    rows = np.arange(origins.shape[0])
    t = tn[rows, best]
    index = np.where(np.isfinite(t), best, NO_HIT)
    return t, index
