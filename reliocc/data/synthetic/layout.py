"""A street's cross-section and its lots: lanes, parking, kerbs, verges, sidewalks, and what lies behind.

Everything is in the street's curvilinear coordinates (s along the centreline, d to its left). The
cross-section is drawn per street and per side (the two sides differ): the carriageway (1 to 3
lanes, one- or two-way, a crown with a crossfall falling to both edges, optional bike lanes and a
median), a parking strip on the road's plane, a kerb of its own height, an optional planted verge,
a sidewalk rising gently away from the road; behind it a row of lots of varied use (a building
with a front yard, a garden, a parking lot, a raised plaza reached by a ramp, open terrain), and
a backland of terrain that rises or falls away from the street. ``Street.height`` gives the
designed surface height of any (s, d); the ground tiles (``ground``) and every object standing on
the ground follow it.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from reliocc.classes import RAW_ID
from reliocc.data.synthetic.roads import PlanCurve, Profile

__all__ = ["Side", "Lot", "CrossSection", "Street", "draw_cross_section", "draw_lots", "LOT_KINDS", "BACKLAND_M"]

BACKLAND_M = 44.0
"""Lateral reach of the ground beyond the centreline, metres (the label grid reaches 25.6 m from the ego)."""
LOT_KINDS = ("building", "garden", "parking_lot", "plaza", "open")


@dataclass(frozen=True, slots=True, kw_only=True)
class Side:
    """One side of the street (``sign`` +1 = left, -1 = right); distances are |d| metres from the centreline.

    Attributes:
        road: edge of the carriageway (bike lane included); ``bike``: width of the bike lane inside it (0 = none).
        parking: width of the parking strip beyond the road edge, on the road's plane (0 = none).
        kerb_h: kerb height above the road edge, metres; ``verge``: planted strip behind the kerb (0 = none).
        sidewalk: sidewalk width; ``sidewalk_slope``: its rise per metre away from the road.
        backland_slope: rise per metre of the terrain behind the lots (negative: it falls away).
        lot_depth: depth of the lot row behind the sidewalk.
    """

    sign: int
    road: float
    bike: float
    parking: float
    kerb_h: float
    verge: float
    sidewalk: float
    sidewalk_slope: float
    backland_slope: float
    lot_depth: float

    @property
    def kerb(self) -> float:
        return self.road + self.parking

    @property
    def walk0(self) -> float:
        return self.kerb + self.verge

    @property
    def front(self) -> float:
        return self.walk0 + self.sidewalk

    @property
    def back(self) -> float:
        return self.front + self.lot_depth


@dataclass(frozen=True, slots=True, kw_only=True)
class Lot:
    """A stretch [s0, s1) of one side behind the sidewalk with one use (``kind`` in ``LOT_KINDS``).

    Attributes:
        raise_m: height of the lot's surface above the sidewalk's outer edge (a plaza: 0.3-1.2 m).
        raw: ground class of its surface; ``yard``: depth of a building's front yard; ``seed``: its draws.
    """

    side: int
    s0: float
    s1: float
    kind: str
    raise_m: float
    raw: int
    yard: float
    seed: int


@dataclass(frozen=True, slots=True, kw_only=True)
class CrossSection:
    """Lanes and both sides. ``lanes``: (d of the lane centre, direction +1 along s / -1 against) per lane."""

    lanes: tuple[tuple[float, int], ...]
    lane_width: float
    crown: float
    crossfall: float
    median: float
    sides: tuple[Side, Side]

    def side(self, sign: int) -> Side:
        return self.sides[0] if sign == self.sides[0].sign else self.sides[1]

    @property
    def one_way(self) -> bool:
        return len({direction for _, direction in self.lanes}) == 1


@dataclass(frozen=True, slots=True, kw_only=True)
class Street:
    """One street: centreline, profile, cross-section, the s range it is built over, its lots.

    ``cuts`` hold, per side, s ranges where another street crosses this one's sidewalk / lots
    (nothing of this street is built there beyond the road); ``starts`` the first s of each strip
    (a side street begins where it leaves the main street). ``mouth`` = (s, lateral slope, length):
    a side street's carriageway starts as the plane of the main street it leaves (that lateral
    slope instead of its crown) and blends into its own crossfall over ``length`` metres.
    """

    index: int
    plan: PlanCurve
    profile: Profile
    section: CrossSection
    s_min: float
    s_max: float
    lots: tuple[Lot, ...] = ()
    cuts: dict = field(default_factory=dict)
    starts: dict = field(default_factory=dict)
    mouth: tuple[float, float, float] | None = None
    filler: tuple[float, float, float, float] | None = None
    """(s0, s1, d0, d1) under a junction: the road plane continued 3 cm low (``ground``)."""

    def road_height(self, s, d) -> np.ndarray:
        """Carriageway (and parking strip) surface: the profile minus the crossfall away from the crown."""
        d = np.asarray(d, dtype=np.float64)
        off = d - self.section.crown
        crown = -self.section.crossfall * np.abs(off)
        if self.mouth is None:
            return self.profile.z(s) + crown
        s0, slope, length = self.mouth
        w = np.clip((np.asarray(s, dtype=np.float64) - s0) / length, 0.0, 1.0)
        return self.profile.z(s) + (1.0 - w) * slope * off + w * crown

    def edge_height(self, s, sign: int) -> np.ndarray:
        """Height of the road surface at the kerb line of side ``sign``."""
        return self.road_height(s, sign * self.section.side(sign).kerb)

    def walk_height(self, s, d) -> np.ndarray:
        """Verge and sidewalk surface: kerb height above the road edge, rising away from the road."""
        d = np.asarray(d, dtype=np.float64)
        sign = np.where(d >= 0, 1, -1)
        out = np.zeros(np.broadcast(np.asarray(s), d).shape)
        for side in self.section.sides:
            m = sign == side.sign
            if np.any(m):
                base = self.edge_height(s, side.sign) + side.kerb_h
                out = np.where(m, base + side.sidewalk_slope * np.maximum(np.abs(d) - side.kerb, 0.0), out)
        return out

    def front_height(self, s, sign: int) -> np.ndarray:
        """Height of the sidewalk's outer edge (where the lots begin)."""
        side = self.section.side(sign)
        return self.edge_height(s, sign) + side.kerb_h + side.sidewalk_slope * (side.front - side.kerb)

    def height(self, s, d, lot: Lot | None = None) -> np.ndarray:
        """Designed ground height at (s, d): road, walk, a lot (``lot``, else no raise) or the backland."""
        d = np.asarray(d, dtype=np.float64)
        s = np.asarray(s, dtype=np.float64)
        out = self.road_height(s, d)
        a = np.abs(d)
        for side in self.section.sides:
            on = (np.sign(d) == side.sign) | ((d == 0) & (side.sign > 0))
            walk = on & (a >= side.kerb) & (a < side.front)
            out = np.where(walk, self.walk_height(s, d), out)
            front = self.front_height(s, side.sign)
            raise_m = lot.raise_m if (lot is not None and lot.side == side.sign) else 0.0
            lots = on & (a >= side.front) & (a < side.back)
            out = np.where(lots, front + raise_m, out)
            back = on & (a >= side.back)
            out = np.where(back, front + side.backland_slope * (a - side.back), out)
        return out

    def lot_at(self, s: float, sign: int) -> Lot | None:
        for lot in self.lots:
            if lot.side == sign and lot.s0 <= s < lot.s1:
                return lot
        return None

    def cut(self, sign: int, s0: float, s1: float, what: str = "walk") -> bool:
        """Whether [s0, s1) of side ``sign`` overlaps a crossing (``what``: 'walk' or 'lots')."""
        return any(a < s1 and s0 < b for a, b in self.cuts.get((sign, what), ()))


def _choice(rng: np.random.Generator, values, p=None) -> float:
    return float(values[int(rng.choice(len(values), p=p))])


def draw_cross_section(rng: np.random.Generator, *, lanes_total: int | None = None, two_way: bool | None = None
                       ) -> CrossSection:
    """Lanes (1-3, one- or two-way), lane width 2.8-3.6 m, crossfall 1-3 %, and two independent sides."""
    total = lanes_total if lanes_total is not None else int(rng.choice([1, 2, 2, 2, 3, 3]))
    two = two_way if two_way is not None else (total >= 2 and rng.random() < 0.85)
    width = _choice(rng, [2.8, 3.0, 3.2, 3.4, 3.6])
    median = _choice(rng, [0.0, 1.2, 2.0, 3.0]) if (two and total == 3 or (two and total >= 2 and rng.random() < 0.15)) \
        else 0.0
    if two:
        forward = 1 if total == 1 else (total + 1) // 2 if rng.random() < 0.5 else total // 2
        forward = max(1, min(total - 1, forward)) if total > 1 else 1
        backward = total - forward
        lanes = [(-(median / 2 + (k + 0.5) * width), 1) for k in range(forward)]
        lanes += [(median / 2 + (k + 0.5) * width, -1) for k in range(backward)]
        right_edge, left_edge = median / 2 + forward * width, median / 2 + backward * width
        crown = 0.0
    else:
        half = total * width / 2
        lanes = [(-half + (k + 0.5) * width, 1) for k in range(total)]
        right_edge = left_edge = half
        crown = 0.0
    crossfall = float(rng.uniform(0.01, 0.03))
    sides = []
    for sign, edge in ((-1, right_edge), (1, left_edge)):
        bike = 1.4 if rng.random() < 0.2 else 0.0
        verge = _choice(rng, [0.0, 0.0, 1.2, 1.8, 2.6, 3.4])
        sides.append(Side(
            sign=sign, road=edge + bike + 0.2, bike=bike,
            parking=_choice(rng, [0.0, 2.0, 2.2, 2.4, 2.6], p=[0.35, 0.15, 0.2, 0.15, 0.15]),
            kerb_h=_choice(rng, [0.08, 0.10, 0.12, 0.14, 0.16, 0.18, 0.20, 0.22]),
            verge=verge,
            sidewalk=_choice(rng, [1.4, 1.8, 2.2, 2.6, 3.0, 3.6, 4.4, 5.2]),
            sidewalk_slope=float(rng.uniform(0.005, 0.025)),
            backland_slope=float(rng.uniform(-0.12, 0.15)),
            lot_depth=float(rng.uniform(16.0, 26.0)),
        ))
    lanes.sort()
    return CrossSection(lanes=tuple(lanes), lane_width=width, crown=crown, crossfall=crossfall, median=median,
                        sides=(sides[0], sides[1]))


_LOT_P = {"building": 0.5, "garden": 0.26, "parking_lot": 0.05, "plaza": 0.08, "open": 0.11}


def draw_lots(rng: np.random.Generator, side: Side, s_min: float, s_max: float, *, building_p: float | None = None
              ) -> list[Lot]:
    """Lots of 8-30 m along one side from s_min to s_max; their kinds, raises and surfaces."""
    kinds = list(_LOT_P)
    p = np.array([_LOT_P[k] for k in kinds])
    if building_p is not None:
        p[0] = building_p
    p = p / p.sum()
    lots = []
    s = s_min
    while s < s_max:
        kind = kinds[int(rng.choice(len(kinds), p=p))]
        length = float(rng.uniform(8.0, 30.0)) if kind != "plaza" else float(rng.uniform(12.0, 30.0))
        s1 = min(s + length, s_max)
        if kind == "plaza":
            raise_m, raw = float(rng.uniform(0.3, 1.2)), RAW_ID["sidewalk"] if rng.random() < 0.6 else RAW_ID["other-ground"]
        elif kind == "garden":
            raise_m, raw = float(rng.uniform(-0.1, 0.4)), RAW_ID["terrain"]
        elif kind == "parking_lot":
            raise_m, raw = 0.0, RAW_ID["parking"]
        elif kind == "open":
            raise_m, raw = float(rng.uniform(-0.2, 0.6)), RAW_ID["terrain"]
        else:
            raise_m = float(rng.uniform(0.0, 0.15))
            raw = RAW_ID["terrain"] if rng.random() < 0.55 else RAW_ID["other-ground"]
        yard = _choice(rng, [0.0, 0.0, 0.0, 1.0, 2.0, 3.0, 5.0]) if kind == "building" else 0.0
        lots.append(Lot(side=side.sign, s0=s, s1=s1, kind=kind, raise_m=raise_m, raw=raw, yard=yard,
                        seed=int(rng.integers(2**32))))
        s = s1
    return lots
