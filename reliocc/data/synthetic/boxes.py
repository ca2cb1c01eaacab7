"""Oriented boxes: the one primitive the synthetic world is made of.

A box is an axis-aligned interval ``[lo, hi)`` of its own local frame (metres), placed in the world
by a rotation ``rot`` (world-from-local, columns = the local axes) and a position ``pos`` (the local
origin in the world): a world point ``p`` is inside when ``lo <= rot^T (p - pos) < hi``. Objects are
built in their own frame (x forward, y left, z up, origin at the base centre) and placed on the
street with ``BoxSet.placed``; ground tiles follow the road's heading, grade and crossfall.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from reliocc.data.synthetic import transforms as tf

__all__ = ["BoxSet", "BoxBuilder"]

_BITS = np.array([[(k >> 2) & 1, (k >> 1) & 1, k & 1] for k in range(8)], dtype=np.float64)


@dataclass(frozen=True, slots=True, kw_only=True)
class BoxSet:
    """N oriented boxes as arrays.

    Attributes:
        lo, hi: (N, 3) float64 local extents, metres (hi > lo).
        rot: (N, 3, 3) float64 world-from-local rotations.
        pos: (N, 3) float64 world position of each local origin, metres.
        raw: (N,) uint16 raw SemanticKITTI label id.
        material: (N,) uint8 material id (``textures.Material``).
        colour: (N, 3) float32 linear RGB albedo in [0, 1].
        seed: (N,) uint32 texture salt (one per object, so parts of an object share it).
        params: (N, 4) float32 material parameters (window spacing of a facade, texture origin of a tile, ...).
    """

    lo: np.ndarray
    hi: np.ndarray
    rot: np.ndarray
    pos: np.ndarray
    raw: np.ndarray
    material: np.ndarray
    colour: np.ndarray
    seed: np.ndarray
    params: np.ndarray

    def __len__(self) -> int:
        return int(self.lo.shape[0])

    @staticmethod
    def empty() -> BoxSet:
        return _empty()

    def placed(self, R: np.ndarray, t: np.ndarray) -> BoxSet:
        """The boxes moved by the rigid motion ``p -> R p + t`` (R (3, 3), t (3,))."""
        R = np.asarray(R, dtype=np.float64)
        return BoxSet(lo=self.lo, hi=self.hi, rot=tf.matmul(R, self.rot), pos=tf.apply_rotation(R, self.pos) + t,
                      raw=self.raw, material=self.material, colour=self.colour, seed=self.seed, params=self.params)

    def select(self, mask: np.ndarray) -> BoxSet:
        return BoxSet(**{name: getattr(self, name)[mask] for name in _FIELDS})

    def with_raw(self, raw: int) -> BoxSet:
        return BoxSet(**{**{name: getattr(self, name) for name in _FIELDS}, "raw": np.full(len(self), raw, np.uint16)})

    @staticmethod
    def concat(sets: list[BoxSet]) -> BoxSet:
        sets = [s for s in sets if len(s)]
        if not sets:
            return BoxSet.empty()
        if len(sets) == 1:
            return sets[0]
        return BoxSet(**{name: np.concatenate([getattr(s, name) for s in sets]) for name in _FIELDS})

    def corners(self) -> np.ndarray:
        """(N, 8, 3) world corners; corner k has bits (x, y, z) = ((k >> 2) & 1, (k >> 1) & 1, k & 1) of hi."""
        local = self.lo[:, None, :] + _BITS[None] * (self.hi - self.lo)[:, None, :]
        return tf.apply_rotation(self.rot[:, None], local) + self.pos[:, None, :]

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """World axis-aligned bounds (N, 3), (N, 3) of each box."""
        c = self.corners()
        return c.min(axis=1), c.max(axis=1)

    def to_local(self, points: np.ndarray, index: np.ndarray) -> np.ndarray:
        """World points (M, 3) in the frames of boxes ``index`` (M,)."""
        R = np.swapaxes(self.rot[index], -1, -2)
        return tf.apply_rotation(R, points - self.pos[index])


_FIELDS = ("lo", "hi", "rot", "pos", "raw", "material", "colour", "seed", "params")


@dataclass(slots=True)
class BoxBuilder:
    """Collects boxes given in the builder's frame (metres) and whole ``BoxSet``s, in order."""

    _rows: list[tuple] = field(default_factory=list)
    _sets: list[BoxSet] = field(default_factory=list)

    def add(
        self,
        lo_m: tuple[float, float, float],
        hi_m: tuple[float, float, float],
        *,
        raw: int,
        material: int,
        colour: np.ndarray | tuple[float, float, float],
        seed: int,
        params: tuple[float, ...] = (),
    ) -> bool:
        """Add one box (corners in any order); returns False (adding nothing) when thinner than 1 cm."""
        a = np.asarray(lo_m, dtype=np.float64)
        c = np.asarray(hi_m, dtype=np.float64)
        a, c = np.minimum(a, c), np.maximum(a, c)
        if np.any(c - a < 0.01):
            return False
        p = np.zeros(4, dtype=np.float32)
        p[: len(params)] = params
        self._rows.append((a, c, raw, material, np.asarray(colour, dtype=np.float32), seed & 0xFFFFFFFF, p))
        return True

    def extend(self, other: BoxSet) -> None:
        """Append a built set (e.g. an object placed on the street) after the boxes added so far."""
        if len(other):
            self._sets.append(self._rows_set())
            self._rows = []
            self._sets.append(other)

    def _rows_set(self) -> BoxSet:
        if not self._rows:
            return _empty()
        cols = list(zip(*self._rows))
        n = len(self._rows)
        return BoxSet(
            lo=np.asarray(cols[0], dtype=np.float64), hi=np.asarray(cols[1], dtype=np.float64),
            rot=np.broadcast_to(np.eye(3), (n, 3, 3)).copy(), pos=np.zeros((n, 3)),
            raw=np.asarray(cols[2], dtype=np.uint16), material=np.asarray(cols[3], dtype=np.uint8),
            colour=np.asarray(cols[4], dtype=np.float32), seed=np.asarray(cols[5], dtype=np.uint32),
            params=np.asarray(cols[6], dtype=np.float32),
        )

    def __len__(self) -> int:
        return len(self._rows) + sum(len(s) for s in self._sets)

    def build(self) -> BoxSet:
        return BoxSet.concat(self._sets + [self._rows_set()]) if (self._sets or self._rows) else _empty()


def _empty() -> BoxSet:
    return BoxSet(lo=np.zeros((0, 3)), hi=np.zeros((0, 3)), rot=np.zeros((0, 3, 3)), pos=np.zeros((0, 3)),
                  raw=np.zeros(0, np.uint16), material=np.zeros(0, np.uint8), colour=np.zeros((0, 3), np.float32),
                  seed=np.zeros(0, np.uint32), params=np.zeros((0, 4), np.float32))
