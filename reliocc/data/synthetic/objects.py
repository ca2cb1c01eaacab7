"""Street objects as a few lattice boxes each: vehicles, people, bicycles, trees, poles, signs, fences.

Each constructor draws its own variation (size, colour) from the generator it is given and adds
boxes to a ``BoxBuilder`` at a position in metres (x forward along the street, y left, z up from
the road surface). Parts of one object share one texture seed. Heights are metres above ``z0``.
"""

from __future__ import annotations

import numpy as np

from reliocc.classes import RAW_ID
from reliocc.data.synthetic.boxes import BoxBuilder
from reliocc.data.synthetic.textures import Material

__all__ = [
    "srgb", "add_car", "add_van", "add_truck", "add_motorcycle", "add_bicycle", "add_person", "add_tree",
    "add_street_light", "add_sign", "add_fence", "add_hedge", "CAR_COLOURS",
]

CAR_COLOURS = np.array([
    [0.92, 0.92, 0.92], [0.08, 0.08, 0.09], [0.62, 0.63, 0.66], [0.38, 0.39, 0.41], [0.60, 0.08, 0.07],
    [0.10, 0.20, 0.50], [0.12, 0.28, 0.18], [0.80, 0.76, 0.66], [0.45, 0.30, 0.18], [0.85, 0.55, 0.10],
])
CLOTH_COLOURS = np.array([
    [0.10, 0.12, 0.25], [0.08, 0.08, 0.08], [0.45, 0.45, 0.48], [0.70, 0.62, 0.48], [0.65, 0.10, 0.12],
    [0.15, 0.35, 0.20], [0.85, 0.85, 0.80], [0.30, 0.20, 0.40], [0.90, 0.60, 0.10], [0.20, 0.40, 0.70],
])
SKIN_COLOURS = np.array([[0.88, 0.70, 0.58], [0.72, 0.52, 0.38], [0.45, 0.30, 0.20], [0.95, 0.80, 0.68]])
SIGN_COLOURS = np.array([[0.08, 0.22, 0.62], [0.72, 0.08, 0.08], [0.85, 0.70, 0.08], [0.85, 0.85, 0.85]])


def srgb(colour: np.ndarray | tuple[float, float, float]) -> np.ndarray:
    """sRGB-ish display colour -> linear albedo (gamma 2.2)."""
    return np.clip(np.asarray(colour, dtype=np.float64), 0, 1) ** 2.2


def _vary(rng: np.random.Generator, colour: np.ndarray, amount: float = 0.08) -> np.ndarray:
    return srgb(np.clip(colour * (1 + rng.uniform(-amount, amount, 3)) + rng.uniform(-amount, amount) * 0.3, 0, 1))


def _seed(rng: np.random.Generator) -> int:
    return int(rng.integers(0, 2**32))


def _pick(rng: np.random.Generator, table: np.ndarray) -> np.ndarray:
    return table[int(rng.integers(len(table)))]


def _wheels(b: BoxBuilder, x0: float, x1: float, y0: float, y1: float, z0: float, *, raw: int, seed: int,
            size: float = 0.6, height: float = 0.4) -> None:
    tyre = srgb((0.06, 0.06, 0.06))
    for xc in (x0 + 0.15 * (x1 - x0), x0 + 0.85 * (x1 - x0)):
        for ya, yb in ((y0, y0 + 0.2), (y1 - 0.2, y1)):
            b.add((xc - size / 2, ya, z0), (xc + size / 2, yb, z0 + height), raw=raw, material=Material.TYRE,
                  colour=tyre, seed=seed)


def add_car(b: BoxBuilder, rng: np.random.Generator, x: float, y: float, z0: float = 0.0, *,
            along_y: bool = False) -> tuple[float, float]:
    """A car centred at (x, y): wheels, body and cabin. Returns its (length, width) in metres."""
    length = float(rng.choice([3.8, 4.0, 4.2, 4.4, 4.6, 4.8]))
    width = float(rng.choice([1.6, 1.8, 1.8]))
    cabin_h = float(rng.choice([0.4, 0.6, 0.6]))
    colour = _vary(rng, _pick(rng, CAR_COLOURS), 0.06)
    seed = _seed(rng)
    raw = RAW_ID["car"]
    cab_len = float(np.round(length * rng.uniform(0.45, 0.6) / 0.2) * 0.2)
    cab_off = float(np.round(length * rng.uniform(0.15, 0.3) / 0.2) * 0.2) * (1 if rng.random() < 0.5 else -1)
    _add_oriented(b, x, y, along_y, [
        ((-length / 2, -width / 2, z0 + 0.4), (length / 2, width / 2, z0 + 1.0), Material.PAINT, colour),
        ((-cab_len / 2 + cab_off / 2, -width / 2 + 0.2, z0 + 1.0),
         (cab_len / 2 + cab_off / 2, width / 2 - 0.2, z0 + 1.0 + cabin_h), Material.CABIN, colour),
    ], raw=raw, seed=seed)
    _oriented_wheels(b, x, y, along_y, length, width, z0, raw=raw, seed=seed)
    return length, width


def add_van(b: BoxBuilder, rng: np.random.Generator, x: float, y: float, z0: float = 0.0, *,
            along_y: bool = False, raw_name: str = "other-vehicle") -> tuple[float, float]:
    """A van or bus (one tall body with a glass band). Returns (length, width)."""
    bus = rng.random() < 0.3
    length = float(rng.choice([9.0, 10.0, 11.0, 12.0])) if bus else float(rng.choice([4.8, 5.2, 5.6, 6.0]))
    width = 2.4 if bus else float(rng.choice([1.8, 2.0]))
    height = float(rng.choice([2.8, 3.0])) if bus else float(rng.choice([2.0, 2.2, 2.4]))
    colour = _vary(rng, _pick(rng, CAR_COLOURS), 0.06)
    seed = _seed(rng)
    raw = RAW_ID[raw_name]
    _add_oriented(b, x, y, along_y, [
        ((-length / 2, -width / 2, z0 + 0.4), (length / 2, width / 2, z0 + height - 0.6), Material.PAINT, colour),
        ((-length / 2, -width / 2, z0 + height - 0.6), (length / 2, width / 2, z0 + height), Material.CABIN, colour),
    ], raw=raw, seed=seed)
    _oriented_wheels(b, x, y, along_y, length, width, z0, raw=raw, seed=seed)
    return length, width


def add_truck(b: BoxBuilder, rng: np.random.Generator, x: float, y: float, z0: float = 0.0, *,
              along_y: bool = False) -> tuple[float, float]:
    """A truck: cab at the front, a taller cargo box behind. Returns (length, width)."""
    cargo_len = float(rng.choice([5.0, 6.0, 7.0, 8.0]))
    cab_len = 2.0
    length = cargo_len + cab_len + 0.2
    width = float(rng.choice([2.2, 2.4]))
    cargo_h = float(rng.choice([3.0, 3.2, 3.6]))
    cab_colour = _vary(rng, _pick(rng, CAR_COLOURS), 0.06)
    cargo_colour = _vary(rng, np.array([0.85, 0.85, 0.83]) if rng.random() < 0.5 else _pick(rng, CAR_COLOURS), 0.08)
    seed = _seed(rng)
    raw = RAW_ID["truck"]
    front = 1 if rng.random() < 0.5 else -1
    cab_x0, cab_x1 = (length / 2 - cab_len, length / 2) if front > 0 else (-length / 2, -length / 2 + cab_len)
    cg_x0, cg_x1 = (-length / 2, length / 2 - cab_len - 0.2) if front > 0 else (-length / 2 + cab_len + 0.2, length / 2)
    _add_oriented(b, x, y, along_y, [
        ((cab_x0, -width / 2, z0 + 0.6), (cab_x1, width / 2, z0 + 2.0), Material.PAINT, cab_colour),
        ((cab_x0, -width / 2 + 0.2, z0 + 2.0), (cab_x1, width / 2 - 0.2, z0 + 2.8), Material.CABIN, cab_colour),
        ((cg_x0, -width / 2, z0 + 0.8), (cg_x1, width / 2, z0 + cargo_h), Material.CARGO, cargo_colour),
    ], raw=raw, seed=seed)
    _oriented_wheels(b, x, y, along_y, length, width, z0, raw=raw, seed=seed, height=0.6, size=0.8)
    return length, width


def add_motorcycle(b: BoxBuilder, rng: np.random.Generator, x: float, y: float, z0: float = 0.0) -> tuple[float, float]:
    """A parked motorcycle along x. Returns (length, width)."""
    colour = _vary(rng, _pick(rng, CAR_COLOURS), 0.1)
    seed = _seed(rng)
    raw = RAW_ID["motorcycle"]
    tyre = srgb((0.05, 0.05, 0.05))
    b.add((x - 1.0, y - 0.2, z0), (x - 0.4, y + 0.2, z0 + 0.6), raw=raw, material=Material.TYRE, colour=tyre, seed=seed)
    b.add((x + 0.4, y - 0.2, z0), (x + 1.0, y + 0.2, z0 + 0.6), raw=raw, material=Material.TYRE, colour=tyre, seed=seed)
    b.add((x - 0.4, y - 0.2, z0 + 0.2), (x + 0.4, y + 0.2, z0 + 1.0), raw=raw, material=Material.PAINT, colour=colour, seed=seed)
    b.add((x + 0.6, y - 0.4, z0 + 1.0), (x + 0.8, y + 0.4, z0 + 1.2), raw=raw, material=Material.METAL,
          colour=srgb((0.3, 0.3, 0.3)), seed=seed)
    return 2.0, 0.8


def add_bicycle(b: BoxBuilder, rng: np.random.Generator, x: float, y: float, z0: float = 0.0, *,
                raw_name: str = "bicycle") -> None:
    """A bicycle along x centred at (x, y): two wheels, a top tube and a handlebar, 0.2 m thick."""
    colour = _vary(rng, _pick(rng, CAR_COLOURS), 0.1)
    seed = _seed(rng)
    raw = RAW_ID[raw_name]
    dark = srgb((0.07, 0.07, 0.07))
    b.add((x - 0.8, y - 0.1, z0), (x - 0.2, y + 0.1, z0 + 0.6), raw=raw, material=Material.TYRE, colour=dark, seed=seed)
    b.add((x + 0.2, y - 0.1, z0), (x + 0.8, y + 0.1, z0 + 0.6), raw=raw, material=Material.TYRE, colour=dark, seed=seed)
    b.add((x - 0.2, y - 0.1, z0 + 0.4), (x + 0.2, y + 0.1, z0 + 0.8), raw=raw, material=Material.METAL, colour=colour, seed=seed)
    b.add((x + 0.4, y - 0.3, z0 + 0.8), (x + 0.6, y + 0.3, z0 + 1.0), raw=raw, material=Material.METAL, colour=colour, seed=seed)


def add_person(b: BoxBuilder, rng: np.random.Generator, x: float, y: float, z0: float = 0.0, *,
               raw_name: str = "person") -> None:
    """A standing person at (x, y): legs, torso, head (about 1.6-1.8 m)."""
    raw = RAW_ID[raw_name]
    seed = _seed(rng)
    legs = float(rng.choice([0.6, 0.8, 0.8]))
    pants = _vary(rng, _pick(rng, CLOTH_COLOURS))
    shirt = _vary(rng, _pick(rng, CLOTH_COLOURS))
    skin = _vary(rng, _pick(rng, SKIN_COLOURS), 0.04)
    b.add((x - 0.1, y - 0.2, z0), (x + 0.1, y + 0.2, z0 + legs), raw=raw, material=Material.CLOTH, colour=pants, seed=seed)
    b.add((x - 0.2, y - 0.2, z0 + legs), (x + 0.2, y + 0.2, z0 + legs + 0.6), raw=raw, material=Material.CLOTH,
          colour=shirt, seed=seed)
    b.add((x - 0.1, y - 0.1, z0 + legs + 0.6), (x + 0.1, y + 0.1, z0 + legs + 1.0), raw=raw, material=Material.SKIN,
          colour=skin, seed=seed)


def add_tree(b: BoxBuilder, rng: np.random.Generator, x: float, y: float, z0: float = 0.0, *,
             max_half_width: float = 2.6, min_canopy_base: float = 1.6) -> None:
    """A tree: a square trunk and a canopy of three stacked boxes of different widths."""
    seed = _seed(rng)
    trunk_w = 0.2 if rng.random() < 0.6 else 0.4
    trunk_h = max(min_canopy_base, float(rng.choice([1.6, 2.0, 2.4, 2.8, 3.2])))
    half = min(max_half_width, float(rng.choice([1.2, 1.4, 1.6, 1.8, 2.0, 2.4])))
    mid_h = float(rng.choice([1.2, 1.6, 2.0, 2.4]))
    leaves = _vary(rng, np.array([0.22, 0.38, 0.15]) * rng.uniform(0.8, 1.2), 0.12)
    bark = _vary(rng, np.array([0.32, 0.24, 0.16]), 0.1)
    b.add((x - trunk_w / 2, y - trunk_w / 2, z0), (x + trunk_w / 2, y + trunk_w / 2, z0 + trunk_h),
          raw=RAW_ID["trunk"], material=Material.BARK, colour=bark, seed=seed)
    veg = RAW_ID["vegetation"]
    z = z0 + trunk_h
    dx, dy = (float(v) for v in rng.choice([-0.2, 0.0, 0.2], 2))
    for scale, height in ((0.7, 0.6), (1.0, mid_h), (0.6, float(rng.choice([0.6, 0.8, 1.0])))):
        hw = max(0.4, np.round(half * scale / 0.2) * 0.2)
        b.add((x - hw + dx, y - hw + dy, z), (x + hw + dx, y + hw + dy, z + height), raw=veg, material=Material.LEAVES,
              colour=leaves, seed=seed)
        z += height
        dx, dy = -dx, dy


def add_street_light(b: BoxBuilder, rng: np.random.Generator, x: float, y: float, z0: float, *,
                     towards_road: float) -> None:
    """A street light: pole, arm over the road (sign of ``towards_road`` = direction of y), lamp head."""
    seed = _seed(rng)
    height = float(rng.choice([5.6, 6.4, 7.2, 8.0]))
    arm = float(rng.choice([1.2, 1.6, 2.0]))
    grey = _vary(rng, np.array([0.45, 0.46, 0.48]), 0.1)
    raw = RAW_ID["pole"]
    b.add((x - 0.1, y - 0.1, z0), (x + 0.1, y + 0.1, z0 + height), raw=raw, material=Material.METAL, colour=grey, seed=seed)
    ya, yb = sorted((y + 0.1 * towards_road, y + (0.1 + arm) * towards_road))
    b.add((x - 0.1, ya, z0 + height - 0.2), (x + 0.1, yb, z0 + height), raw=raw, material=Material.METAL, colour=grey, seed=seed)
    tip = y + (arm - 0.1) * towards_road
    b.add((x - 0.3, tip - 0.2, z0 + height - 0.4), (x + 0.3, tip + 0.2, z0 + height - 0.2), raw=raw,
          material=Material.METAL, colour=srgb((0.85, 0.85, 0.75)), seed=seed)


def add_sign(b: BoxBuilder, rng: np.random.Generator, x: float, y: float, z0: float, *, facing: int) -> None:
    """A traffic sign on its own pole; the plate's face points along ``facing`` (+1 / -1 in x)."""
    seed = _seed(rng)
    height = float(rng.choice([2.2, 2.4, 2.6, 3.0]))
    size = float(rng.choice([0.6, 0.8]))
    colour = _vary(rng, _pick(rng, SIGN_COLOURS), 0.05)
    grey = _vary(rng, np.array([0.50, 0.50, 0.52]), 0.1)
    b.add((x - 0.1, y - 0.1, z0), (x + 0.1, y + 0.1, z0 + height), raw=RAW_ID["pole"], material=Material.METAL,
          colour=grey, seed=seed)
    px0, px1 = (x + 0.1, x + 0.3) if facing > 0 else (x - 0.3, x - 0.1)
    zc = z0 + height + size / 2 - 0.2
    b.add((px0, y - size / 2, zc - size / 2), (px1, y + size / 2, zc + size / 2), raw=RAW_ID["traffic-sign"],
          material=Material.SIGN, colour=colour, seed=seed, params=(y, zc, size))


def add_fence(b: BoxBuilder, rng: np.random.Generator, x0: float, x1: float, y0: float, y1: float, z0: float) -> None:
    """A fence panel 0.2 m thick along the longer side of the rectangle (x0..x1, y0..y1)."""
    seed = _seed(rng)
    height = float(rng.choice([1.0, 1.2, 1.4, 1.8, 2.0]))
    wood = rng.random() < 0.5
    colour = _vary(rng, np.array([0.45, 0.32, 0.20]) if wood else np.array([0.35, 0.37, 0.36]), 0.12)
    b.add((x0, y0, z0), (x1, y1, z0 + height), raw=RAW_ID["fence"], material=Material.FENCE, colour=colour, seed=seed)


def add_hedge(b: BoxBuilder, rng: np.random.Generator, x0: float, x1: float, y0: float, y1: float, z0: float) -> None:
    """A hedge (vegetation) on the rectangle, 0.6 to 1.6 m tall."""
    seed = _seed(rng)
    height = float(rng.choice([0.6, 0.8, 1.0, 1.2, 1.6]))
    colour = _vary(rng, np.array([0.18, 0.32, 0.12]), 0.15)
    b.add((x0, y0, z0), (x1, y1, z0 + height), raw=RAW_ID["vegetation"], material=Material.LEAVES, colour=colour, seed=seed)


def _add_oriented(b: BoxBuilder, x: float, y: float, along_y: bool, parts, *, raw: int, seed: int) -> None:
    for lo, hi, material, colour in parts:
        if along_y:
            lo, hi = (lo[1], lo[0], lo[2]), (hi[1], hi[0], hi[2])
        b.add((x + lo[0], y + lo[1], lo[2]), (x + hi[0], y + hi[1], hi[2]), raw=raw, material=material,
              colour=colour, seed=seed)


def _oriented_wheels(b: BoxBuilder, x: float, y: float, along_y: bool, length: float, width: float, z0: float, *,
                     raw: int, seed: int, height: float = 0.4, size: float = 0.6) -> None:
    if not along_y:
        _wheels(b, x - length / 2, x + length / 2, y - width / 2, y + width / 2, z0, raw=raw, seed=seed,
                height=height, size=size)
        return
    tyre = srgb((0.06, 0.06, 0.06))
    for yc in (y - 0.35 * length, y + 0.35 * length):
        for xa, xb in ((x - width / 2, x - width / 2 + 0.2), (x + width / 2 - 0.2, x + width / 2)):
            b.add((xa, yc - size / 2, z0), (xb, yc + size / 2, z0 + height), raw=raw, material=Material.TYRE,
                  colour=tyre, seed=seed)
