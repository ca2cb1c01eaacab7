"""Road centrelines: a plan curve of straight and circular pieces, and a vertical profile along it.

A street's geometry is given in its own curvilinear coordinates: ``s`` metres along the centreline
and ``d`` metres to its left. ``PlanCurve`` maps (s, d) to the world's (x, y) and back; beyond its
ends it continues along the end tangents. ``Profile`` is the height of the centreline: a grade
(rise per metre) that is piecewise linear in s (constant grades joined by vertical curves, i.e.
crests and dips), integrated exactly. All angles go through ``exactmath``.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from reliocc.data.synthetic import exactmath as em

__all__ = ["PlanCurve", "Profile", "wrap_angle"]


def wrap_angle(a) -> np.ndarray:
    """Angles folded into [-pi, pi)."""
    a = np.asarray(a, dtype=np.float64)
    return a - 2 * em.PI * np.floor((a + em.PI) / (2 * em.PI))


@dataclass(frozen=True, slots=True)
class PlanCurve:
    """Straight (curvature 0) and circular pieces joined with a continuous tangent, by arclength.

    Attributes:
        start: (x, y) of s = 0, metres; ``heading``: direction of travel at s = 0, radians from +x.
        lengths: metres of each piece; ``curvatures``: 1/m of each, positive turning left.
    """

    start: tuple[float, float]
    heading: float
    lengths: tuple[float, ...]
    curvatures: tuple[float, ...]
    _s0: np.ndarray = field(init=False, repr=False)
    _xy0: np.ndarray = field(init=False, repr=False)
    _h0: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        s0, xy0, h0 = [0.0], [self.start], [self.heading]
        for length, k in zip(self.lengths, self.curvatures):
            x, y, h = self._advance(xy0[-1], h0[-1], length, k)
            s0.append(s0[-1] + length)
            xy0.append((x, y))
            h0.append(h)
        object.__setattr__(self, "_s0", np.array(s0))
        object.__setattr__(self, "_xy0", np.array(xy0, dtype=np.float64))
        object.__setattr__(self, "_h0", np.array(h0))

    @staticmethod
    def _advance(xy, h, u, k):
        u = np.asarray(u, dtype=np.float64)
        sh, ch = em.sincos(h)
        if k == 0:
            return xy[0] + u * ch, xy[1] + u * sh, h + 0.0 * u
        s1, c1 = em.sincos(h + k * u)
        return xy[0] + (s1 - sh) / k, xy[1] - (c1 - ch) / k, h + k * u

    @property
    def length(self) -> float:
        return float(self._s0[-1])

    def at(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, y, heading) of the centreline at arclengths ``s`` (any shape)."""
        s = np.asarray(s, dtype=np.float64)
        n = len(self.lengths)
        piece = np.clip(np.searchsorted(self._s0, s, side="right") - 1, 0, n - 1)
        x, y, h = np.empty(s.shape), np.empty(s.shape), np.empty(s.shape)
        for p in range(n):
            m = piece == p
            if not m.any():
                continue
            u = s[m] - self._s0[p]
            k = self.curvatures[p]
            inside = (u >= 0) & (u <= self.lengths[p])
            xs, ys, hs = self._advance(self._xy0[p], self._h0[p], np.clip(u, 0, self.lengths[p]), k)
            # beyond the ends: straight along the end tangent
            over = u - np.clip(u, 0, self.lengths[p])
            if not inside.all():
                sh, ch = em.sincos(hs)
                xs, ys = xs + over * ch, ys + over * sh
            x[m], y[m], h[m] = xs, ys, hs
        return x, y, h

    def point(self, s, d) -> tuple[np.ndarray, np.ndarray]:
        """World (x, y) of curvilinear (s, d): d metres left of the centreline at s."""
        x, y, h = self.at(s)
        sh, ch = em.sincos(h)
        d = np.asarray(d, dtype=np.float64)
        return x - d * sh, y + d * ch

    def frame(self, s) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """(x, y) and unit tangent (tx, ty) at s: (x, y, tx, ty) stacked as (..., 2) arrays."""
        x, y, h = self.at(s)
        sh, ch = em.sincos(h)
        return np.stack([x, y], axis=-1), np.stack([ch, sh], axis=-1), h

    def curvature(self, s) -> np.ndarray:
        s = np.asarray(s, dtype=np.float64)
        piece = np.clip(np.searchsorted(self._s0, s, side="right") - 1, 0, len(self.lengths) - 1)
        k = np.asarray(self.curvatures, dtype=np.float64)[piece]
        return np.where((s < 0) | (s > self.length), 0.0, k)

    def locate(self, x, y) -> tuple[np.ndarray, np.ndarray]:
        """Curvilinear (s, d) of world points: the nearest foot point on a piece or on the straight
        continuations beyond the ends (where ``at`` continues), so s may fall outside [0, length]."""
        x, y = np.broadcast_arrays(np.asarray(x, dtype=np.float64), np.asarray(y, dtype=np.float64))
        best_s = np.zeros(x.shape)
        best_d = np.full(x.shape, np.inf)
        best_gap = np.full(x.shape, np.inf)
        n = len(self.lengths)
        end_x, end_y, end_h = self._advance(self._xy0[n - 1], self._h0[n - 1], self.lengths[n - 1], self.curvatures[n - 1])
        # (start point, heading, curvature, length, s at its start, allowed u range)
        pieces = [((self._xy0[p][0], self._xy0[p][1]), self._h0[p], self.curvatures[p], self.lengths[p], self._s0[p],
                   (0.0, self.lengths[p])) for p in range(n)]
        pieces.append(((self._xy0[0][0], self._xy0[0][1]), self._h0[0], 0.0, 0.0, 0.0, (-np.inf, 0.0)))
        pieces.append(((float(end_x), float(end_y)), float(end_h), 0.0, 0.0, self.length, (0.0, np.inf)))
        for (x0, y0), h0, k, length, s_start, (lo, hi) in pieces:
            sh, ch = (float(v) for v in em.sincos(h0))
            if k == 0:
                u = (x - x0) * ch + (y - y0) * sh
                d = -(x - x0) * sh + (y - y0) * ch
            else:
                cx, cy = x0 - sh / k, y0 + ch / k
                qx, qy = x - cx, y - cy
                r = np.sqrt(qx * qx + qy * qy)
                phi = em.atan2(qy, qx)
                h = phi + (em.PI / 2 if k > 0 else -em.PI / 2)
                u = wrap_angle(h - h0) / k
                d = (1 / k - r) if k > 0 else (r - 1 / abs(k))
            gap = np.maximum(lo - u, 0) + np.maximum(u - hi, 0)
            better = (gap < best_gap) | ((gap == best_gap) & (np.abs(d) < np.abs(best_d)))
            best_s = np.where(better, s_start + u, best_s)
            best_d = np.where(better, d, best_d)
            best_gap = np.where(better, gap, best_gap)
        return best_s, best_d


@dataclass(frozen=True, slots=True)
class Profile:
    """Height of a centreline: z(s) = z0 + integral of a grade that is linear between knots (constant outside).

    Attributes:
        z0: height at s = 0, metres; ``knots``: increasing s of the grade knots; ``grades``: rise per metre at each.
    """

    z0: float
    knots: tuple[float, ...]
    grades: tuple[float, ...]
    _zk: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        s = np.asarray(self.knots, dtype=np.float64)
        g = np.asarray(self.grades, dtype=np.float64)
        z = [self.z0 + s[0] * g[0]] if len(s) else [self.z0]  # linear with the first grade before the first knot
        for i in range(len(s) - 1):
            z.append(z[-1] + (s[i + 1] - s[i]) * (g[i] + g[i + 1]) * 0.5)
        object.__setattr__(self, "_zk", np.asarray(z))

    @staticmethod
    def flat(z0: float = 0.0) -> Profile:
        return Profile(z0=z0, knots=(0.0,), grades=(0.0,))

    def grade(self, s) -> np.ndarray:
        s = np.asarray(s, dtype=np.float64)
        return np.interp(s, self.knots, self.grades)

    def z(self, s) -> np.ndarray:
        s = np.asarray(s, dtype=np.float64)
        k = np.asarray(self.knots, dtype=np.float64)
        g = np.asarray(self.grades, dtype=np.float64)
        i = np.clip(np.searchsorted(k, s, side="right") - 1, 0, len(k) - 1)
        ds = s - k[i]
        nxt = np.minimum(i + 1, len(k) - 1)
        span = k[nxt] - k[i]
        inside = (i < len(k) - 1) & (ds >= 0)
        slope = np.where(inside & (span > 0), (g[nxt] - g[i]) / np.where(span > 0, span, 1.0), 0.0)
        before = s < k[0]
        z = self._zk[i] + ds * g[i] + 0.5 * slope * ds * ds
        return np.where(before, self._zk[0] + (s - k[0]) * g[0], z)
