"""Axis-aligned boxes on the world lattice: the one primitive the synthetic world is made of.

Every box's corners are integer multiples of the lattice step (0.2 m by default), so a box is
exactly a set of lattice voxels: the surface the renderer hits is the surface of the first
occupied voxel, and voxelising a box is a slice assignment.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["BoxSet", "BoxBuilder"]


@dataclass(frozen=True, slots=True, kw_only=True)
class BoxSet:
    """N boxes as arrays.

    Attributes:
        lo, hi: (N, 3) int64 lattice indices (x, y, z) of the low corner and the exclusive high corner.
        raw: (N,) uint16 raw SemanticKITTI label id.
        material: (N,) uint8 material id (``textures.Material``).
        colour: (N, 3) float32 linear RGB albedo in [0, 1].
        seed: (N,) uint32 texture salt (one per object, so parts of an object share it).
        params: (N, 4) float32 material parameters (e.g. window spacing of a facade, metres).
    """

    lo: np.ndarray
    hi: np.ndarray
    raw: np.ndarray
    material: np.ndarray
    colour: np.ndarray
    seed: np.ndarray
    params: np.ndarray

    def __len__(self) -> int:
        return int(self.lo.shape[0])

    @staticmethod
    def empty() -> BoxSet:
        return BoxBuilder().build()

    def shifted(self, offset: np.ndarray) -> BoxSet:
        """The same boxes moved by an integer lattice offset, (3,) or (N, 3)."""
        offset = np.asarray(offset, dtype=np.int64)
        return BoxSet(lo=self.lo + offset, hi=self.hi + offset, raw=self.raw, material=self.material,
                      colour=self.colour, seed=self.seed, params=self.params)

    def select(self, mask: np.ndarray) -> BoxSet:
        return BoxSet(lo=self.lo[mask], hi=self.hi[mask], raw=self.raw[mask], material=self.material[mask],
                      colour=self.colour[mask], seed=self.seed[mask], params=self.params[mask])

    @staticmethod
    def concat(sets: list[BoxSet]) -> BoxSet:
        if not sets:
            return BoxSet.empty()
        return BoxSet(**{name: np.concatenate([getattr(s, name) for s in sets]) for name in _FIELDS})

    def split_along(self, axis: int, length: int) -> BoxSet:
        """Cut boxes longer than ``length`` lattice steps along ``axis`` at multiples of ``length``.

        Long boxes (sidewalks, fences) otherwise cover a large screen rectangle and cost ray tests.
        """
        pieces_lo, pieces_hi, index = [], [], []
        for i in range(len(self)):
            lo, hi = self.lo[i, axis], self.hi[i, axis]
            cuts = np.arange((lo // length + 1) * length, hi, length)
            edges = np.concatenate([[lo], cuts, [hi]])
            for a, b in zip(edges[:-1], edges[1:]):
                box_lo, box_hi = self.lo[i].copy(), self.hi[i].copy()
                box_lo[axis], box_hi[axis] = a, b
                pieces_lo.append(box_lo)
                pieces_hi.append(box_hi)
                index.append(i)
        if not index:
            return self
        idx = np.asarray(index)
        return BoxSet(lo=np.asarray(pieces_lo, dtype=np.int64), hi=np.asarray(pieces_hi, dtype=np.int64),
                      raw=self.raw[idx], material=self.material[idx], colour=self.colour[idx],
                      seed=self.seed[idx], params=self.params[idx])


_FIELDS = ("lo", "hi", "raw", "material", "colour", "seed", "params")


@dataclass(slots=True)
class BoxBuilder:
    """Collects boxes given in metres, snapping them to the lattice (``step`` metres)."""

    step: float = 0.2
    _rows: list[tuple] = field(default_factory=list)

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
        """Add one box snapped to the lattice; returns False (adding nothing) when thinner than half a step.

        The low corner is rounded half up and the size is rounded to whole steps (at least one),
        so a 0.2 m pole stays 0.2 m wherever its centre falls.
        """
        a = np.asarray(lo_m, dtype=np.float64) / self.step
        c = np.asarray(hi_m, dtype=np.float64) / self.step
        a, c = np.minimum(a, c), np.maximum(a, c)
        if np.any(c - a < 0.5):
            return False
        lo = np.floor(a + 0.5 + 1e-9).astype(np.int64)
        hi = lo + np.maximum(1, np.floor(c - a + 0.5 + 1e-9).astype(np.int64))
        p = np.zeros(4, dtype=np.float32)
        p[: len(params)] = params
        self._rows.append((lo, hi, raw, material, np.asarray(colour, dtype=np.float32), seed & 0xFFFFFFFF, p))
        return True

    def extend(self, other: BoxSet) -> None:
        for i in range(len(other)):
            self._rows.append((other.lo[i], other.hi[i], int(other.raw[i]), int(other.material[i]),
                               other.colour[i], int(other.seed[i]), other.params[i]))

    def build(self) -> BoxSet:
        if not self._rows:
            return BoxSet(lo=np.zeros((0, 3), np.int64), hi=np.zeros((0, 3), np.int64),
                          raw=np.zeros(0, np.uint16), material=np.zeros(0, np.uint8),
                          colour=np.zeros((0, 3), np.float32), seed=np.zeros(0, np.uint32),
                          params=np.zeros((0, 4), np.float32))
        cols = list(zip(*self._rows))
        return BoxSet(
            lo=np.asarray(cols[0], dtype=np.int64), hi=np.asarray(cols[1], dtype=np.int64),
            raw=np.asarray(cols[2], dtype=np.uint16), material=np.asarray(cols[3], dtype=np.uint8),
            colour=np.asarray(cols[4], dtype=np.float32), seed=np.asarray(cols[5], dtype=np.uint32),
            params=np.asarray(cols[6], dtype=np.float32),
        )
