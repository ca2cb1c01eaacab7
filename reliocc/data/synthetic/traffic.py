"""The moving parts of a street: traffic in the lanes, bicyclists in bike lanes, people on the sidewalks.

Every actor moves at a constant velocity; all actors of one lane (or walking lane) share its speed,
so they keep their spacing and never run into each other, and no actor shares a lane with the ego
car except a lead vehicle at the ego's own speed.
"""

from __future__ import annotations

import numpy as np

from reliocc.classes import RAW_ID
from reliocc.data.synthetic import objects as obj
from reliocc.data.synthetic.boxes import BoxBuilder, BoxSet
from reliocc.data.synthetic.layout import SIDEWALK_HEIGHT_M, StreetLayout
from reliocc.data.synthetic.world import Actor

__all__ = ["traffic", "pedestrians"]


def _snap(v: float, step: float = 0.2) -> float:
    return float(np.round(v / step) * step)


def _vehicle(rng, x: float, y: float, *, allow_tall: bool = True, rider_p: float = 0.0) -> BoxSet:
    """A car (mostly), van, truck or, with probability ``rider_p``, a motorcyclist, centred at (x, y)."""
    sub = BoxBuilder()
    u = rng.random()
    if rng.random() < rider_p:
        obj.add_motorcycle(sub, rng, _snap(x), _snap(y), 0.0)
        obj.add_person(sub, rng, _snap(x), _snap(y), 1.0)
        built = sub.build()
        return BoxSet(lo=built.lo, hi=built.hi, raw=np.full(len(built), RAW_ID["motorcyclist"], np.uint16),
                      material=built.material, colour=built.colour, seed=built.seed, params=built.params)
    if u < 0.86 or not allow_tall:
        obj.add_car(sub, rng, _snap(x), _snap(y))
    elif u < 0.95:
        obj.add_van(sub, rng, _snap(x), _snap(y))
    else:
        obj.add_truck(sub, rng, _snap(x), _snap(y))
    return sub.build()


def traffic(rng: np.random.Generator, layout: StreetLayout, *, ego_y: float, ego_x0: float, speed: float,
            frames: int) -> list[Actor]:
    """Vehicles in every lane but the ego's (maybe a lead car there at the ego's speed), bicyclists in bike lanes.

    All vehicles of one lane share its speed, so they keep their spacing and never collide.
    """
    actors: list[Actor] = []
    span = (-1.6 * frames, layout.x_max + 1.6 * frames)
    density = float(rng.uniform(0.4, 1.0))
    rider_p = float(rng.uniform(0.03, 0.1))  # share of motorcyclists among the vehicles in the lanes
    for s in (-1, 1):
        for k in range(layout.lanes):
            y = s * (layout.median / 2 + (k + 0.5) * layout.lane_width)
            if abs(y - ego_y) < 0.5:
                if rng.random() < 0.45:
                    lead = ego_x0 + float(rng.uniform(12.0, 30.0))
                    actors.append(Actor(boxes=_vehicle(rng, lead, y, allow_tall=rng.random() < 0.3),
                                        velocity=(speed, 0.0)))
                continue
            v = float(rng.uniform(0.7, 1.4)) * (1 if s < 0 else -1)
            x = span[0] + float(rng.uniform(0, 30))
            while x < span[1]:
                if rng.random() < density:
                    actors.append(Actor(boxes=_vehicle(rng, x, y, rider_p=rider_p), velocity=(v, 0.0)))
                x += float(rng.uniform(16.0, 40.0))
    for s in (-1, 1):
        side = layout.side(s)
        if side.bike_lane <= 0:
            continue
        y = s * (layout.road + side.bike_lane / 2)
        v = float(rng.uniform(0.3, 0.6)) * (1 if s < 0 else -1)
        x = float(rng.uniform(ego_x0 - 20, ego_x0 + 20))
        while x < layout.x_max - 20:
            if rng.random() < 0.4:
                sub = BoxBuilder()
                obj.add_bicycle(sub, rng, _snap(x), _snap(y), 0.0, raw_name="bicyclist")
                obj.add_person(sub, rng, _snap(x), _snap(y), 0.8, raw_name="bicyclist")
                actors.append(Actor(boxes=sub.build(), velocity=(v, 0.0)))
            x += float(rng.uniform(8.0, 30.0))
    return actors


def pedestrians(rng: np.random.Generator, layout: StreetLayout, *, frames: int,
                busy: dict[int, list[tuple[float, float]]]) -> list[Actor]:
    """People walking along the middle of the sidewalks (one speed per walking lane) or standing at its back.

    ``busy`` holds, per side, the x ranges of the sidewalk's back strip taken by parked bicycles.
    """
    actors: list[Actor] = []
    for s in (-1, 1):
        side = layout.side(s)
        kerb = side.r_sidewalk(layout.road)
        walk0, walk1 = kerb + 0.8, kerb + side.sidewalk - (0.6 if side.sidewalk >= 2.2 else 0.0)
        lanes = [walk0 + 0.2] if walk1 - walk0 < 1.0 else [walk0 + 0.2, walk1 - 0.2]
        speeds = [float(rng.uniform(0.08, 0.16)) * (1 if k == 0 else -1) for k in range(len(lanes))]
        placed: list[list[float]] = [[] for _ in lanes]
        count = int(rng.poisson(float(rng.uniform(3.0, 10.0)) * layout.x_max / 100.0))
        travel = 0.16 * frames
        for _ in range(count):
            lane = int(rng.integers(len(lanes)))
            x = _snap(float(rng.uniform(14.0 + travel, layout.x_max - 14.0 - travel)))
            if layout.in_cross(x - travel - 1, x + travel + 1, 0.0) or any(abs(x - q) < 1.2 for q in placed[lane]):
                continue
            placed[lane].append(x)
            sub = BoxBuilder()
            obj.add_person(sub, rng, x, _snap(s * lanes[lane]), SIDEWALK_HEIGHT_M)
            actors.append(Actor(boxes=sub.build(), velocity=(speeds[lane], 0.0)))
        if side.sidewalk >= 2.2:
            for _ in range(int(rng.integers(0, 4))):
                x = _snap(float(rng.uniform(14.0, layout.x_max - 14.0)))
                if layout.in_cross(x - 1, x + 1, 0.0) or any(a - 0.6 < x < b + 0.6 for a, b in busy[s]):
                    continue
                busy[s].append((x - 0.4, x + 0.4))
                sub = BoxBuilder()
                obj.add_person(sub, rng, x, _snap(s * (kerb + side.sidewalk - 0.3)), SIDEWALK_HEIGHT_M)
                actors.append(Actor(boxes=sub.build(), velocity=(0.0, 0.0)))
    return actors
