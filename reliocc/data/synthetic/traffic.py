"""The moving parts of a street: traffic in the lanes, bicyclists in bike lanes, people walking on sidewalks.

Every actor moves along its street at a constant speed; all actors of one lane (or walking lane)
share its speed, so they keep their spacing and never run into each other. The ego's lane holds
at most a lead vehicle, never slower than the ego; a lane the ego changes into holds nothing; the
side street's lane towards the main street holds a queue waiting at the junction.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from reliocc.classes import RAW_ID
from reliocc.data.synthetic import objects as obj
from reliocc.data.synthetic.draws import poisson
from reliocc.data.synthetic.boxes import BoxSet
from reliocc.data.synthetic.layout import Street
from reliocc.data.synthetic.world import Actor

__all__ = ["EgoLanes", "traffic", "pedestrians"]


@dataclass(frozen=True, slots=True, kw_only=True)
class EgoLanes:
    """Where the ego drives: (street, lane centre d) of its lanes, the s range it covers, its top speed (m/frame)."""

    lanes: tuple[tuple[int, float], ...]
    empty: tuple[tuple[int, float], ...]
    s_start: float
    v_max: float


def _vehicle(rng: np.random.Generator, *, allow_tall: bool = True, rider_p: float = 0.0) -> BoxSet:
    """A car (mostly), a van or bus, a truck or, with probability ``rider_p``, a motorcyclist."""
    if rng.random() < rider_p:
        bike, _ = obj.motorcycle(rng)
        rider, _ = obj.person(rng, z0=0.7)
        return BoxSet.concat([bike, rider]).with_raw(RAW_ID["motorcyclist"])
    u = rng.random()
    if u < 0.84 or not allow_tall:
        return obj.car(rng)[0]
    if u < 0.94:
        return obj.van(rng)[0]
    return obj.truck(rng)[0]


def traffic(rng: np.random.Generator, streets: tuple[Street, ...], *, ego: EgoLanes, frames: int,
            junction_s: dict[int, float]) -> list[Actor]:
    """Vehicles in the lanes of every street (a lead car in the ego's lane), bicyclists in bike lanes.

    ``junction_s``: per side street, the s where it leaves the main street (its queue waits there).
    """
    actors: list[Actor] = []
    density = float(rng.uniform(0.3, 0.9))
    rider_p = float(rng.uniform(0.03, 0.1))
    for street in streets:
        lo, hi = street.s_min, street.s_max
        for d, direction in street.section.lanes:
            key = (street.index, d)
            if key in ego.empty:
                continue
            if key in ego.lanes:
                if key == ego.lanes[0] and rng.random() < 0.45:
                    s0 = ego.s_start + float(rng.uniform(12.0, 30.0))
                    speed = ego.v_max + float(rng.uniform(0.02, 0.3))
                    actors.append(Actor(boxes=_vehicle(rng, allow_tall=rng.random() < 0.3), street=street.index,
                                        d=d, s0=s0, speed=speed, facing=1))
                continue
            if street.index in junction_s and direction < 0:
                # a queue waiting to enter the main street
                s = junction_s[street.index] + float(rng.uniform(3.0, 6.0))
                for _ in range(int(rng.integers(0, 4))):
                    boxes = _vehicle(rng, rider_p=rider_p)
                    actors.append(Actor(boxes=boxes, street=street.index, d=d, s0=s + 2.6, speed=0.0, facing=-1))
                    s += float(rng.uniform(6.5, 9.0))
                continue
            v = float(rng.uniform(0.6, 1.4)) * direction
            start = lo - abs(v) * frames if direction > 0 else lo
            stop = hi if direction > 0 else hi + abs(v) * frames
            if street.index in junction_s:
                start = max(start, junction_s[street.index] + 25.0)
            s = start + float(rng.uniform(0, 20))
            while s < stop:
                if rng.random() < density:
                    actors.append(Actor(boxes=_vehicle(rng, rider_p=rider_p), street=street.index, d=d, s0=s, speed=v,
                                        facing=direction))
                s += float(rng.uniform(14.0, 40.0))
        for side in street.section.sides:
            if side.bike <= 0:
                continue
            d = side.sign * (side.road - 0.2 - side.bike / 2)
            direction = -side.sign
            v = float(rng.uniform(0.3, 0.6)) * direction
            s = lo + float(rng.uniform(0, 20))
            while s < hi:
                if rng.random() < 0.35:
                    bike, _ = obj.bicycle(rng, raw_name="bicyclist")
                    rider, _ = obj.person(rng, raw_name="bicyclist", z0=0.75)
                    actors.append(Actor(boxes=BoxSet.concat([bike, rider]), street=street.index, d=d, s0=s, speed=v,
                                        facing=direction))
                s += float(rng.uniform(8.0, 30.0))
    return actors


def pedestrians(rng: np.random.Generator, streets: tuple[Street, ...], *, frames: int, lanes: dict) -> list[Actor]:
    """People walking along the sidewalks: ``lanes[(street, sign)]`` = the free walking band (d0, d1), or absent."""
    actors: list[Actor] = []
    for street in streets:
        for side in street.section.sides:
            band = lanes.get((street.index, side.sign))
            if band is None:
                continue
            d0, d1 = band
            walk_lanes = [0.5 * (d0 + d1)] if abs(d1 - d0) < 1.0 else [d0 + 0.25 * side.sign, d1 - 0.25 * side.sign]
            speeds = [float(rng.uniform(0.08, 0.16)) * (1 if k == 0 else -1) for k in range(len(walk_lanes))]
            placed: list[list[float]] = [[] for _ in walk_lanes]
            length = street.s_max - street.s_min
            count = int(poisson(rng, float(rng.uniform(3.0, 12.0)) * length / 100.0))
            travel = 0.16 * frames
            for _ in range(count):
                lane = int(rng.integers(len(walk_lanes)))
                s = float(rng.uniform(street.s_min + 10 + travel, street.s_max - 10 - travel))
                if street.cut(side.sign, s - travel - 2, s + travel + 2) or any(abs(s - q) < 1.2 for q in placed[lane]):
                    continue
                start = street.starts.get((side.sign, "walk"))
                if start is not None and s - travel < start + 3:
                    continue
                placed[lane].append(s)
                boxes, _ = obj.person(rng)
                v = speeds[lane]
                actors.append(Actor(boxes=boxes, street=street.index, d=walk_lanes[lane], s0=s, speed=v,
                                    facing=1 if v >= 0 else -1, on_walk=True))
    return actors
