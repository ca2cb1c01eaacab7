"""Build one sequence's street from its generator: layout, buildings, furniture, parked vehicles.

Moving vehicles and people come from ``traffic``, the light from ``world.draw_lighting``.

Placement rules keep objects of different classes from overlapping: trees, poles and signs stand in
the kerb-side strip of the sidewalk (or in front gardens and gaps), people walk in the middle of
the sidewalk, bicycles park at its back, vehicles park on the parking strip or drive in lanes, tall
vehicles never park under a canopy and tree canopies start above head and car height.
"""

from __future__ import annotations

import math

import numpy as np

from reliocc.classes import RAW_ID
from reliocc.data.synthetic import objects as obj
from reliocc.data.synthetic.boxes import BoxBuilder
from reliocc.data.synthetic.layout import (
    SIDEWALK_HEIGHT_M, StreetLayout, draw_layout, ground_colours, ground_map_arrays, sidewalk_boxes,
)
from reliocc.data.synthetic.textures import Material
from reliocc.data.synthetic.traffic import pedestrians, traffic
from reliocc.data.synthetic.world import GroundMap, World, draw_lighting

__all__ = ["build_world", "EGO_START_X_M", "FAR_MARGIN_M"]

EGO_START_X_M = 40.0
"""World x of the velodyne at frame 0 (room behind for the LiDAR sweep)."""
FAR_MARGIN_M = 50.0
"""World beyond the last label grid's far edge, so the camera sees a street and not the world's end."""
GRID_LENGTH_M = 51.2
BUILDING_COLOURS = np.array([
    [0.70, 0.63, 0.50], [0.80, 0.79, 0.74], [0.55, 0.30, 0.22], [0.50, 0.50, 0.52], [0.76, 0.66, 0.42],
    [0.60, 0.67, 0.58], [0.78, 0.56, 0.47], [0.34, 0.33, 0.34], [0.62, 0.52, 0.44], [0.86, 0.84, 0.78],
])
SIDEWALK_TREE_TRUNK_MIN_M = 2.2


def _snap(v: float, step: float = 0.2) -> float:
    return float(np.round(v / step) * step)


def ego_speed(rng: np.random.Generator, grid_voxel: float, label_every: int) -> float:
    """A speed near 1 m per frame whose label_every-frame step is a whole number of grid voxels."""
    unit = grid_voxel / label_every
    lo, hi = math.ceil(0.85 / unit - 1e-9), math.floor(1.15 / unit + 1e-9)
    m = int(rng.integers(lo, hi + 1)) if lo <= hi else max(1, round(1.0 / unit))
    return m * unit


def build_world(rng: np.random.Generator, *, frames: int, label_every: int, grid_voxel: float,
                step: float = 0.2) -> World:
    """The world of one sequence of ``frames`` frames (all its randomness drawn from ``rng``)."""
    speed = ego_speed(rng, grid_voxel, label_every)
    x_last = EGO_START_X_M + speed * (frames - 1)
    x_max = _snap(x_last + GRID_LENGTH_M + FAR_MARGIN_M, 4.0)
    layout = draw_layout(rng, x_max=x_max, cross_range=(EGO_START_X_M + 12, x_last + 35))
    raw, origin, paint, paint_origin = ground_map_arrays(layout, step)
    colours = ground_colours(rng)
    b = BoxBuilder(step=step)
    sidewalk_seed = int(rng.integers(2**32))
    trees: dict[int, list[tuple[float, float]]] = {-1: [], 1: []}  # per side: (x, canopy half width)
    busy: dict[int, list[tuple[float, float]]] = {-1: [], 1: []}  # per side: x ranges of the sidewalk's back
    for side in layout.sides:
        _furniture(b, rng, layout, side.sign, trees[side.sign])
        _buildings(b, rng, layout, side.sign, raw, origin, step, busy[side.sign])
        _parked(b, rng, layout, side.sign, trees[side.sign])
    _end_walls(b, rng, x_max, raw, origin, step)
    _cross_street_cars(b, rng, layout)
    if layout.median > 0:
        _median(b, rng, layout)
    # raised sidewalks where the ground map still says sidewalk (buildings may have claimed cells)
    sidewalk_boxes(b, raw, origin, step, colour=colours[RAW_ID["sidewalk"]], seed=sidewalk_seed)
    static = b.build().split_along(0, int(round(8.0 / step)))
    ego_y = _snap(-(layout.median / 2 + (layout.lanes - 0.5 - (int(rng.integers(layout.lanes)))) * layout.lane_width), step)
    actors = traffic(rng, layout, ego_y=ego_y, ego_x0=EGO_START_X_M, speed=speed, frames=frames)
    actors += pedestrians(rng, layout, frames=frames, busy=busy)
    ground = GroundMap(raw=raw, origin=origin, paint=paint, paint_origin=paint_origin, paint_step=0.05,
                       colours=colours, seed=int(rng.integers(2**32)))
    return World(step=step, static=static, ground=ground, actors=tuple(actors), ego_x0=EGO_START_X_M, ego_y=ego_y,
                 ego_speed=speed, lighting=draw_lighting(rng), x_range=(0.0, x_max))


# ----------------------------------------------------------------------------- static parts


def _furniture(b: BoxBuilder, rng, layout: StreetLayout, s: int, trees: list[tuple[float, float]]) -> None:
    """Trees, street lights and signs in the kerb-side 0.8 m of the sidewalk (or trees in a wide front strip)."""
    side = layout.side(s)
    road = layout.road
    kerb = side.r_sidewalk(road)
    y_plant = s * (kerb + 0.4)
    z0 = SIDEWALK_HEIGHT_M
    x, x_end = 12.0, layout.x_max - 12.0
    tree_p = float(rng.choice([0.0, 0.5, 0.8, 0.95]))
    spacing = float(rng.choice([7.0, 8.0, 10.0, 12.0]))
    garden = side.front >= 3.0
    while x < x_end:
        if not layout.in_cross(x - 3, x + 3) and rng.random() < tree_p:
            if side.parking > 0:
                half = min(2.4, 0.4 + side.parking - 0.2, side.sidewalk + side.front - 0.6)
                y_tree = y_plant
            elif garden:
                half = min(2.4, side.front / 2 - 0.2)
                y_tree = s * (side.r_front(road) + side.front / 2)
            else:
                half, y_tree = 0.6, y_plant
            obj.add_tree(b, rng, _snap(x), _snap(y_tree), z0 if y_tree == y_plant else 0.0, max_half_width=half,
                         min_canopy_base=SIDEWALK_TREE_TRUNK_MIN_M)
            trees.append((x, half))
        x += spacing + float(rng.uniform(-1.5, 1.5))

    def free(xq: float, clearance: float) -> bool:
        return not layout.in_cross(xq - 1, xq + 1) and all(abs(xq - xt) > h + clearance for xt, h in trees)

    used: list[float] = []
    if rng.random() < 0.8:
        x = 14.0 + float(rng.uniform(0, 10))
        gap = float(rng.choice([16.0, 20.0, 24.0, 30.0]))
        while x < x_end:
            if free(x, 0.8):
                obj.add_street_light(b, rng, _snap(x), _snap(y_plant), z0, towards_road=-s)
                used.append(x)
            x += gap
    n_signs = int(rng.integers(1, 5))
    for _ in range(n_signs):
        for _try in range(10):
            xs = float(rng.uniform(14.0, x_end))
            if free(xs, 1.0) and all(abs(xs - u) > 1.0 for u in used):
                obj.add_sign(b, rng, _snap(xs), _snap(y_plant), z0, facing=-1 if s < 0 else 1)
                used.append(xs)
                break
    if layout.cross is not None:
        c0, c1 = layout.cross
        xs = c0 - 1.0 if s < 0 else c1 + 1.0
        obj.add_sign(b, rng, _snap(xs), _snap(y_plant), z0, facing=-1 if s < 0 else 1)


def _building_box(b: BoxBuilder, rng, x0: float, x1: float, r0: float, r1: float, s: int, height: float,
                  colour: np.ndarray, seed: int) -> None:
    floor_h = float(rng.uniform(2.8, 3.5))
    pitch = float(rng.uniform(2.0, 3.6))
    win_w = float(rng.uniform(0.8, max(0.9, pitch - 0.7)))
    win_h = float(rng.uniform(1.1, min(1.8, floor_h - 1.0)))
    ya, yb = sorted((s * r0, s * r1))
    b.add((x0, ya, -0.2), (x1, yb, height), raw=RAW_ID["building"], material=Material.FACADE, colour=colour,
          seed=seed, params=(floor_h, pitch, win_w, win_h))


def _mark_ground(raw: np.ndarray, origin, step: float, x0: float, x1: float, ya: float, yb: float, value: int) -> None:
    i0, i1 = int(round(x0 / step)) - origin[0], int(round(x1 / step)) - origin[0]
    j0, j1 = int(round(min(ya, yb) / step)) - origin[1], int(round(max(ya, yb) / step)) - origin[1]
    raw[max(0, i0): max(0, i1), max(0, j0): max(0, j1)] = value


def _buildings(b: BoxBuilder, rng, layout: StreetLayout, s: int, raw: np.ndarray, origin, step: float,
               busy: list[tuple[float, float]]) -> None:
    """A row of buildings of varied footprint and height set back from the sidewalk, with gaps, and a back row."""
    side = layout.side(s)
    r_build = side.r_build(layout.road)
    x, x_end = 8.0, layout.x_max - 8.0
    cross_margin = side.sidewalk + 1.0
    while x < x_end - 4:
        if layout.in_cross(x, x + 1, cross_margin):
            x = layout.cross[1] + cross_margin + 0.2
            continue
        if rng.random() < 0.5:
            gap_end = min(x + float(rng.choice([2.0, 3.0, 4.0, 6.0, 8.0, 12.0])), x_end)
            if layout.cross is not None and x < layout.cross[0] - cross_margin < gap_end:
                gap_end = layout.cross[0] - cross_margin
            _gap(b, rng, layout, s, x, gap_end, raw, origin, step, busy)
            x = gap_end
            continue
        length = _snap(float(rng.uniform(8.0, 28.0)))
        x1 = min(x + length, x_end)
        if layout.cross is not None and x < layout.cross[0] - cross_margin < x1:
            x1 = layout.cross[0] - cross_margin
        if x1 - x < 3.0:
            x = x1 + 0.2
            continue
        setback = _snap(float(rng.uniform(0.6, 2.0))) if rng.random() < 0.3 else 0.0
        depth = _snap(float(rng.uniform(8.0, 18.0)))
        u = rng.random()
        height = float(rng.uniform(3.5, 6.0) if u < 0.12 else rng.uniform(6.0, 12.0) if u < 0.75 else rng.uniform(12.0, 22.0))
        colour = obj.srgb(BUILDING_COLOURS[int(rng.integers(len(BUILDING_COLOURS)))] * rng.uniform(0.88, 1.1))
        seed = int(rng.integers(2**32))
        r0 = r_build + setback
        _building_box(b, rng, x, x1, r0, r0 + depth, s, _snap(height), colour, seed)
        _mark_ground(raw, origin, step, x, x1, s * r0, s * (r0 + depth), RAW_ID["building"])
        if setback > 0:
            _mark_ground(raw, origin, step, x, x1, s * r_build, s * r0, side.front_raw)
        if rng.random() < 0.3 and x1 - x > 8:  # an L-shaped wing behind
            wx0 = _snap(x + (x1 - x) * float(rng.uniform(0, 0.5)))
            wing_depth = _snap(float(rng.uniform(4.0, 10.0)))
            _building_box(b, rng, wx0, x1, r0 + depth, r0 + depth + wing_depth, s,
                          _snap(max(3.0, height * float(rng.uniform(0.5, 1.2)))), colour * 0.92, seed + 1)
            _mark_ground(raw, origin, step, wx0, x1, s * (r0 + depth), s * (r0 + depth + wing_depth), RAW_ID["building"])
        if side.front >= 1.0 and rng.random() < 0.3:
            ya, yb = sorted((s * (side.r_front(layout.road) + 0.2), s * (side.r_front(layout.road) + 0.2 + 0.6)))
            obj.add_hedge(b, rng, x + 0.4, x1 - 0.4, ya, yb, 0.0)
        x = x1
    # back row: closes the view through the gaps
    x = 8.0
    while x < x_end:
        length = _snap(float(rng.uniform(10.0, 30.0)))
        r0 = r_build + 34.0 + _snap(float(rng.uniform(0, 10)))
        colour = obj.srgb(BUILDING_COLOURS[int(rng.integers(len(BUILDING_COLOURS)))] * rng.uniform(0.85, 1.05))
        _building_box(b, rng, x, min(x + length, x_end), r0, r0 + 12.0, s, _snap(float(rng.uniform(8, 26))), colour,
                      int(rng.integers(2**32)))
        _mark_ground(raw, origin, step, x, min(x + length, x_end), s * r0, s * (r0 + 12.0), RAW_ID["building"])
        x += length + _snap(float(rng.uniform(0, 3)))


def _gap(b: BoxBuilder, rng, layout: StreetLayout, s: int, x0: float, x1: float, raw, origin, step,
         busy: list[tuple[float, float]]) -> None:
    """The space between two buildings: terrain, paving or a small lot, with a fence, bushes, a tree, bicycles."""
    side = layout.side(s)
    r_front, r_build = side.r_front(layout.road), side.r_build(layout.road)
    kind = rng.choice([RAW_ID["terrain"], RAW_ID["other-ground"], RAW_ID["parking"]], p=[0.55, 0.3, 0.15])
    _mark_ground(raw, origin, step, x0, x1, s * r_build, s * (r_build + 20.0), int(kind))
    if rng.random() < 0.5 and x1 - x0 >= 2.0:
        ya, yb = sorted((s * r_build, s * (r_build + 0.2)))
        obj.add_fence(b, rng, x0 + 0.2, x1 - 0.2, ya, yb, 0.0)
    if rng.random() < 0.5 and x1 - x0 >= 3.0:
        ya, yb = sorted((s * (r_build + 1.0), s * (r_build + 2.2)))
        obj.add_hedge(b, rng, x0 + 0.6, x1 - 0.6, ya, yb, 0.0)
    if x1 - x0 >= 5.0 and rng.random() < 0.5:
        obj.add_tree(b, rng, _snap((x0 + x1) / 2), _snap(s * (r_build + 4.6)), 0.0,
                     max_half_width=min(2.4, (x1 - x0) / 2 - 0.4), min_canopy_base=SIDEWALK_TREE_TRUNK_MIN_M)
    if rng.random() < 0.3 and x1 - x0 >= 3.0 and side.sidewalk >= 2.2:
        xb = x0 + 1.0
        while xb < x1 - 1.0 and rng.random() < 0.8:
            obj.add_bicycle(b, rng, _snap(xb), _snap(s * (r_front - 0.3)), SIDEWALK_HEIGHT_M)
            busy.append((xb - 0.9, xb + 0.9))
            xb += 1.8


def _parked(b: BoxBuilder, rng, layout: StreetLayout, s: int, trees: list[tuple[float, float]]) -> None:
    """Parked vehicles along the parking strip; vans and trucks only where no canopy hangs above."""
    side = layout.side(s)
    if side.parking <= 0:
        return
    x, x_end = 12.0, layout.x_max - 14.0
    occupancy = float(rng.uniform(0.4, 0.9))
    while x < x_end:
        if rng.random() > occupancy:
            x += float(rng.uniform(4.0, 10.0))
            continue
        u = rng.random()
        kind = "car" if u < 0.78 else "van" if u < 0.88 else "truck" if u < 0.94 else "motorcycle"
        length_guess = {"car": 4.8, "van": 12.0, "truck": 10.2, "motorcycle": 2.0}[kind]
        if layout.in_cross(x, x + length_guess, 2.0):
            x = layout.cross[1] + 2.0
            continue
        if kind in ("van", "truck") and any(abs(x + length_guess / 2 - xt) < h + length_guess / 2 + 0.4 for xt, h in trees):
            kind = "car"
            length_guess = 4.8
        centre = _snap(x + length_guess / 2)
        sub = BoxBuilder(step=b.step)
        add = {"car": obj.add_car, "van": obj.add_van, "truck": obj.add_truck, "motorcycle": obj.add_motorcycle}[kind]
        add(sub, rng, centre, 0.0)
        built = sub.build()
        # flush against the kerb: wide vehicles stick out towards the road, never into the sidewalk
        kerb = int(round(s * side.r_sidewalk(layout.road) / b.step))
        shift = kerb - built.hi[:, 1].max() if s > 0 else kerb - built.lo[:, 1].min()
        built = built.shifted(np.array([0, shift, 0]))
        if built.hi[:, 0].max() * b.step > x_end:
            break
        b.extend(built)
        x = built.hi[:, 0].max() * b.step + float(rng.uniform(0.6, 2.0))


def _end_walls(b: BoxBuilder, rng, x_max: float, raw, origin, step) -> None:
    """Rows of buildings across the street at both ends of the world."""
    for x0, x1 in ((0.0, 8.0), (x_max - 8.0, x_max)):
        y = -60.0
        while y < 60.0:
            width = _snap(float(rng.uniform(8.0, 20.0)))
            colour = obj.srgb(BUILDING_COLOURS[int(rng.integers(len(BUILDING_COLOURS)))])
            _building_box(b, rng, x0, x1, y, y + width, 1, _snap(float(rng.uniform(8.0, 22.0))), colour,
                          int(rng.integers(2**32)))
            _mark_ground(raw, origin, step, x0, x1, y, y + width, RAW_ID["building"])
            y += width


def _cross_street_cars(b: BoxBuilder, rng, layout: StreetLayout) -> None:
    """Cars waiting on the cross street, oriented along y."""
    if layout.cross is None:
        return
    c0, c1 = layout.cross
    for s in (-1, 1):
        if rng.random() < 0.6:
            r = layout.side(s).r_front(layout.road) + 3.0
            for k in range(int(rng.integers(1, 3))):
                obj.add_car(b, rng, _snap((c0 + c1) / 2 + (-1.6 if s < 0 else 1.6)), _snap(s * (r + 6.0 * k)),
                            along_y=True)


def _median(b: BoxBuilder, rng, layout: StreetLayout) -> None:
    """Hedges and small trees on a central median strip."""
    half = layout.median / 2 - 0.2
    x = 14.0
    while x < layout.x_max - 14:
        length = float(rng.uniform(3.0, 10.0))
        if not layout.in_cross(x, x + length, 2.0) and rng.random() < 0.6:
            obj.add_hedge(b, rng, x, x + length, -half, half, 0.0)
        x += length + float(rng.uniform(2.0, 8.0))
