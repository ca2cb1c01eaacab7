"""The ground of a street as oriented tiles, and its road markings.

Every strip of the cross-section (carriageway, parking, kerb, verge, sidewalk, each lot, the
backland) is cut along s into pieces short enough that a plane follows the street: a heading
change of at most ``MAX_TURN_RAD`` and a chord of the vertical profile within ``MAX_SAG_M``. Each
piece becomes one box whose top face is that plane: its local x runs along the street with the
piece's grade, y across with the strip's lateral slope (crossfall, sidewalk slope), z up. Surface
tiles are ``GROUND_LAYER_M`` thick (the labelled ground layer, as SemanticKITTI's one voxel of
road); raised strips (kerbs, sidewalks, plazas) reach down to below the road, so their side faces
are the kerbs and retaining walls. Tiles overlap their neighbours a little so no ray slips
through a seam on a curve.

A tile's ``params`` hold its texture origin: (s, d) of the local origin, the street index, and
``-1 - visible`` (<= ``render.TILE_FLAG``: a ground tile; objects' params are never negative), so
textures and road markings are continuous across tiles.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from reliocc.classes import RAW_ID
from reliocc.data.synthetic import transforms as tf
from reliocc.data.synthetic.boxes import BoxSet
from reliocc.data.synthetic.layout import BACKLAND_M, Lot, Street
from reliocc.data.synthetic.textures import Material

__all__ = ["GROUND_LAYER_M", "MAX_TURN_RAD", "MAX_SAG_M", "Markings", "street_tiles", "tiles", "split_s", "GROUND_RAW",
           "markings"]

GROUND_LAYER_M = 0.2
MAX_TURN_RAD = 0.05
MAX_SAG_M = 0.012
GROUND_RAW = frozenset(RAW_ID[n] for n in ("road", "parking", "sidewalk", "other-ground", "terrain"))
_MATERIAL = {RAW_ID["road"]: Material.ASPHALT, RAW_ID["parking"]: Material.ASPHALT, RAW_ID["terrain"]: Material.GRASS,
             RAW_ID["other-ground"]: Material.CONCRETE, RAW_ID["sidewalk"]: Material.PAVING}


def split_s(street: Street, s0: float, s1: float, d: float, max_len: float) -> np.ndarray:
    """Breakpoints of [s0, s1] for tiles at lateral offset ``d``: plan pieces, grade knots, turn and sag limits."""
    cuts = [s0, s1]
    plan, prof = street.plan, street.profile
    for b in np.concatenate([np.cumsum((0.0,) + tuple(plan.lengths)), np.asarray(prof.knots, dtype=np.float64)]):
        if s0 < b < s1:
            cuts.append(float(b))
    cuts = sorted(set(cuts))
    out = [cuts[0]]
    for a, b in zip(cuts[:-1], cuts[1:]):
        mid = 0.5 * (a + b)
        k = abs(float(plan.curvature(mid)))
        limit = max_len
        if k > 0:
            limit = min(limit, MAX_TURN_RAD / k / max(0.2, 1 - k * abs(d)))
        g0, g1 = float(prof.grade(a)), float(prof.grade(b))
        if b > a and g1 != g0:
            rate = abs(g1 - g0) / (b - a)
            limit = min(limit, float(np.sqrt(8 * MAX_SAG_M / rate)))
        n = max(1, int(np.ceil((b - a) / limit - 1e-9)))
        out.extend(a + (b - a) * np.arange(1, n + 1) / n)
    return np.asarray(out, dtype=np.float64)


def tiles(street: Street, s0: np.ndarray, s1: np.ndarray, d0: float, d1: float, height: Callable, *, raw: int,
          thickness: float, material: int | None = None, colour: np.ndarray, seed: int, overlap: float = 0.06,
          visible: float = 0.0) -> BoxSet:
    """Tiles over [s0_i, s1_i] x [d0, d1]; each top is the plane through ``height(s, d)`` at the tile's edges.

    ``visible``: how far the tile stands above the ground next to it (a kerb's height; 0 for a surface):
    only its top ``visible`` metres are labelled (``labels``), the rest is under the ground.
    """
    s0 = np.asarray(s0, dtype=np.float64)
    s1 = np.asarray(s1, dtype=np.float64)
    n = s0.size
    sm, dm = 0.5 * (s0 + s1), 0.5 * (d0 + d1)
    _, tangent, _ = street.plan.frame(sm)
    tx, ty = tangent[:, 0], tangent[:, 1]
    xm, ym = street.plan.point(sm, np.full(n, dm))
    k = street.plan.curvature(sm)
    za, zb = height(s0, np.full(n, dm)), height(s1, np.full(n, dm))
    zl, zr = height(sm, np.full(n, d0)), height(sm, np.full(n, d1))
    arc = (s1 - s0) * (1 - k * dm)
    g = (zb - za) / arc
    c = (zr - zl) / (d1 - d0)
    rot = tf.frame_from_axes(np.stack([tx, ty, g], axis=-1), np.stack([-ty, tx, c], axis=-1))
    half_len = 0.5 * (s1 - s0) * np.maximum(1 - k * d0, 1 - k * d1) * np.sqrt(1 + g * g)
    half_w = 0.5 * (d1 - d0) * np.sqrt(1 + c * c) + 0.002
    wedge = 0.25 * (d1 - d0) * np.abs(k) * (s1 - s0)
    lo = np.stack([-half_len - overlap - wedge, -half_w, np.full(n, -thickness)], axis=-1)
    hi = np.stack([half_len + overlap + wedge, half_w, np.zeros(n)], axis=-1)
    pos = np.stack([xm, ym, 0.5 * (za + zb)], axis=-1)
    mat = _MATERIAL.get(raw, Material.CONCRETE) if material is None else material
    params = np.stack([sm, np.full(n, dm), np.full(n, float(street.index)), np.full(n, -1.0 - visible)],
                      axis=-1).astype(np.float32)
    return BoxSet(lo=lo, hi=hi, rot=rot, pos=pos, raw=np.full(n, raw, np.uint16), material=np.full(n, mat, np.uint8),
                  colour=np.broadcast_to(np.asarray(colour, np.float32), (n, 3)).copy(),
                  seed=np.full(n, seed & 0xFFFFFFFF, np.uint32), params=params)


def _ranges(s_min: float, s_max: float, cuts) -> list[tuple[float, float]]:
    """[s_min, s_max] minus the cut intervals."""
    out = [(s_min, s_max)]
    for a, b in sorted(cuts):
        nxt = []
        for lo, hi in out:
            if b <= lo or a >= hi:
                nxt.append((lo, hi))
                continue
            if a > lo:
                nxt.append((lo, a))
            if b < hi:
                nxt.append((b, hi))
        out = nxt
    return [(a, b) for a, b in out if b - a > 0.3]


def street_tiles(street: Street, colours: dict[int, np.ndarray], seed: int) -> BoxSet:
    """Every ground tile of ``street``: road, parking, kerbs, verges, sidewalks, lots, backland."""
    sec = street.section
    out: list[BoxSet] = []

    def strip(s_a: float, s_b: float, d0: float, d1: float, height: Callable, raw: int, thickness: float, max_len: float,
              material: int | None = None, colour: np.ndarray | None = None, visible: float = 0.0) -> None:
        if d1 - d0 < 0.05 or s_b - s_a < 0.3:
            return
        edges = split_s(street, s_a, s_b, d1 if abs(d1) > abs(d0) else d0, max_len)
        out.append(tiles(street, edges[:-1], edges[1:], d0, d1, height, raw=raw, thickness=thickness,
                         material=material, colour=colours[raw] if colour is None else colour, seed=seed,
                         visible=visible))

    road = street.road_height
    s_lo, s_hi = street.s_min, street.s_max
    for side in sec.sides:
        sg = side.sign
        start = lambda what: max(s_lo, street.starts.get((sg, what), s_lo))  # noqa: E731
        # carriageway from the crown (or the median's edge) to the road edge, then the parking strip
        inner = sec.median / 2
        a, b = sorted((sg * inner, sg * side.road))
        strip(start("road"), s_hi, a, b, road, RAW_ID["road"], GROUND_LAYER_M, 14.0)
        for s_a, s_b in _ranges(start("road"), s_hi, street.cuts.get((sg, "walk"), ())):
            if side.parking > 0:
                a, b = sorted((sg * side.road, sg * side.kerb))
                strip(s_a, s_b, a, b, road, RAW_ID["parking"], GROUND_LAYER_M, 14.0)
        walk = street.walk_height
        depth = side.kerb_h + 0.2 + GROUND_LAYER_M
        for s_a, s_b in _ranges(start("walk"), s_hi, street.cuts.get((sg, "walk"), ())):
            if side.verge > 0:
                a, b = sorted((sg * side.kerb, sg * (side.kerb + 0.16)))
                strip(s_a, s_b, a, b, walk, RAW_ID["sidewalk"], depth, 12.0, material=Material.KERB, visible=side.kerb_h)
                a, b = sorted((sg * (side.kerb + 0.16), sg * side.walk0))
                strip(s_a, s_b, a, b, walk, RAW_ID["terrain"], depth, 12.0, visible=side.kerb_h)
                a, b = sorted((sg * side.walk0, sg * side.front))
            else:
                a, b = sorted((sg * side.kerb, sg * side.front))
            strip(s_a, s_b, a, b, walk, RAW_ID["sidewalk"], depth, 12.0, visible=side.kerb_h)
        lot_ranges = _ranges(start("lots"), s_hi, street.cuts.get((sg, "lots"), ()))
        for lot in street.lots:
            if lot.side != sg:
                continue
            for s_a, s_b in lot_ranges:
                a0, b0 = max(lot.s0, s_a), min(lot.s1, s_b)
                if b0 - a0 >= 0.3:
                    _lot_tile(street, lot, a0, b0, strip)
        reach = min(BACKLAND_M, _inner_limit(street, sg))
        for s_a, s_b in _ranges(start("back"), s_hi, street.cuts.get((sg, "back"), ())):
            a, b = sorted((sg * side.back, sg * reach))
            if b - a > 1.0:
                strip(s_a, s_b, a, b, street.height, RAW_ID["terrain"], GROUND_LAYER_M + 0.6, 24.0)
    if street.filler is not None:
        f0, f1, g0, g1 = street.filler
        a, b = sorted((g0, g1))
        strip(f0, f1, a, b, lambda s, d: street.road_height(s, d) - 0.03, RAW_ID["road"], GROUND_LAYER_M + 0.1, 14.0)
    if sec.median > 0:
        def median_top(s, d):
            return street.profile.z(s) + 0.15 + 0.0 * np.asarray(d)
        strip(s_lo, s_hi, -sec.median / 2, sec.median / 2, median_top, RAW_ID["terrain"], 0.55, 12.0, visible=0.15)
    return BoxSet.concat(out)


def _inner_limit(street: Street, sign: int) -> float:
    """How far the backland may reach on the inside of the street's tightest curve towards ``sign``."""
    ks = np.asarray(street.plan.curvatures, dtype=np.float64)
    inside = ks[np.sign(ks) == sign]
    if inside.size == 0:
        return BACKLAND_M
    return max(12.0, 0.75 / float(np.abs(inside).max()))


def _lot_tile(street: Street, lot: Lot, s_a: float, s_b: float, strip) -> None:
    """The surface of one lot (raised plazas as a slab with a retaining wall)."""
    side = street.section.side(lot.side)
    a, b = sorted((lot.side * side.front, lot.side * side.back))

    def top(s, d, _lot=lot):
        return street.front_height(s, _lot.side) + _lot.raise_m + 0.0 * np.asarray(d)

    thickness = GROUND_LAYER_M + max(0.0, lot.raise_m) + 0.25
    strip(s_a, s_b, a, b, top, lot.raw, thickness, 16.0, visible=max(0.0, lot.raise_m))


@dataclass(frozen=True, slots=True, kw_only=True)
class Markings:
    """Road paint of one street: lines along s at lateral offsets, and blocks (stop lines, zebra stripes).

    Attributes:
        lines: (L, 3) float64 rows (d centre, half width, dash period: 0 = solid; dashes are 3 m of each 9 m period).
        gaps: (G, 3) rows (s0, s1, side): no line on that side (sign of d) is painted there (a joining street).
        blocks: (B, 4) rows (s0, s1, d0, d1) painted solid.
    """

    lines: np.ndarray
    gaps: np.ndarray
    blocks: np.ndarray

    def painted(self, s: np.ndarray, d: np.ndarray) -> np.ndarray:
        s = np.asarray(s, dtype=np.float64)
        d = np.asarray(d, dtype=np.float64)
        out = np.zeros(s.shape, dtype=bool)
        for dc, hw, period in self.lines:
            on = np.abs(d - dc) < hw
            if period > 0:
                on &= (s - period * np.floor(s / period)) < period / 3
            out |= on
        for a, b, sign in self.gaps:
            out &= ~((s >= a) & (s < b) & (np.sign(d) == sign))
        for s0, s1, d0, d1 in self.blocks:
            out |= (s >= s0) & (s < s1) & (d >= d0) & (d < d1)
        return out


def markings(street: Street, gaps: list[tuple[float, float, int]], blocks: list[tuple[float, float, float, float]]
             ) -> Markings:
    """Centre, lane, edge and bike lines of the cross-section, with ``gaps`` and extra ``blocks``."""
    sec = street.section
    lines: list[tuple[float, float, float]] = []
    for a, b in zip(sec.lanes[:-1], sec.lanes[1:]):
        if abs(a[0] - b[0]) > sec.lane_width * 1.5:
            continue  # a median between them
        mid = 0.5 * (a[0] + b[0])
        opposite = a[1] != b[1]
        lines.append((mid, 0.06, 0.0 if (opposite and len(sec.lanes) > 2) else 9.0))
    if sec.median > 0:
        for sg in (-1, 1):
            lines.append((sg * (sec.median / 2 + 0.2), 0.06, 0.0))
    for side in sec.sides:
        lines.append((side.sign * (side.road - side.bike - 0.1), 0.06, 0.0))  # edge line; a bike lane lies beyond it
    return Markings(lines=np.asarray(lines, dtype=np.float64).reshape(-1, 3),
                    gaps=np.asarray(gaps, dtype=np.float64).reshape(-1, 3),
                    blocks=np.asarray(blocks, dtype=np.float64).reshape(-1, 4))

