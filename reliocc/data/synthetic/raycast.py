"""Exact ray casting of lattice boxes and the ground plane, for pinhole and orthographic views.

A ray hits the nearest of: the ground plane z = 0 (going down) and every box (slab test). Each box
is only tested on the pixels of its projected screen rectangle (exact culling: the rectangle
bounds the projection of the box clipped to the near plane), and boxes are drawn nearest first so
that a box whose rectangle is already covered by nearer hits is skipped. The result is the exact
first hit of every pixel's ray, in metres along the (unit) ray.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reliocc.data.synthetic.boxes import BoxSet

__all__ = ["transform", "PinholeView", "OrthoView", "Hit", "Rays", "rays_for", "cast", "GROUND", "NO_HIT", "hit_faces"]

GROUND = -2
"""``Hit.index`` of a ray that ends on the ground plane z = 0."""
NO_HIT = -1
"""``Hit.index`` of a ray that hits nothing (sky)."""

def transform(points: np.ndarray, matrix: np.ndarray) -> np.ndarray:
    """``points @ matrix.T`` for (..., 3) points without BLAS (whose threads stall on a busy machine)."""
    return np.einsum("...j,ij->...i", points, matrix)


_EDGES = np.array([(0, 1), (2, 3), (4, 5), (6, 7), (0, 2), (1, 3), (4, 6), (5, 7), (0, 4), (1, 5), (2, 6), (3, 7)])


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
        inv = np.linalg.inv(self.K @ self.M)
        d = transform(pix, inv)
        return d / np.linalg.norm(d, axis=-1, keepdims=True)

    def project(self, points: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(..., 3) world points -> (u, v, depth along the optical axis)."""
        cam = transform(points - self.centre, self.M)
        z = cam[..., 2]
        pix = transform(cam, self.K)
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
        coords = transform(points - self.base, np.linalg.inv(basis))
        return coords[..., 0], coords[..., 1], coords[..., 2]


@dataclass(frozen=True, slots=True, kw_only=True)
class Hit:
    """Per-pixel first hit: ``t`` (H, W) metres along the ray (inf = none), ``index`` (H, W) box or GROUND/NO_HIT."""

    t: np.ndarray
    index: np.ndarray
    origins: np.ndarray
    dirs: np.ndarray

    def points(self) -> np.ndarray:
        """(H, W, 3) hit points in metres (inf where nothing was hit)."""
        with np.errstate(invalid="ignore"):
            return self.origins + self.t[..., None] * self.dirs


@dataclass(frozen=True, slots=True)
class Rays:
    """The rays of a view, prepared once: origins, unit directions and their per-axis inverses."""

    origins: np.ndarray
    dirs: np.ndarray
    inv: list
    org: list
    origin_point: np.ndarray | None


def rays_for(view: PinholeView | OrthoView) -> Rays:
    """Prepare the rays of ``view`` (reuse them across frames when only boxes change)."""
    if isinstance(view, PinholeView):
        dirs = view.directions()
        origin_point = np.asarray(view.centre, dtype=np.float64)
        origins = np.broadcast_to(origin_point, dirs.shape)
        org = list(origin_point)
    else:
        origins = view.origins()
        dirs = np.broadcast_to(view.direction / np.linalg.norm(view.direction), origins.shape)
        origin_point = None
        org = [np.ascontiguousarray(origins[..., a]) for a in range(3)]
    safe = np.where(np.abs(dirs) < 1e-12, 1e-12, dirs)
    inv = [np.ascontiguousarray(1.0 / safe[..., a]) for a in range(3)]
    return Rays(origins=origins, dirs=dirs, inv=inv, org=org, origin_point=origin_point)


def cast(view: PinholeView | OrthoView, boxes: BoxSet, step: float, *, ground: bool = True,
         max_distance: float = np.inf, initial_t: np.ndarray | None = None, rays: Rays | None = None) -> Hit:
    """Cast every pixel's ray of ``view`` against ``boxes`` (lattice ``step`` metres) and the ground.

    ``initial_t`` (H, W) continues an earlier cast (its hits keep index NO_HIT): used to add moving
    boxes to a precomputed shadow map. ``rays`` are ``rays_for(view)`` when already prepared.
    """
    if rays is None:
        rays = rays_for(view)
    origins, dirs, inv, org, origin_point = rays.origins, rays.dirs, rays.inv, rays.org, rays.origin_point
    h, w = view.height, view.width

    t = np.full((h, w), np.inf) if initial_t is None else np.array(initial_t, dtype=np.float64)
    index = np.full((h, w), NO_HIT, dtype=np.int32)
    if ground and initial_t is None:
        oz = origins[..., 2]
        down = dirs[..., 2] < -1e-12
        with np.errstate(divide="ignore", invalid="ignore"):
            tg = np.where(down & (oz > 0), -oz / dirs[..., 2], np.inf)
        hit_ground = np.isfinite(tg) & (tg <= max_distance) & (tg < t)
        t[hit_ground] = tg[hit_ground]
        index[hit_ground] = GROUND

    if len(boxes):
        lo = boxes.lo.astype(np.float64) * step
        hi = boxes.hi.astype(np.float64) * step
        candidates = np.arange(len(boxes))
        if origin_point is not None and np.isfinite(max_distance):
            reach = np.linalg.norm(np.clip(origin_point, lo, hi) - origin_point, axis=1)
            candidates = np.flatnonzero(reach <= max_distance)
        rects, dmin = _screen_rects(view, lo[candidates], hi[candidates], origin_point)
        area = (rects[:, 1] - rects[:, 0]) * (rects[:, 3] - rects[:, 2])
        visible = (rects[:, 1] > rects[:, 0]) & (rects[:, 3] > rects[:, 2]) & (dmin <= max_distance)
        large = visible & (area > _SMALL_AREA)
        for k in np.flatnonzero(large)[np.argsort(dmin[large], kind="stable")]:
            i = candidates[k]
            u0, u1, v0, v1 = rects[k]
            zb = t[v0:v1, u0:u1]
            if zb.max() <= dmin[k]:
                continue  # everything in its rectangle is already nearer
            tnear, tfar = _slab(lo[i], hi[i], org, inv, v0, v1, u0, u1, origin_point is None)
            hit = (tnear <= tfar) & (tnear > 0.0) & (tnear < zb)
            if max_distance < np.inf:
                hit &= tnear <= max_distance
            zb[hit] = tnear[hit]
            index[v0:v1, u0:u1][hit] = i
        small = np.flatnonzero(visible & ~large)
        if small.size:
            _cast_small(t, index, candidates, small[np.argsort(dmin[small], kind="stable")], rects, lo, hi, org, inv,
                        origin_point is None, max_distance)
    return Hit(t=t, index=index, origins=np.asarray(origins), dirs=np.asarray(dirs))


_SMALL_AREA = 64
"""Boxes covering at most this many pixels are cast together in one vectorised pass."""


def _cast_small(t, index, candidates, ks, rects, lo, hi, org, inv, per_pixel_origin: bool, max_distance: float) -> None:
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
    boxes_i = candidates[ks][pair_box]
    tnear = np.full(u.size, -np.inf)
    tfar = np.full(u.size, np.inf)
    for a in range(3):
        ia = inv[a][v, u]
        oa = org[a][v, u] if per_pixel_origin else org[a]
        t0 = (lo[boxes_i, a] - oa) * ia
        t1 = (hi[boxes_i, a] - oa) * ia
        tnear = np.maximum(tnear, np.minimum(t0, t1))
        tfar = np.minimum(tfar, np.maximum(t0, t1))
    hit = (tnear <= tfar) & (tnear > 0.0) & (tnear < t[v, u]) & (tnear <= max_distance)
    if not hit.any():
        return
    pix = v[hit] * t.shape[1] + u[hit]
    th, bh, rank = tnear[hit], boxes_i[hit], pair_box[hit]
    order = np.lexsort((rank, th, pix))  # per pixel: nearest, then the earlier box
    pix, th, bh = pix[order], th[order], bh[order]
    first = np.ones(pix.size, dtype=bool)
    first[1:] = pix[1:] != pix[:-1]
    flat_t, flat_i = t.reshape(-1), index.reshape(-1)
    flat_t[pix[first]] = th[first]
    flat_i[pix[first]] = bh[first]


def _slab(lo, hi, org, inv, v0, v1, u0, u1, per_pixel_origin: bool):
    tnear = None
    tfar = None
    for a in range(3):
        ia = inv[a][v0:v1, u0:u1]
        oa = org[a][v0:v1, u0:u1] if per_pixel_origin else org[a]
        t0 = (lo[a] - oa) * ia
        t1 = (hi[a] - oa) * ia
        mn = np.minimum(t0, t1)
        mx = np.maximum(t0, t1)
        tnear = mn if tnear is None else np.maximum(tnear, mn, out=tnear)
        tfar = mx if tfar is None else np.minimum(tfar, mx, out=tfar)
    return tnear, tfar


def _screen_rects(view, lo: np.ndarray, hi: np.ndarray, origin_point: np.ndarray | None):
    """Pixel rectangles [u0, u1) x [v0, v1) bounding each box's projection, and a lower bound of its distance."""
    n = lo.shape[0]
    bits = np.array([[(k >> 2) & 1, (k >> 1) & 1, k & 1] for k in range(8)], dtype=np.float64)
    corners = lo[:, None, :] + bits[None] * (hi - lo)[:, None, :]  # (N, 8, 3)
    if isinstance(view, PinholeView):
        u, v, z = view.project(corners)
        near = view.near
        front = z >= near
        # points where box edges cross the near plane
        a, b = corners[:, _EDGES[:, 0]], corners[:, _EDGES[:, 1]]
        za, zb = z[:, _EDGES[:, 0]], z[:, _EDGES[:, 1]]
        crosses = (za - near) * (zb - near) < 0
        with np.errstate(divide="ignore", invalid="ignore"):
            s = np.where(crosses, (near - za) / (zb - za), 0.0)
        cross_pts = a + s[..., None] * (b - a)
        cu, cv, _ = view.project(cross_pts)
        us = np.concatenate([np.where(front, u, np.nan), np.where(crosses, cu, np.nan)], axis=1)
        vs = np.concatenate([np.where(front, v, np.nan), np.where(crosses, cv, np.nan)], axis=1)
        any_front = front.any(axis=1)
        with np.errstate(invalid="ignore"):
            umin = np.where(any_front, np.nanmin(np.where(any_front[:, None], us, 0.0), axis=1), 0.0)
            umax = np.where(any_front, np.nanmax(np.where(any_front[:, None], us, 0.0), axis=1), -1.0)
            vmin = np.where(any_front, np.nanmin(np.where(any_front[:, None], vs, 0.0), axis=1), 0.0)
            vmax = np.where(any_front, np.nanmax(np.where(any_front[:, None], vs, 0.0), axis=1), -1.0)
        nearest = np.clip(origin_point, lo, hi)
        dmin = np.linalg.norm(nearest - origin_point, axis=1)
    else:
        u, v, z = view.project(corners)
        umin, umax, vmin, vmax = u.min(1), u.max(1), v.min(1), v.max(1)
        any_front = np.ones(n, dtype=bool)
        dmin = z.min(axis=1)
    big = 1e7
    umin, umax = np.clip(umin, -big, big), np.clip(umax, -big, big)
    vmin, vmax = np.clip(vmin, -big, big), np.clip(vmax, -big, big)
    u0 = np.clip(np.floor(umin).astype(np.int64), 0, view.width)
    u1 = np.clip(np.floor(umax).astype(np.int64) + 2, 0, view.width)
    v0 = np.clip(np.floor(vmin).astype(np.int64), 0, view.height)
    v1 = np.clip(np.floor(vmax).astype(np.int64) + 2, 0, view.height)
    u1 = np.where(any_front, u1, 0)
    return np.stack([u0, u1, v0, v1], axis=1), dmin


def hit_faces(hit: Hit, boxes: BoxSet, step: float, *, points: np.ndarray | None = None,
              mask: np.ndarray | None = None) -> tuple[np.ndarray, np.ndarray]:
    """Face of each hit: axis in {0, 1, 2} and sign (+1 / -1) of its outward normal, both int8.

    Without ``mask``: (H, W) arrays, axis -1 where nothing was hit. With ``mask`` (H, W) selecting
    hit pixels and ``points`` (N, 3) their hit points: (N,) arrays for those pixels.
    """
    if mask is None:
        mask = np.isfinite(hit.t)
        flat_axis, flat_sign = hit_faces(hit, boxes, step, points=hit.points()[mask], mask=mask)
        axis = np.full(hit.t.shape, -1, dtype=np.int8)
        sign = np.zeros(hit.t.shape, dtype=np.int8)
        axis[mask], sign[mask] = flat_axis, flat_sign
        return axis, sign
    index = hit.index[mask]
    axis = np.full(index.shape, 2, dtype=np.int8)
    sign = np.ones(index.shape, dtype=np.int8)
    on_box = index >= 0
    if on_box.any():
        idx = index[on_box]
        p = points[on_box]
        lo = boxes.lo[idx].astype(np.float64) * step
        hi = boxes.hi[idx].astype(np.float64) * step
        d_lo, d_hi = np.abs(p - lo), np.abs(p - hi)
        a = np.minimum(d_lo, d_hi).argmin(axis=1)
        rows = np.arange(a.size)
        axis[on_box] = a
        sign[on_box] = np.where(d_lo[rows, a] < d_hi[rows, a], -1, 1)
    return axis, sign
