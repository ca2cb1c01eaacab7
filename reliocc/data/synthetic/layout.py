"""The street's cross-section and its ground: lanes, parking, sidewalks, front strips, markings.

A ``StreetLayout`` holds the distances (metres from the centre line, per side) of each strip and
the optional cross street; ``ground_map`` rasterises them into the ground classes and the road paint,
and ``sidewalk_boxes`` turns the raised sidewalk cells into boxes.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reliocc.classes import RAW_ID
from reliocc.data.synthetic.boxes import BoxBuilder
from reliocc.data.synthetic.objects import srgb
from reliocc.data.synthetic.textures import Material

__all__ = ["Side", "StreetLayout", "draw_layout", "ground_map_arrays", "sidewalk_boxes", "SIDEWALK_HEIGHT_M"]

SIDEWALK_HEIGHT_M = 0.2
GROUND_HALF_WIDTH_M = 64.0


@dataclass(frozen=True, slots=True, kw_only=True)
class Side:
    """One side of the street (``sign`` +1 = left, -1 = right); radii in metres from the centre line."""

    sign: int
    bike_lane: float
    parking: float
    sidewalk: float
    front: float
    front_raw: int

    def r_bike(self, road: float) -> float:
        return road

    def r_parking(self, road: float) -> float:
        return road + self.bike_lane

    def r_sidewalk(self, road: float) -> float:
        return road + self.bike_lane + self.parking

    def r_front(self, road: float) -> float:
        return self.r_sidewalk(road) + self.sidewalk

    def r_build(self, road: float) -> float:
        return self.r_front(road) + self.front


@dataclass(frozen=True, slots=True, kw_only=True)
class StreetLayout:
    lanes: int
    lane_width: float
    median: float
    sides: tuple[Side, Side]
    cross: tuple[float, float] | None  # x range of a cross street
    x_max: float

    @property
    def road(self) -> float:
        """Half-width of the carriageway (median included), metres."""
        return self.median / 2 + self.lanes * self.lane_width

    def side(self, sign: int) -> Side:
        return self.sides[0] if sign == self.sides[0].sign else self.sides[1]

    def in_cross(self, x0: float, x1: float, margin: float = 0.0) -> bool:
        if self.cross is None:
            return False
        return x1 > self.cross[0] - margin and x0 < self.cross[1] + margin


def _snap(v: float, step: float = 0.2) -> float:
    return float(np.round(v / step) * step)


def draw_layout(rng: np.random.Generator, *, x_max: float, cross_range: tuple[float, float]) -> StreetLayout:
    """Draw a cross-section: 1-2 lanes each way, optional median, bike lanes, parking, sidewalks, front strips."""
    lanes = 1 if rng.random() < 0.6 else 2
    lane_width = float(rng.choice([3.0, 3.2, 3.4, 3.6]))
    median = float(rng.choice([1.2, 1.6, 2.0])) if (lanes == 2 and rng.random() < 0.35) else 0.0
    sides = []
    for sign in (-1, 1):
        sides.append(Side(
            sign=sign,
            bike_lane=1.4 if rng.random() < 0.3 else 0.0,
            parking=float(rng.choice([0.0, 2.2, 2.4, 2.6], p=[0.3, 0.25, 0.25, 0.2])),
            sidewalk=float(rng.choice([1.8, 2.2, 2.6, 3.0, 3.6, 4.0])),
            front=float(rng.choice([0.0, 0.0, 1.0, 2.0, 3.0, 4.0, 6.0])),
            front_raw=RAW_ID["terrain"] if rng.random() < 0.6 else RAW_ID["other-ground"],
        ))
    cross = None
    if rng.random() < 0.5:
        x0 = _snap(rng.uniform(*cross_range))
        cross = (x0, x0 + float(rng.choice([6.0, 7.0, 8.0, 10.0])))
    return StreetLayout(lanes=lanes, lane_width=lane_width, median=median, sides=(sides[0], sides[1]),
                        cross=cross, x_max=x_max)


def ground_map_arrays(layout: StreetLayout, step: float, paint_step: float = 0.05
                      ) -> tuple[np.ndarray, tuple[int, int], np.ndarray, tuple[float, float]]:
    """Rasterise the layout: (raw (GX, GY) uint16, origin lattice (x0, y0), paint (PX, PY) bool, paint origin m)."""
    gx = int(round(layout.x_max / step))
    half = int(round(GROUND_HALF_WIDTH_M / step))
    y_centres = (np.arange(-half, half) + 0.5) * step
    x_centres = (np.arange(gx) + 0.5) * step
    absy = np.abs(y_centres)
    raw = np.full((gx, 2 * half), RAW_ID["terrain"], dtype=np.uint16)
    road = layout.road
    row = np.full(2 * half, RAW_ID["terrain"], dtype=np.uint16)
    for side in layout.sides:
        on = np.sign(y_centres) == side.sign
        row[on & (absy < road)] = RAW_ID["road"]
        row[on & (absy >= road) & (absy < side.r_parking(road))] = RAW_ID["road"]
        row[on & (absy >= side.r_parking(road)) & (absy < side.r_sidewalk(road))] = RAW_ID["parking"]
        row[on & (absy >= side.r_sidewalk(road)) & (absy < side.r_front(road))] = RAW_ID["sidewalk"]
        row[on & (absy >= side.r_front(road)) & (absy < side.r_build(road))] = side.front_raw
    if layout.median > 0:
        row[absy < layout.median / 2] = RAW_ID["terrain"]
    raw[:] = row[None, :]
    if layout.cross is not None:
        c0, c1 = layout.cross
        in_cross = (x_centres >= c0) & (x_centres < c1)
        raw[in_cross, :] = RAW_ID["road"]
        for side in layout.sides:
            sw = side.sidewalk
            far = (np.sign(y_centres) == side.sign) & (absy >= side.r_sidewalk(road))
            for a, b in ((c0 - sw, c0), (c1, c1 + sw)):
                xs = (x_centres >= a) & (x_centres < b)
                raw[np.ix_(xs, far)] = RAW_ID["sidewalk"]
    paint, paint_origin = _paint(layout, paint_step)
    return raw, (0, -half), paint, paint_origin


def _paint(layout: StreetLayout, ps: float) -> tuple[np.ndarray, tuple[float, float]]:
    """Road markings: centre, lane and edge lines, bike lane lines, zebra and stop line at a cross street."""
    y_half = 20.0
    px, py = int(round(layout.x_max / ps)), int(round(2 * y_half / ps))
    paint = np.zeros((px, py), dtype=bool)
    x = (np.arange(px) + 0.5) * ps
    y = (np.arange(py) + 0.5) * ps - y_half
    road = layout.road
    dash_centre = (np.mod(x, 9.0) < 3.0)
    lines: list[tuple[float, float, np.ndarray]] = []  # (y centre, half width, mask along x)
    solid = np.ones(px, dtype=bool)
    if layout.median == 0:
        lines.append((0.0, 0.06, dash_centre if layout.lanes == 1 else solid))
    for side in layout.sides:
        s = side.sign
        for k in range(1, layout.lanes):
            lines.append((s * (layout.median / 2 + k * layout.lane_width), 0.06, dash_centre))
        lines.append((s * (road - 0.15), 0.06, solid))
        if side.bike_lane > 0:
            lines.append((s * (road + side.bike_lane - 0.1), 0.05, solid))
    if layout.cross is not None:
        c0, c1 = layout.cross
        outside = (x < c0 - 0.5) | (x > c1 + 0.5)
        lines = [(yc, hw, m & outside) for yc, hw, m in lines]
    for yc, hw, mask in lines:
        cols = np.abs(y - yc) < hw
        paint[np.ix_(mask, cols)] = True
    if layout.cross is not None:
        c0, _ = layout.cross
        zebra_x = (x > c0 - 4.5) & (x < c0 - 1.5)
        zebra_y = (np.abs(y) < road) & (np.mod(y, 1.0) < 0.5)
        paint[np.ix_(zebra_x, zebra_y)] = True
        stop_x = (x > c0 - 5.4) & (x < c0 - 5.0)
        paint[np.ix_(stop_x, (y < 0) & (y > -road))] = True
    return paint, (0.0, -y_half)


def sidewalk_boxes(b: BoxBuilder, raw: np.ndarray, origin: tuple[int, int], step: float, *, colour: np.ndarray,
                   seed: int) -> None:
    """Raised sidewalk boxes (z from -step to ``SIDEWALK_HEIGHT_M``) covering the sidewalk cells, merged into rectangles."""
    mask = raw == RAW_ID["sidewalk"]
    for x0, x1, y0, y1 in _rectangles(mask):
        b.add(((origin[0] + x0) * step, (origin[1] + y0) * step, -step),
              ((origin[0] + x1) * step, (origin[1] + y1) * step, SIDEWALK_HEIGHT_M),
              raw=RAW_ID["sidewalk"], material=Material.PAVING, colour=colour, seed=seed, params=(0.5,))


def _rectangles(mask: np.ndarray) -> list[tuple[int, int, int, int]]:
    """Cover a 2D mask (X, Y) with disjoint rectangles [x0, x1) x [y0, y1): runs along x merged across rows."""
    rects = []
    active: dict[tuple[int, int], int] = {}
    for j in range(mask.shape[1] + 1):
        runs: set[tuple[int, int]] = set()
        if j < mask.shape[1]:
            col = mask[:, j].astype(np.int8)
            edges = np.flatnonzero(np.diff(np.concatenate([[0], col, [0]])))
            runs = {(int(a), int(b)) for a, b in zip(edges[::2], edges[1::2])}
        for run in list(active):
            if run not in runs:
                rects.append((run[0], run[1], active.pop(run), j))
        for run in runs:
            active.setdefault(run, j)
    return sorted(rects)


def ground_colours(rng: np.random.Generator) -> dict[int, np.ndarray]:
    """Per-sequence albedo of each ground class."""
    grey = rng.uniform(0.26, 0.36)
    return {
        RAW_ID["road"]: srgb(np.array([grey, grey, grey * 1.02])),
        RAW_ID["parking"]: srgb(np.array([grey + 0.06, grey + 0.05, grey + 0.04]) * rng.uniform(0.95, 1.1)),
        RAW_ID["terrain"]: srgb(np.array([0.30, 0.40, 0.17]) * rng.uniform(0.85, 1.15)),
        RAW_ID["other-ground"]: srgb(np.array([0.52, 0.50, 0.46]) * rng.uniform(0.9, 1.1)),
        RAW_ID["sidewalk"]: srgb(np.array([0.58, 0.56, 0.53]) * rng.uniform(0.9, 1.1)),
        RAW_ID["building"]: srgb(np.array([0.4, 0.4, 0.4])),
    }
