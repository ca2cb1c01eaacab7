"""Build one sequence's world from its generator: streets, ground, buildings, plants, furniture, traffic, the drive.

A world is a main street and, in about half of them, a side street leaving it at an arbitrary
angle (a T junction). The main street is straight or bends through an arc of 50-300 m radius; its
profile climbs and falls (grades up to 8 %, crests and dips). The ego drives a lane of the main
street at a random lateral offset, sometimes changes lanes, or turns into the side street at the
junction; the drive is placed so that its frames see the bend or the turn. Every draw comes from
the sequence's generator, in a fixed order.

Placement rules keep objects of different classes apart: trees, lights and signs stand on the
kerb side of the sidewalk or in the verge, people walk in a free band of the sidewalk, bicycles and
standing people use its back, vehicles park on the parking strip (tall ones never under a canopy)
or in parking lots, buildings, gardens, plazas and lots fill the row behind.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from reliocc.classes import RAW_ID
from reliocc.data.synthetic import exactmath as em
from reliocc.data.synthetic import objects as obj
from reliocc.data.synthetic.draws import normal, poisson
from reliocc.data.synthetic.boxes import BoxBuilder, BoxSet
from reliocc.data.synthetic.ego import PATH_STEP_M, Polyline, body_poses, draw_motion, suspension
from reliocc.data.synthetic.ground import markings, street_tiles
from reliocc.data.synthetic.layout import (
    BACKLAND_M, CrossSection, Lot, Side, Street, draw_cross_section, draw_lots,
)
from reliocc.data.synthetic.placement import Placer
from reliocc.data.synthetic.roads import PlanCurve, Profile
from reliocc.data.synthetic.textures import Material
from reliocc.data.synthetic.traffic import EgoLanes, pedestrians, traffic
from reliocc.data.synthetic.world import World, draw_lighting

__all__ = ["build_world", "TURN_P", "SIDE_STREET_P", "BEHIND_M", "AHEAD_M", "SWEEP_BEFORE_M", "SWEEP_AFTER_M"]

TURN_P = 0.5
"""Share of drives that turn into a side street at a junction."""
SIDE_STREET_P = 0.4
"""Share of the other drives that pass a side street."""
BEHIND_M = 40.0
"""World behind the first frame along the drive (room for the LiDAR sweep)."""
AHEAD_M = 125.0
"""World ahead of the last frame: the label grid (51.2 m) and a street beyond it for the camera."""
SWEEP_BEFORE_M = 20.0
SWEEP_AFTER_M = 40.0
BUILDING_COLOURS = np.array([
    [0.70, 0.63, 0.50], [0.80, 0.79, 0.74], [0.55, 0.30, 0.22], [0.50, 0.50, 0.52], [0.76, 0.66, 0.42],
    [0.60, 0.67, 0.58], [0.78, 0.56, 0.47], [0.34, 0.33, 0.34], [0.62, 0.52, 0.44], [0.86, 0.84, 0.78],
])
CANOPY_BASE_M = 2.6


def _ground_colours(rng: np.random.Generator) -> dict[int, np.ndarray]:
    grey = _u(rng, 0.26, 0.36)
    return {
        RAW_ID["road"]: obj.srgb(np.array([grey, grey, grey * 1.02])),
        RAW_ID["parking"]: obj.srgb(np.array([grey + 0.06, grey + 0.05, grey + 0.04]) * _u(rng, 0.95, 1.1)),
        RAW_ID["terrain"]: obj.srgb(np.array([0.30, 0.40, 0.17]) * _u(rng, 0.85, 1.15)),
        RAW_ID["other-ground"]: obj.srgb(np.array([0.52, 0.50, 0.46]) * _u(rng, 0.9, 1.1)),
        RAW_ID["sidewalk"]: obj.srgb(np.array([0.58, 0.56, 0.53]) * _u(rng, 0.9, 1.1)),
    }


def _profile(rng: np.random.Generator, lo: float, hi: float, focus: tuple[float, float], z0: float = 0.0,
             g0: float | None = None) -> Profile:
    """Grades up to +-8 % changing 0-2 times (vertical curves of 25-80 m), the changes near ``focus``."""
    g = float(np.clip(normal(rng, 0.035), -0.08, 0.08)) if g0 is None else g0
    knots, grades = [lo - 1.0], [g]
    n = int(rng.choice([0, 1, 2], p=[0.15, 0.45, 0.4]))
    centres = np.sort(rng.uniform(focus[0], max(focus[0], focus[1]), n))
    last = lo
    for c in centres:
        length = _u(rng, 25.0, 80.0)
        a = max(float(c) - length / 2, last + 1.0)
        b = a + length
        delta = _u(rng, 0.04, 0.12) * (1 if rng.random() < 0.5 else -1)
        g_new = float(np.clip(g + delta, -0.08, 0.08))
        knots += [a, b]
        grades += [g, g_new]
        g, last = g_new, b
    knots.append(max(hi, last) + 1.0)
    grades.append(g)
    return Profile(z0=z0, knots=tuple(knots), grades=tuple(grades))


def _u(rng: np.random.Generator, a: float, b: float) -> float:
    """A uniform draw in [a, b]; a when the range is empty (one number is drawn either way)."""
    return float(rng.uniform(a, max(a, b)))


def _lane_offset(rng: np.random.Generator) -> float:
    return _u(rng, -0.35, 0.35)


def build_world(rng: np.random.Generator, *, frames: int, sweep_step_m: float = 4.0) -> World:
    """The world of one sequence of ``frames`` frames (all its randomness drawn from ``rng``); the LiDAR is swept
    every ``sweep_step_m`` along the drive."""
    turning = rng.random() < TURN_P
    section = draw_cross_section(rng)
    forward = [d for d, direction in section.lanes if direction > 0]
    motion = draw_motion(rng, frames, u_start=0.0, turning=turning)
    drive = float(motion.u[-1])
    if turning:
        world = _turning_world(rng, section, forward, motion, drive, frames, sweep_step_m)
    else:
        world = _straight_world(rng, section, forward, motion, drive, frames, sweep_step_m)
    return world


# ----------------------------------------------------------------------------- the two kinds of drive


def _straight_world(rng, section: CrossSection, forward: list[float], motion, drive: float, frames: int,
                    sweep_step: float) -> World:
    s_e0 = BEHIND_M + 5.0
    s_max = s_e0 + drive + AHEAD_M
    lengths, curvatures = [s_max + 10.0], [0.0]
    arc = None
    if rng.random() < 0.7:
        radius = float(em.exp(rng.uniform(float(em.log(50.0)), float(em.log(300.0)))))
        sweep = float(em.radians(rng.uniform(20.0, 75.0)))
        la = radius * sweep
        s_a = max(5.0, s_e0 + drive * _u(rng, 0, 1) - la * _u(rng, 0.0, 0.8))
        k = (1 if rng.random() < 0.5 else -1) / radius
        rest = max(10.0, s_max + 10.0 - s_a - la)
        lengths, curvatures = [s_a, la, rest], [0.0, k, 0.0]
        arc = (s_a, s_a + la)
    plan = PlanCurve((0.0, 0.0), 0.0, tuple(lengths), tuple(curvatures))
    profile = _profile(rng, 0.0, s_max, (s_e0 - 10.0, s_e0 + drive + 50.0))
    main = Street(index=0, plan=plan, profile=profile, section=section, s_min=0.0, s_max=s_max)
    streets = [main]
    side_street = None
    if rng.random() < SIDE_STREET_P:
        for _ in range(6):
            s_j = _u(rng, s_e0 - 5.0, s_e0 + drive + 45.0)
            if arc is None or s_j < arc[0] - 30 or s_j > arc[1] + 30:
                side_street = s_j
                break
    if side_street is not None:
        sigma = -1 if rng.random() < 0.5 else 1
        theta = float(em.radians(rng.uniform(55.0, 125.0)))
        main, branch = _junction(rng, main, side_street, sigma, theta, length=90.0)
        streets = [main, branch]
    # the ego: a forward lane, maybe a lane change
    lane = forward[int(rng.integers(len(forward)))]
    offset = _lane_offset(rng)
    s_grid = np.arange(0.0, s_max + PATH_STEP_M, PATH_STEP_M)
    d_path = np.full(s_grid.shape, lane + offset)
    empty: tuple = ()
    lanes = ((0, lane),)
    if len(forward) >= 2 and rng.random() < 0.35:
        others = [d for d in forward if d != lane]
        target = others[int(rng.integers(len(others)))]
        length = _u(rng, 25.0, 45.0)
        centre = s_e0 + drive * _u(rng, 0.2, 0.9)
        ramp = np.clip((s_grid - centre + length / 2) / length, 0.0, 1.0)
        d_path = d_path + (target - lane) * 0.5 * (1.0 - em.cos(em.PI * ramp))
        lanes = ((0, lane), (0, target))
        empty = ((0, target),)
    x, y = main.plan.point(s_grid, d_path)
    path = Polyline.through(np.stack([x, y], axis=-1))
    u0 = float(np.interp(s_e0, s_grid, path.u))
    motion = replace(motion, u=motion.u + u0)
    ego = EgoLanes(lanes=lanes, empty=empty, s_start=s_e0, v_max=float(np.max(np.diff(motion.u), initial=0.0)))
    return _finish(rng, tuple(streets), path, motion, ego, frames, junction_s={}, sweep_step=sweep_step)


def _turning_world(rng, section: CrossSection, forward: list[float], motion, drive: float, frames: int,
                   sweep_step: float) -> World:
    sigma = -1
    if section.one_way and rng.random() < 0.5:
        sigma = 1
    theta = float(em.radians(rng.uniform(55.0, 125.0)))
    s_j = 400.0  # the junction's s on the main street (the street starts far enough behind; trimmed below)
    plan = PlanCurve((0.0, 0.0), 0.0, (s_j + 200.0,), (0.0,))
    profile = _profile(rng, s_j - 160.0, s_j + 80.0, (s_j - 60.0, s_j + 20.0))
    main = Street(index=0, plan=plan, profile=profile, section=section, s_min=0.0, s_max=s_j + 75.0)
    branch_section = draw_cross_section(rng, two_way=None)
    if not any(direction > 0 for _, direction in branch_section.lanes):
        branch_section = draw_cross_section(rng, two_way=True)
    main, branch = _junction(rng, main, s_j, sigma, theta, length=160.0, section=branch_section)
    # lanes: the outermost forward lane on the turning side, the side street's forward lane nearest that side
    lane_a = (min if sigma < 0 else max)(forward)
    b_forward = [d for d, direction in branch.section.lanes if direction > 0]
    lane_b = (min if sigma < 0 else max)(b_forward)
    off_a, off_b = _lane_offset(rng), _lane_offset(rng)
    p1 = np.array(main.plan.point(s_j, lane_a + off_a), dtype=np.float64)
    t1 = np.array([1.0, 0.0])
    p2 = np.array(branch.plan.point(0.0, lane_b + off_b), dtype=np.float64)
    _, t2, _ = branch.plan.frame(0.0)
    t2 = np.asarray(t2, dtype=np.float64)
    # largest radius whose arc clears the corner kerb: r (1 / sin(a/2) - 1) < delta / sin(a/2)
    cross = t1[0] * t2[1] - t1[1] * t2[0]
    dot = t1[0] * t2[0] + t1[1] * t2[1]
    phi = float(em.atan2(cross, dot))
    half_inner = (em.PI - abs(phi)) / 2
    sin_half = float(em.sin(half_inner))
    delta = min(main.section.side(sigma).kerb - abs(lane_a + off_a), branch.section.side(sigma).kerb - abs(lane_b + off_b))
    r_max = (delta - 1.3 * sin_half) / max(1e-6, 1.0 - sin_half)  # the inner wheels pass 0.8 m inside the path
    radius = float(np.clip(min(_u(rng, 5.0, 12.0), 0.9 * r_max), 3.5, 30.0))
    xy_turn, u_b0 = _fillet(p1, t1, p2, t2, radius, phi)
    s_t1 = float(xy_turn[0, 0])  # the main street runs along +x: s = x
    s_back = np.arange(s_j - 300.0, s_t1, PATH_STEP_M)
    xa, ya = main.plan.point(s_back, lane_a + off_a)
    u_b = np.arange(u_b0 + PATH_STEP_M, 150.0, PATH_STEP_M)
    xb, yb = branch.plan.point(u_b, lane_b + off_b)
    pts = np.concatenate([np.stack([xa, ya], axis=-1), xy_turn, np.stack([xb, yb], axis=-1)])
    path = Polyline.through(pts)
    u_arc0 = float(path.u[len(s_back)])
    u_arc1 = float(path.u[len(s_back) + len(xy_turn) - 1])
    target = u_arc0 + (u_arc1 - u_arc0) * _u(rng, 0.25, 0.85)
    u0 = target - drive * _u(rng, 0.3, 1.0)
    motion = replace(motion, u=motion.u + u0)
    s_first = s_back[0] + u0  # the main street is straight: s advances with u before the turn
    main = replace(main, s_min=s_first - BEHIND_M)
    ego = EgoLanes(lanes=((0, lane_a), (1, lane_b)), empty=(), s_start=s_first,
                   v_max=float(np.max(np.diff(motion.u), initial=0.0)))
    return _finish(rng, (main, branch), path, motion, ego, frames, junction_s={1: float(branch.starts[(0, "mouth")])},
                   sweep_step=sweep_step)


def _fillet(p1, t1, p2, t2, radius: float, phi: float) -> tuple[np.ndarray, float]:
    """Points of the circular turn of ``radius`` from line (p1, t1) into line (p2, t2), and its end's arclength on line 2."""
    # intersection p1 + a t1 = p2 + b t2 (Cramer)
    det = -t1[0] * t2[1] + t1[1] * t2[0]
    rx, ry = p2[0] - p1[0], p2[1] - p1[1]
    a = (-rx * t2[1] + ry * t2[0]) / det
    b = (t1[0] * ry - t1[1] * rx) / det
    xpt = p1 + a * t1
    tangent = radius * float(em.tan(abs(phi) / 2))
    start = xpt - tangent * t1
    turn = 1.0 if phi > 0 else -1.0
    n1 = np.array([-t1[1], t1[0]]) * turn
    centre = start + radius * n1
    a0 = float(em.atan2(start[1] - centre[1], start[0] - centre[0]))
    steps = max(2, int(np.ceil(abs(phi) * radius / PATH_STEP_M)))
    angles = a0 + turn * abs(phi) * np.arange(steps + 1) / steps
    s, c = em.sincos(angles)
    pts = np.stack([centre[0] + radius * c, centre[1] + radius * s], axis=-1)
    return pts, float(b + tangent)


def _junction(rng, main: Street, s_j: float, sigma: int, theta: float, *, length: float,
              section: CrossSection | None = None) -> tuple[Street, Street]:
    """A straight side street leaving ``main`` at s_j towards side ``sigma`` at angle ``theta``; both streets' cuts."""
    (jx, jy), tangent, heading = main.plan.frame(s_j)
    heading_b = float(heading) + sigma * theta
    branch_section = section if section is not None else draw_cross_section(rng)
    st, ct = float(em.sin(theta)), float(em.cos(theta))
    side_a = main.section.side(sigma)
    # the side street leaves on the main street's plane: its grade and lateral slope there are the plane's
    g_a, cf_a = float(main.profile.grade(s_j)), float(main.section.crossfall)
    g_mouth = g_a * ct - cf_a * st
    lateral = -sigma * (g_a * st + cf_a * ct)
    s_mouth = max(0.0, (side_a.road - 0.4) / st)
    mx, my = main.plan.point(s_j + s_mouth * ct, sigma * s_mouth * st)
    z_mouth = float(main.road_height(*main.plan.locate(mx, my)))
    g_own = float(np.clip(normal(rng, 0.03), -0.08, 0.08))
    ramp = _u(rng, 15.0, 35.0)
    profile_b = Profile(z0=z_mouth - g_mouth * s_mouth, knots=(-1.0, s_mouth + 3.0, s_mouth + 3.0 + ramp, length + 20.0),
                        grades=(g_mouth, g_mouth, g_own, g_own))
    if rng.random() < 0.5:  # then maybe a crest or a dip further out
        profile_b = _profile(rng, s_mouth + 3.0 + ramp, length, (s_mouth + ramp + 20.0, length - 20.0),
                             z0=0.0, g0=g_own)
        profile_b = Profile(z0=z_mouth - g_mouth * s_mouth,
                            knots=(-1.0, s_mouth + 3.0) + profile_b.knots[1:],
                            grades=(g_mouth, g_mouth) + profile_b.grades[1:])
    plan = PlanCurve((float(jx), float(jy)), heading_b, (length + 10.0,), (0.0,))
    branch = Street(index=1, plan=plan, profile=profile_b, section=branch_section, s_min=0.0, s_max=length,
                    mouth=(s_mouth, lateral, ramp))

    def a_range(delta: float, e0: float, e1: float) -> tuple[float, float]:
        # main-street s where a point at |d| = delta (side sigma) has branch lateral d_B in [e0, e1]
        vals = [(sigma * delta * ct - e) / (sigma * st) for e in (e0, e1)]
        return s_j + min(vals), s_j + max(vals)

    def hull(deltas, e0, e1, margin):
        spans = [a_range(dl, e0, e1) for dl in deltas]
        return (min(a for a, _ in spans) - margin, max(b for _, b in spans) + margin)

    bs = branch_section.sides
    right, left = branch_section.side(-1), branch_section.side(1)
    cuts = {
        (sigma, "walk"): (hull((side_a.road, side_a.front), -right.kerb, left.kerb, 0.2),),
        (sigma, "lots"): (hull((side_a.front, side_a.back), -right.front, left.front, 0.3),),
        (sigma, "back"): (hull((side_a.back, BACKLAND_M), -right.back, left.back, 0.3),),
    }

    def b_start(delta: float, e0: float, e1: float, first: bool = False) -> float:
        # where the strip [e0, e1] of the branch leaves |d| < delta of the main street: as soon as one edge
        # does (``first``: the road, which may overlap the main road) or once both have (raised strips)
        values = [(delta - sigma * e * ct) / st for e in (e0, e1)]
        return min(values) if first else max(values)

    starts = {}
    for side in bs:
        a_lo, a_hi = sorted((side.sign * side.road, 0.0))
        starts[(side.sign, "road")] = max(0.0, b_start(side_a.road - 0.4, a_lo, a_hi, first=True))
        w_lo, w_hi = sorted((side.sign * side.kerb, side.sign * side.front))
        starts[(side.sign, "walk")] = max(0.0, b_start(side_a.kerb - 0.1, w_lo, w_hi))
        l_lo, l_hi = sorted((side.sign * side.front, side.sign * side.back))
        starts[(side.sign, "lots")] = max(0.0, b_start(side_a.back + 0.3, l_lo, l_hi))
        k_lo, k_hi = sorted((side.sign * side.back, side.sign * BACKLAND_M))
        starts[(side.sign, "back")] = max(0.0, b_start(BACKLAND_M, k_lo, k_hi))
    starts[(0, "mouth")] = max(starts[(-1, "road")], starts[(1, "road")])  # where the branch leaves the main road
    # under the junction's corners: the main street's road plane continued, a few cm low, so that no ray
    # falls through where the rectangular tiles of two streets meeting at an angle leave a wedge uncovered
    span = cuts[(sigma, "lots")][0]
    filler = (span[0] - 2.0, span[1] + 2.0, sigma * side_a.road, sigma * (side_a.back + 2.0))
    main = replace(main, cuts=cuts, filler=filler)
    branch = replace(branch, starts=starts)
    return main, branch


# ----------------------------------------------------------------------------- finishing a world


def _finish(rng, streets: tuple[Street, ...], path: Polyline, motion, ego: EgoLanes, frames: int,
            junction_s: dict[int, float], sweep_step: float) -> World:
    colours = _ground_colours(rng)
    ground_seed = int(rng.integers(2**32))
    streets = tuple(replace(st, lots=tuple(_lots(rng, st))) for st in streets)
    tiles = BoxSet.concat([street_tiles(st, colours, ground_seed) for st in streets])
    placer = Placer(streets)
    walk_bands: dict = {}
    for st in streets:
        for side in st.section.sides:
            trees = _kerbside(placer, rng, st, side)
            _parked(placer, rng, st, side, trees)
            band = _walk_back(placer, rng, st, side)
            if band is not None:
                walk_bands[(st.index, side.sign)] = band
            for lot in st.lots:
                if lot.side == side.sign:
                    _lot_objects(placer, rng, st, side, lot)
            _backland(placer, rng, st, side)
        if st.section.median > 0:
            _median(placer, rng, st)
        _end_walls(placer, rng, st, far_only=st.index > 0)
    static = BoxSet.concat([tiles, placer.build()])
    # the drive and the sweep rest on the ground tiles
    pitch, roll, lift = suspension(motion, np.arange(frames))
    poses = body_poses(path, motion.u, tiles, sensor_height=motion.sensor_height, pitch=pitch, roll=roll, lift=lift)
    u_sweep = np.arange(motion.u[0] - SWEEP_BEFORE_M, motion.u[-1] + SWEEP_AFTER_M + 1e-9, sweep_step)
    sweep = body_poses(path, np.clip(u_sweep, 0.0, path.length), tiles, sensor_height=motion.sensor_height)
    actors = traffic(rng, streets, ego=ego, frames=frames, junction_s=junction_s)
    actors += pedestrians(rng, streets, frames=frames, lanes=walk_bands)
    lo, hi = tiles.bounds()
    bounds = (float(lo[:, 0].min()), float(lo[:, 1].min()), float(hi[:, 0].max()), float(hi[:, 1].max()))
    gm = [markings(st, *_paint_extras(st)) for st in streets]
    return World(static=static, streets=streets, markings=tuple(gm), actors=tuple(actors), poses=poses, sweep=sweep,
                 lighting=draw_lighting(rng), bounds=bounds, floor_z=float(lo[:, 2].min()) - 3.0,
                 sky_seed=int(rng.integers(2**32)))


def _paint_extras(st: Street) -> tuple[list, list]:
    """Gaps in the main street's lines where a side street joins; a stop line and a zebra at the side street's mouth."""
    gaps, blocks = [], []
    for (sign, what), spans in st.cuts.items():
        if what == "walk":
            gaps.extend((a, b, sign) for a, b in spans)
    start = st.starts.get((0, "mouth"))
    if start is not None:
        toward = [d for d, direction in st.section.lanes if direction < 0]
        if toward:
            w = st.section.lane_width
            blocks.append((start + 1.0, start + 1.4, min(toward) - w / 2, max(toward) + w / 2))
        edge_r, edge_l = st.section.side(-1).road, st.section.side(1).road
        for k in range(int((edge_r + edge_l) / 1.0)):
            d0 = -edge_r + k * 1.0
            blocks.append((start + 2.0, start + 5.0, d0, d0 + 0.5))
    return gaps, blocks


def _lots(rng, st: Street) -> list[Lot]:
    out = []
    for side in st.section.sides:
        s_lo = max(st.s_min, st.starts.get((side.sign, "lots"), st.s_min))
        out += draw_lots(rng, side, s_lo, st.s_max)
    return out


def _free(st: Street, sign: int, s: float, half: float, what: str = "walk") -> bool:
    start = st.starts.get((sign, what), st.s_min)
    if s - half < max(start, st.s_min) + 1.0 or s + half > st.s_max - 9.0:
        return False
    return not st.cut(sign, s - half - 1.0, s + half + 1.0, what)


def _kerbside(P: Placer, rng, st: Street, side: Side) -> list[tuple[float, float]]:
    """Trees (rows of them on verges), shrubs between them, street lights and signs; returns tree (s, half width)."""
    sg = side.sign
    trees: list[tuple[float, float]] = []
    used: list[float] = []
    d_plant = sg * (side.kerb + side.verge / 2) if side.verge > 0 else sg * (side.walk0 + 0.45)
    tree_p = float(rng.choice([0.6, 0.85, 1.0])) if side.verge > 0 else float(rng.choice([0.0, 0.4, 0.7, 0.9]))
    spacing = float(rng.choice([6.0, 7.5, 9.0, 11.0]))
    s = st.s_min + _u(rng, 2.0, spacing)
    max_half = 2.8 if side.verge > 0 or side.parking > 0 else 1.6
    while s < st.s_max:
        if _free(st, sg, s, 1.0) and rng.random() < tree_p:
            P.put(obj.tree(rng, max_half_width=max_half, min_canopy_base=CANOPY_BASE_M), st.index, s, d_plant,
                  yaw=_u(rng, -0.4, 0.4))
            trees.append((s, max_half))
        s += spacing + _u(rng, -1.2, 1.2)
    if side.verge > 0.8:  # shrubs between the trees
        s = st.s_min + 2.0
        while s < st.s_max:
            length = _u(rng, 1.0, 4.0)
            if _free(st, sg, s, length / 2) and rng.random() < 0.8 and all(abs(s - t) > 1.0 for t, _ in trees):
                P.put(obj.bush(rng, length=length, width=max(0.4, side.verge - 0.5), max_height=1.3), st.index, s,
                      sg * (side.kerb + side.verge / 2))
            s += length + _u(rng, 0.3, 2.5)

    def clear(sq: float, gap: float) -> bool:
        return _free(st, sg, sq, 0.5) and all(abs(sq - t) > 1.2 for t, _ in trees) and all(abs(sq - u) > gap for u in used)

    d_pole = sg * (side.kerb + 0.3) if side.verge > 0 else sg * (side.walk0 + 0.3)
    if rng.random() < 0.8:
        s = st.s_min + _u(rng, 4.0, 20.0)
        gap = float(rng.choice([18.0, 22.0, 28.0, 34.0]))
        while s < st.s_max:
            if clear(s, 1.0):
                P.put(obj.street_light(rng, arm_left=sg < 0), st.index, s, d_pole)
                used.append(s)
            s += gap
    for _ in range(int(rng.integers(1, 5))):
        for _try in range(10):
            s = _u(rng, st.s_min + 5.0, st.s_max - 10.0)
            if clear(s, 1.0):
                P.put(obj.sign(rng), st.index, s, d_pole, yaw=em.PI if sg > 0 else 0.0)
                used.append(s)
                break
    if rng.random() < 0.25:  # a row of bollards along the kerb
        s = _u(rng, st.s_min + 5.0, st.s_max - 30.0)
        for _ in range(int(rng.integers(4, 12))):
            if clear(s, 0.5):
                P.put(obj.bollard(rng), st.index, s, d_pole)
            s += 1.5
    return trees


def _parked(P: Placer, rng, st: Street, side: Side, trees: list[tuple[float, float]]) -> None:
    """Vehicles on the parking strip, flush against the kerb; vans and trucks never under a canopy."""
    if side.parking <= 0:
        return
    sg = side.sign
    occupancy = _u(rng, 0.4, 0.95)
    s = st.s_min + 3.0
    while s < st.s_max - 12.0:
        if rng.random() > occupancy:
            s += _u(rng, 4.0, 10.0)
            continue
        u = rng.random()
        kind = "car" if u < 0.78 else "van" if u < 0.88 else "truck" if u < 0.94 else "motorcycle"
        if kind in ("van", "truck") and any(abs(s + 6 - t) < h + 6.4 for t, h in trees):
            kind = "car"
        boxes, (length, width) = {"car": obj.car, "van": obj.van, "truck": obj.truck, "motorcycle": obj.motorcycle}[kind](rng)
        centre = s + length / 2
        if not _free(st, sg, centre, length / 2 + 4.0):
            s += length + 2.0
            continue
        d = sg * (side.kerb - width / 2 - 0.12)
        yaw = 0.0 if (sg < 0) == (rng.random() < 0.85) else em.PI
        P.put(boxes, st.index, centre, d, yaw=yaw, follow_grade=True)
        s += length + _u(rng, 0.6, 2.0)


def _walk_back(P: Placer, rng, st: Street, side: Side) -> tuple[float, float] | None:
    """Parked bicycles and standing people at the back of wide sidewalks; returns the free walking band (d0, d1)."""
    sg = side.sign
    w0, w1 = side.walk0 + (0.9 if side.verge == 0 else 0.3), side.front
    if side.sidewalk < 1.8:
        return None
    if side.sidewalk < 2.6:
        return sg * (0.5 * (w0 + w1) - 0.01), sg * (0.5 * (w0 + w1) + 0.01)
    back = w1 - 0.35
    for _ in range(int(poisson(rng, 2.0 * (st.s_max - st.s_min) / 100.0))):
        s = _u(rng, st.s_min + 5.0, st.s_max - 12.0)
        n = int(rng.integers(1, 6))
        if not _free(st, sg, s + n * 0.4, n * 0.4 + 1.0):
            continue
        for k in range(n):
            bike, _ = obj.bicycle(rng)
            P.put(bike, st.index, s + k * 0.8, sg * (back - 0.5), yaw=em.PI / 2)
    for _ in range(int(poisson(rng, 3.0 * (st.s_max - st.s_min) / 100.0))):
        s = _u(rng, st.s_min + 5.0, st.s_max - 12.0)
        if _free(st, sg, s, 0.5):
            person, _ = obj.person(rng)
            P.put(person, st.index, s, sg * back, yaw=_u(rng, -em.PI, em.PI))
    return sg * w0, sg * (w1 - 1.0)


def _building(P: Placer, rng, st: Street, side: Side, s0: float, s1: float, r0: float, depth: float, lift: float,
              height: float, colour: np.ndarray, seed: int) -> None:
    """A building over [s0, s1] x [r0, r0 + depth] (|d|), its base sunk below the lowest ground around it."""
    sg = side.sign
    k = float(st.plan.curvature(0.5 * (s0 + s1)))
    length = (s1 - s0) * (1 - k * sg * r0)
    sm, dm = 0.5 * (s0 + s1), sg * (r0 + depth / 2)
    z_ends = st.height(np.array([s0, s1, s0, s1]), np.array([sg * r0, sg * r0, sg * (r0 + depth), sg * (r0 + depth)]))
    z_lo = float(z_ends.min()) + lift - 0.8
    z_hi = float(z_ends.max()) + lift
    floor_h = _u(rng, 2.8, 3.5)
    pitch = _u(rng, 2.0, 3.6)
    win_w = _u(rng, 0.8, max(0.9, pitch - 0.7))
    win_h = _u(rng, 1.1, min(1.8, floor_h - 1.0))
    b = BoxBuilder()
    b.add((-length / 2, -depth / 2, 0.0), (length / 2, depth / 2, z_hi - z_lo + height), raw=RAW_ID["building"],
          material=Material.FACADE, colour=colour, seed=seed, params=(floor_h, pitch, win_w, win_h))
    P.put(b.build(), st.index, sm, dm, z=z_lo)


def _lot_objects(P: Placer, rng, st: Street, side: Side, lot: Lot) -> None:
    """What stands on a lot: a building and its yard, a garden, a parking lot, a plaza, open ground."""
    sg = side.sign
    s_lo = max(lot.s0, st.starts.get((sg, "lots"), st.s_min))
    s0, s1 = s_lo + 0.3, lot.s1 - 0.3
    if s1 - s0 < 3.0 or st.cut(sg, s0, s1, "lots") or s1 > st.s_max - 8.0:
        return
    front, back = side.front, side.back
    sub = np.random.default_rng(lot.seed)
    if lot.kind in ("building", "garden", "open") and sub.random() < 0.5:
        # a fence (or a hedge) between this lot and the one before it, across the lot's depth
        depth = side.lot_depth - 1.5
        edge = obj.fence(sub, length=depth) if sub.random() < 0.7 else obj.hedge(sub, length=depth, width=0.7)
        P.put(edge, st.index, s0 + 0.2, sg * (front + 0.4 + depth / 2), yaw=em.PI / 2, lift=lot.raise_m)
    if lot.kind == "building":
        g0, g1 = _u(sub, 0.0, 1.5), _u(sub, 0.0, 1.5)
        depth = min(_u(sub, 8.0, 16.0), side.lot_depth - lot.yard - 1.0)
        u = sub.random()
        height = float(sub.uniform(3.5, 6.0) if u < 0.15 else sub.uniform(6.0, 12.0) if u < 0.75 else sub.uniform(12.0, 22.0))
        colour = obj.srgb(BUILDING_COLOURS[int(sub.integers(len(BUILDING_COLOURS)))] * sub.uniform(0.88, 1.1))
        if s1 - g1 - (s0 + g0) > 3.0 and depth > 3.0:
            _building(P, sub, st, side, s0 + g0, s1 - g1, front + lot.yard, depth, lot.raise_m, height, colour,
                      int(sub.integers(2**32)))
        if lot.yard >= 1.0:
            if sub.random() < 0.35:
                P.put(obj.hedge(sub, length=s1 - s0 - 0.4, width=min(0.8, lot.yard - 0.2)), st.index, 0.5 * (s0 + s1),
                      sg * (front + 0.1 + min(0.8, lot.yard - 0.2) / 2), lift=lot.raise_m)
            elif sub.random() < 0.6:
                P.put(obj.fence(sub, length=s1 - s0 - 0.4), st.index, 0.5 * (s0 + s1), sg * (front + 0.15),
                      lift=lot.raise_m)
            if lot.yard >= 2.0:
                for _ in range(int(sub.integers(0, 4))):
                    s = _u(sub, s0 + 1.0, s1 - 1.0)
                    P.put(obj.bush(sub, length=_u(sub, 0.8, 2.5), width=min(1.6, lot.yard - 1.0)), st.index, s,
                          sg * (front + lot.yard / 2 + 0.3), lift=lot.raise_m)
            if lot.yard >= 4.0 and sub.random() < 0.4:
                P.put(obj.tree(sub, max_half_width=min(2.4, lot.yard / 2)), st.index, _u(sub, s0 + 2, s1 - 2),
                      sg * (front + lot.yard / 2), lift=lot.raise_m)
    elif lot.kind == "garden":
        if sub.random() < 0.8:
            if sub.random() < 0.5:
                P.put(obj.hedge(sub, length=s1 - s0 - 0.4, width=_u(sub, 0.6, 1.2)), st.index, 0.5 * (s0 + s1),
                      sg * (front + 0.7), lift=lot.raise_m)
            else:
                P.put(obj.fence(sub, length=s1 - s0 - 0.4), st.index, 0.5 * (s0 + s1), sg * (front + 0.2), lift=lot.raise_m)
        for _ in range(int(poisson(sub, (s1 - s0) * side.lot_depth / 14.0))):
            P.put(obj.bush(sub, length=_u(sub, 1.5, 5.0), width=_u(sub, 1.5, 4.5), max_height=2.2),
                  st.index, _u(sub, s0 + 1, s1 - 1), sg * _u(sub, front + 2.5, back - 2.0),
                  lift=lot.raise_m, yaw=_u(sub, -0.5, 0.5))
        for _ in range(int(poisson(sub, (s1 - s0) / 9.0))):
            P.put(obj.tree(sub, max_half_width=3.0), st.index, _u(sub, s0 + 2, s1 - 2),
                  sg * _u(sub, front + 4.0, back - 3.0), lift=lot.raise_m)
        if sub.random() < 0.3:
            P.put(obj.fence(sub, length=s1 - s0), st.index, 0.5 * (s0 + s1), sg * (back - 0.3), lift=lot.raise_m)
    elif lot.kind == "parking_lot":
        rows = [front + 3.0] + ([front + 3.0 + 5.2 + 6.0] if side.lot_depth > 18 else [])
        occupancy = _u(sub, 0.35, 0.9)
        for r in rows:
            s = s0 + 1.5
            while s < s1 - 1.5:
                if sub.random() < occupancy:
                    car, _ = obj.car(sub)
                    P.put(car, st.index, s, sg * r, yaw=em.PI / 2 if sub.random() < 0.5 else -em.PI / 2, lift=lot.raise_m)
                s += 2.6
        edge = obj.hedge(sub, length=s1 - s0, width=0.8) if sub.random() < 0.5 else obj.fence(sub, length=s1 - s0)
        P.put(edge, st.index, 0.5 * (s0 + s1), sg * (back - 0.6), lift=lot.raise_m)
        if sub.random() < 0.5:
            P.put(obj.street_light(sub, arm_left=sg < 0), st.index, _u(sub, s0 + 1, s1 - 1), sg * (front + 0.5),
                  lift=lot.raise_m)
    elif lot.kind == "plaza":
        for _ in range(int(poisson(sub, (s1 - s0) / 8.0)) + 1):
            P.put(obj.tree(sub, max_half_width=2.6), st.index, _u(sub, s0 + 2, s1 - 2),
                  sg * _u(sub, front + 3.0, back - 3.0), lift=lot.raise_m)
        for _ in range(int(poisson(sub, (s1 - s0) / 5.0))):
            P.put(obj.bush(sub, length=_u(sub, 1.0, 3.0), width=_u(sub, 1.0, 2.0), max_height=1.2),
                  st.index, _u(sub, s0 + 1, s1 - 1), sg * _u(sub, front + 2.0, back - 2.0),
                  lift=lot.raise_m)
        for _ in range(int(poisson(sub, (s1 - s0) / 4.0))):
            person, _ = obj.person(sub)
            P.put(person, st.index, _u(sub, s0 + 1, s1 - 1), sg * _u(sub, front + 1.0, back - 1.0),
                  lift=lot.raise_m, yaw=_u(sub, -em.PI, em.PI))
        if sub.random() < 0.5:
            for k in range(int(sub.integers(3, 8))):
                P.put(obj.bollard(sub), st.index, s0 + 1.0 + 1.6 * k, sg * (front + 0.4), lift=lot.raise_m)
        _steps(P, sub, st, side, lot, s0, s1)
    else:  # open ground: shrubs, tall grass, maybe a tree
        for _ in range(int(poisson(sub, (s1 - s0) * side.lot_depth / 16.0))):
            P.put(obj.bush(sub, length=_u(sub, 1.0, 4.0), width=_u(sub, 1.0, 4.0),
                           max_height=_u(sub, 0.4, 1.6)), st.index, _u(sub, s0 + 1, s1 - 1),
                  sg * _u(sub, front + 1.0, back - 1.0), lift=lot.raise_m, yaw=_u(sub, -0.8, 0.8))
        if sub.random() < 0.5:
            P.put(obj.tree(sub, max_half_width=3.0), st.index, _u(sub, s0 + 2, s1 - 2),
                  sg * _u(sub, front + 3.0, back - 3.0), lift=lot.raise_m)


def _steps(P: Placer, rng, st: Street, side: Side, lot: Lot, s0: float, s1: float) -> None:
    """Steps (or, below 0.5 m, a ramp) from the sidewalk onto a raised plaza, in front of its retaining wall."""
    if lot.raise_m < 0.25 or s1 - s0 < 8.0:
        return
    sg = side.sign
    width = _u(rng, 3.0, 6.0)
    sc = _u(rng, s0 + width / 2 + 0.5, s1 - width / 2 - 0.5)
    colour = obj.srgb(np.array([0.6, 0.58, 0.55]) * _u(rng, 0.9, 1.1))
    seed = int(rng.integers(2**32))
    n = max(2, int(np.ceil(lot.raise_m / 0.17)))
    rise = lot.raise_m / n
    b = BoxBuilder()
    for k in range(n - 1):
        b.add((-width / 2, -(k + 1) * 0.32, -0.3), (width / 2, -k * 0.32, (n - 1 - k) * rise), raw=lot.raw,
              material=Material.PAVING, colour=colour, seed=seed, params=(0.35,))
    # the boxes above reach out from the wall (local -y) onto the sidewalk's back strip; mirror for the left side
    steps = b.build()
    yaw = 0.0 if sg > 0 else em.PI
    P.put(steps, st.index, sc, sg * side.front, yaw=yaw)


def _backland(P: Placer, rng, st: Street, side: Side) -> None:
    """Beyond the lots: clumps of trees and bushes and a back row of buildings that closes the view."""
    sg = side.sign
    s_lo = max(st.s_min, st.starts.get((sg, "back"), st.s_min)) + 2.0
    far = BACKLAND_M - 1.0
    if side.back + 4.0 > far:
        return
    for _ in range(int(poisson(rng, (st.s_max - s_lo) / 8.0))):
        s = _u(rng, s_lo, st.s_max - 10.0)
        if st.cut(sg, s - 3, s + 3, "back"):
            continue
        d = sg * _u(rng, side.back + 1.5, far)
        if rng.random() < 0.6:
            P.put(obj.tree(rng, max_half_width=3.2), st.index, s, d)
        else:
            P.put(obj.bush(rng, length=_u(rng, 2.0, 5.0), width=_u(rng, 1.5, 4.0), max_height=2.5),
                  st.index, s, d, yaw=_u(rng, -0.8, 0.8))
    s = s_lo
    while s < st.s_max - 10.0:
        length = _u(rng, 10.0, 26.0)
        u = rng.random()
        if u < 0.5 and not st.cut(sg, s, s + length, "back"):
            r0 = side.back + _u(rng, 3.0, 10.0)
            depth = min(12.0, far - r0)
            if depth > 4.0:
                colour = obj.srgb(BUILDING_COLOURS[int(rng.integers(len(BUILDING_COLOURS)))] * rng.uniform(0.85, 1.05))
                _building(P, rng, st, side, s, min(s + length, st.s_max - 10.0), r0, depth, 0.0,
                          _u(rng, 6.0, 22.0), colour, int(rng.integers(2**32)))
        elif u < 0.85 and not st.cut(sg, s, s + length, "back"):
            # a thicket: shrubs and young trees over the backland's front, sometimes behind a fence
            if rng.random() < 0.35:
                P.put(obj.fence(rng, length=length), st.index, s + length / 2, sg * (side.back + 0.3))
            depth = min(_u(rng, 4.0, 12.0), far - side.back - 1.0)
            a = s
            while a < s + length - 1.0:
                piece = _u(rng, 2.0, 6.0)
                P.put(obj.bush(rng, length=piece, width=depth, max_height=2.4), st.index, a + piece / 2,
                      sg * (side.back + 0.8 + depth / 2), yaw=_u(rng, -0.15, 0.15))
                a += piece * _u(rng, 0.8, 1.1)
        s += length + _u(rng, 0.0, 4.0)


def _median(P: Placer, rng, st: Street) -> None:
    """Hedges and small trees on a central median."""
    half = st.section.median / 2 - 0.2
    s = st.s_min + 6.0
    while s < st.s_max - 12.0:
        length = _u(rng, 3.0, 12.0)
        if rng.random() < 0.65 and not st.cut(-1, s, s + length) and not st.cut(1, s, s + length):
            if rng.random() < 0.7 or half < 0.6:
                P.put(obj.hedge(rng, length=length, width=2 * half), st.index, s + length / 2, 0.0, lift=0.15)
            else:
                P.put(obj.tree(rng, max_half_width=max(0.6, half), min_canopy_base=3.2), st.index, s + length / 2, 0.0,
                      lift=0.15)
        s += length + _u(rng, 2.0, 8.0)


def _end_walls(P: Placer, rng, st: Street, *, far_only: bool) -> None:
    """Rows of buildings across the street at its ends (beyond what any label grid covers)."""
    ends = [st.s_max - 4.0] if far_only else [st.s_min + 4.0, st.s_max - 4.0]
    for s in ends:
        d = -BACKLAND_M
        while d < BACKLAND_M:
            width = _u(rng, 8.0, 20.0)
            b = BoxBuilder()
            colour = obj.srgb(BUILDING_COLOURS[int(rng.integers(len(BUILDING_COLOURS)))])
            b.add((-4.0, -width / 2, 0.0), (4.0, width / 2, _u(rng, 10.0, 24.0)), raw=RAW_ID["building"],
                  material=Material.FACADE, colour=colour, seed=int(rng.integers(2**32)), params=(3.0, 2.8, 1.2, 1.4))
            P.put(b.build(), st.index, s, d + width / 2, z=float(st.profile.z(s)) - 3.0)
            d += width
