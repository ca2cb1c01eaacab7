"""Street objects as a few boxes each, built in their own frame: vehicles, people, bicycles, plants, poles, signs.

Each constructor draws its own variation (size, colour) from the generator it is given and returns
a ``BoxSet`` in the object's frame: x forward (along its length), y left, z up, the origin at the
centre of its footprint on the ground. ``BoxSet.placed`` puts it on the street. Parts of one object
share one texture seed.
"""

from __future__ import annotations

import numpy as np

from reliocc.classes import RAW_ID
from reliocc.data.synthetic import exactmath as em
from reliocc.data.synthetic.boxes import BoxBuilder, BoxSet
from reliocc.data.synthetic.textures import Material

__all__ = [
    "srgb", "car", "van", "truck", "motorcycle", "bicycle", "person", "tree", "bush", "street_light", "sign",
    "fence", "hedge", "bollard", "CAR_COLOURS", "Footprint",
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
Footprint = tuple[float, float]
"""(length along x, width along y) of an object, metres."""


def srgb(colour) -> np.ndarray:
    """sRGB-ish display colour -> linear albedo (gamma 2.2)."""
    return em.power(np.clip(np.asarray(colour, dtype=np.float64), 0, 1), 2.2)


def _vary(rng: np.random.Generator, colour: np.ndarray, amount: float = 0.08) -> np.ndarray:
    return srgb(np.clip(colour * (1 + rng.uniform(-amount, amount, 3)) + rng.uniform(-amount, amount) * 0.3, 0, 1))


def _seed(rng: np.random.Generator) -> int:
    return int(rng.integers(0, 2**32))


def _pick(rng: np.random.Generator, table: np.ndarray) -> np.ndarray:
    return table[int(rng.integers(len(table)))]


def _choice(rng: np.random.Generator, values) -> float:
    return float(values[int(rng.integers(len(values)))])


def _wheels(b: BoxBuilder, length: float, width: float, *, raw: int, seed: int, size: float = 0.6,
            height: float = 0.4) -> None:
    tyre = srgb((0.06, 0.06, 0.06))
    for xc in (-0.35 * length, 0.35 * length):
        for ya, yb in ((-width / 2, -width / 2 + 0.2), (width / 2 - 0.2, width / 2)):
            b.add((xc - size / 2, ya, 0.0), (xc + size / 2, yb, height), raw=raw, material=Material.TYRE,
                  colour=tyre, seed=seed)


def car(rng: np.random.Generator) -> tuple[BoxSet, Footprint]:
    """A car: wheels, body and cabin; returns it and its (length, width)."""
    b = BoxBuilder()
    length = _choice(rng, [3.8, 4.0, 4.2, 4.4, 4.6, 4.8])
    width = _choice(rng, [1.6, 1.7, 1.8, 1.8])
    cabin_h = _choice(rng, [0.45, 0.55, 0.6])
    body_h = _choice(rng, [0.55, 0.6, 0.65])
    colour = _vary(rng, _pick(rng, CAR_COLOURS), 0.06)
    seed = _seed(rng)
    raw = RAW_ID["car"]
    cab_len = length * float(rng.uniform(0.45, 0.6))
    cab_off = length * float(rng.uniform(0.0, 0.15)) * (1 if rng.random() < 0.5 else -1)
    b.add((-length / 2, -width / 2, 0.35), (length / 2, width / 2, 0.35 + body_h), raw=raw, material=Material.PAINT,
          colour=colour, seed=seed)
    b.add((-cab_len / 2 + cab_off, -width / 2 + 0.12, 0.35 + body_h), (cab_len / 2 + cab_off, width / 2 - 0.12,
          0.35 + body_h + cabin_h), raw=raw, material=Material.CABIN, colour=colour, seed=seed)
    _wheels(b, length, width, raw=raw, seed=seed, height=0.4)
    return b.build(), (length, width)


def van(rng: np.random.Generator, *, raw_name: str = "other-vehicle") -> tuple[BoxSet, Footprint]:
    """A van or a bus (one tall body with a glass band)."""
    b = BoxBuilder()
    bus = rng.random() < 0.3
    length = _choice(rng, [9.0, 10.0, 11.0, 12.0]) if bus else _choice(rng, [4.8, 5.2, 5.6, 6.0])
    width = 2.5 if bus else _choice(rng, [1.8, 2.0])
    height = _choice(rng, [2.8, 3.1]) if bus else _choice(rng, [2.0, 2.2, 2.4])
    colour = _vary(rng, _pick(rng, CAR_COLOURS), 0.06)
    seed = _seed(rng)
    raw = RAW_ID[raw_name]
    b.add((-length / 2, -width / 2, 0.4), (length / 2, width / 2, height - 0.6), raw=raw, material=Material.PAINT,
          colour=colour, seed=seed)
    b.add((-length / 2, -width / 2, height - 0.6), (length / 2, width / 2, height), raw=raw, material=Material.CABIN,
          colour=colour, seed=seed)
    _wheels(b, length, width, raw=raw, seed=seed)
    return b.build(), (length, width)


def truck(rng: np.random.Generator) -> tuple[BoxSet, Footprint]:
    """A truck: cab at the front (+x), a taller cargo box behind."""
    b = BoxBuilder()
    cargo_len = _choice(rng, [5.0, 6.0, 7.0, 8.0])
    cab_len = 2.0
    length = cargo_len + cab_len + 0.2
    width = _choice(rng, [2.3, 2.5])
    cargo_h = _choice(rng, [3.0, 3.3, 3.6])
    cab_colour = _vary(rng, _pick(rng, CAR_COLOURS), 0.06)
    cargo_colour = _vary(rng, np.array([0.85, 0.85, 0.83]) if rng.random() < 0.5 else _pick(rng, CAR_COLOURS), 0.08)
    seed = _seed(rng)
    raw = RAW_ID["truck"]
    x0 = -length / 2
    b.add((length / 2 - cab_len, -width / 2, 0.6), (length / 2, width / 2, 2.0), raw=raw, material=Material.PAINT,
          colour=cab_colour, seed=seed)
    b.add((length / 2 - cab_len, -width / 2 + 0.15, 2.0), (length / 2, width / 2 - 0.15, 2.8), raw=raw,
          material=Material.CABIN, colour=cab_colour, seed=seed)
    b.add((x0, -width / 2, 0.8), (x0 + cargo_len, width / 2, cargo_h), raw=raw, material=Material.CARGO,
          colour=cargo_colour, seed=seed)
    _wheels(b, length, width, raw=raw, seed=seed, height=0.6, size=0.8)
    return b.build(), (length, width)


def motorcycle(rng: np.random.Generator, *, raw_name: str = "motorcycle") -> tuple[BoxSet, Footprint]:
    """A motorcycle along x."""
    b = BoxBuilder()
    colour = _vary(rng, _pick(rng, CAR_COLOURS), 0.1)
    seed = _seed(rng)
    raw = RAW_ID[raw_name]
    tyre = srgb((0.05, 0.05, 0.05))
    b.add((-1.0, -0.15, 0.0), (-0.4, 0.15, 0.6), raw=raw, material=Material.TYRE, colour=tyre, seed=seed)
    b.add((0.4, -0.15, 0.0), (1.0, 0.15, 0.6), raw=raw, material=Material.TYRE, colour=tyre, seed=seed)
    b.add((-0.5, -0.2, 0.3), (0.5, 0.2, 0.95), raw=raw, material=Material.PAINT, colour=colour, seed=seed)
    b.add((0.55, -0.4, 0.95), (0.7, 0.4, 1.1), raw=raw, material=Material.METAL, colour=srgb((0.3, 0.3, 0.3)), seed=seed)
    return b.build(), (2.0, 0.8)


def bicycle(rng: np.random.Generator, *, raw_name: str = "bicycle") -> tuple[BoxSet, Footprint]:
    """A bicycle along x: two wheels, a frame and a handlebar, 0.1-0.5 m thick."""
    b = BoxBuilder()
    colour = _vary(rng, _pick(rng, CAR_COLOURS), 0.1)
    seed = _seed(rng)
    raw = RAW_ID[raw_name]
    dark = srgb((0.07, 0.07, 0.07))
    b.add((-0.85, -0.05, 0.0), (-0.2, 0.05, 0.65), raw=raw, material=Material.TYRE, colour=dark, seed=seed)
    b.add((0.2, -0.05, 0.0), (0.85, 0.05, 0.65), raw=raw, material=Material.TYRE, colour=dark, seed=seed)
    b.add((-0.25, -0.06, 0.4), (0.3, 0.06, 0.85), raw=raw, material=Material.METAL, colour=colour, seed=seed)
    b.add((0.45, -0.28, 0.9), (0.55, 0.28, 1.0), raw=raw, material=Material.METAL, colour=colour, seed=seed)
    return b.build(), (1.7, 0.56)


def person(rng: np.random.Generator, *, raw_name: str = "person", z0: float = 0.0) -> tuple[BoxSet, Footprint]:
    """A standing person: legs, torso, head (1.5-1.9 m); ``z0`` lifts it (a rider on a saddle)."""
    b = BoxBuilder()
    raw = RAW_ID[raw_name]
    seed = _seed(rng)
    scale = float(rng.uniform(0.85, 1.05))
    legs = 0.85 * scale
    torso = 0.6 * scale
    pants = _vary(rng, _pick(rng, CLOTH_COLOURS))
    shirt = _vary(rng, _pick(rng, CLOTH_COLOURS))
    skin = _vary(rng, _pick(rng, SKIN_COLOURS), 0.04)
    b.add((-0.12, -0.18, z0), (0.12, 0.18, z0 + legs), raw=raw, material=Material.CLOTH, colour=pants, seed=seed)
    b.add((-0.15, -0.24, z0 + legs), (0.15, 0.24, z0 + legs + torso), raw=raw, material=Material.CLOTH, colour=shirt,
          seed=seed)
    b.add((-0.11, -0.1, z0 + legs + torso), (0.11, 0.1, z0 + legs + torso + 0.3 * scale), raw=raw,
          material=Material.SKIN, colour=skin, seed=seed)
    return b.build(), (0.3, 0.5)


def tree(rng: np.random.Generator, *, max_half_width: float = 3.0, min_canopy_base: float = 2.2) -> BoxSet:
    """A tree: a trunk and a canopy of three to four stacked boxes of different widths, offset and turned."""
    b = BoxBuilder()
    seed = _seed(rng)
    trunk_w = _choice(rng, [0.2, 0.25, 0.3, 0.4, 0.5])
    trunk_h = max(min_canopy_base, _choice(rng, [1.8, 2.2, 2.6, 3.0, 3.6]))
    half = min(max_half_width, _choice(rng, [1.2, 1.6, 2.0, 2.4, 2.8, 3.2]))
    leaves = _vary(rng, np.array([0.22, 0.38, 0.15]) * rng.uniform(0.75, 1.2), 0.12)
    bark = _vary(rng, np.array([0.32, 0.24, 0.16]), 0.1)
    b.add((-trunk_w / 2, -trunk_w / 2, 0.0), (trunk_w / 2, trunk_w / 2, trunk_h + 0.4), raw=RAW_ID["trunk"],
          material=Material.BARK, colour=bark, seed=seed)
    z = trunk_h
    layers = [(0.7, float(rng.uniform(0.5, 0.9))), (1.0, float(rng.uniform(1.2, 2.6))), (0.65, float(rng.uniform(0.6, 1.4)))]
    if rng.random() < 0.35:
        layers.append((0.35, float(rng.uniform(0.4, 0.9))))
    for scale, height in layers:
        hx = max(0.4, half * scale * float(rng.uniform(0.85, 1.15)))
        hy = max(0.4, half * scale * float(rng.uniform(0.85, 1.15)))
        dx, dy = (float(v) for v in rng.uniform(-0.25, 0.25, 2) * half)
        b.add((dx - hx, dy - hy, z), (dx + hx, dy + hy, z + height), raw=RAW_ID["vegetation"], material=Material.LEAVES,
              colour=leaves, seed=seed)
        z += height
    return b.build()


def bush(rng: np.random.Generator, *, length: float, width: float, max_height: float = 1.8) -> BoxSet:
    """A bush or a clump of shrubs: one to three overlapping leafy boxes within length x width."""
    b = BoxBuilder()
    seed = _seed(rng)
    colour = _vary(rng, np.array([0.2, 0.34, 0.13]) * rng.uniform(0.7, 1.2), 0.15)
    for _ in range(int(rng.integers(1, 4))):
        lx, ly = length * float(rng.uniform(0.5, 1.0)), width * float(rng.uniform(0.5, 1.0))
        cx, cy = float(rng.uniform(-1, 1)) * (length - lx) / 2, float(rng.uniform(-1, 1)) * (width - ly) / 2
        h = float(rng.uniform(min(0.4, max_height), max_height))
        b.add((cx - lx / 2, cy - ly / 2, 0.0), (cx + lx / 2, cy + ly / 2, h), raw=RAW_ID["vegetation"],
              material=Material.LEAVES, colour=colour, seed=seed)
    return b.build()


def hedge(rng: np.random.Generator, *, length: float, width: float) -> BoxSet:
    """A clipped hedge along x, 0.7 to 2.2 m tall, ``length`` x ``width``, centred at the origin."""
    b = BoxBuilder()
    seed = _seed(rng)
    height = _choice(rng, [0.7, 0.9, 1.1, 1.3, 1.6, 1.9, 2.2])
    colour = _vary(rng, np.array([0.17, 0.31, 0.11]), 0.15)
    b.add((-length / 2, -width / 2, -0.1), (length / 2, width / 2, height), raw=RAW_ID["vegetation"],
          material=Material.LEAVES, colour=colour, seed=seed)
    return b.build()


def fence(rng: np.random.Generator, *, length: float) -> BoxSet:
    """A fence along x, 0.1-0.2 m thick, 0.9 to 2.0 m tall (wooden slats or a metal mesh colour)."""
    b = BoxBuilder()
    seed = _seed(rng)
    height = _choice(rng, [0.9, 1.1, 1.3, 1.6, 1.8, 2.0])
    thick = _choice(rng, [0.1, 0.15, 0.2])
    wood = rng.random() < 0.5
    colour = _vary(rng, np.array([0.45, 0.32, 0.20]) if wood else np.array([0.35, 0.37, 0.36]), 0.12)
    b.add((-length / 2, -thick / 2, -0.1), (length / 2, thick / 2, height), raw=RAW_ID["fence"], material=Material.FENCE,
          colour=colour, seed=seed)
    return b.build()


def street_light(rng: np.random.Generator, *, arm_left: bool) -> BoxSet:
    """A street light: pole, an arm over the road (towards +y when ``arm_left``, else -y), lamp head."""
    b = BoxBuilder()
    seed = _seed(rng)
    height = _choice(rng, [5.6, 6.4, 7.2, 8.0])
    arm = _choice(rng, [1.2, 1.6, 2.0])
    w = _choice(rng, [0.14, 0.18, 0.22])
    grey = _vary(rng, np.array([0.45, 0.46, 0.48]), 0.1)
    raw = RAW_ID["pole"]
    s = 1.0 if arm_left else -1.0
    b.add((-w / 2, -w / 2, 0.0), (w / 2, w / 2, height), raw=raw, material=Material.METAL, colour=grey, seed=seed)
    b.add((-0.06, s * w / 2, height - 0.15), (0.06, s * (w / 2 + arm), height), raw=raw, material=Material.METAL,
          colour=grey, seed=seed)
    tip = s * (w / 2 + arm - 0.2)
    b.add((-0.25, tip - 0.15, height - 0.3), (0.25, tip + 0.15, height - 0.15), raw=raw, material=Material.METAL,
          colour=srgb((0.85, 0.85, 0.75)), seed=seed)
    return b.build()


def sign(rng: np.random.Generator) -> BoxSet:
    """A traffic sign on its own pole; the plate's face points along +x."""
    b = BoxBuilder()
    seed = _seed(rng)
    height = _choice(rng, [2.0, 2.2, 2.4, 2.6])
    size = _choice(rng, [0.6, 0.7, 0.9])
    colour = _vary(rng, _pick(rng, SIGN_COLOURS), 0.05)
    grey = _vary(rng, np.array([0.50, 0.50, 0.52]), 0.1)
    b.add((-0.05, -0.05, 0.0), (0.05, 0.05, height), raw=RAW_ID["pole"], material=Material.METAL, colour=grey, seed=seed)
    zc = height + size / 2 - 0.1
    b.add((0.05, -size / 2, zc - size / 2), (0.12, size / 2, zc + size / 2), raw=RAW_ID["traffic-sign"],
          material=Material.SIGN, colour=colour, seed=seed, params=(0.0, zc, size))
    return b.build()


def bollard(rng: np.random.Generator) -> BoxSet:
    """A short post (pole class): 0.15-0.25 m wide, 0.8-1.1 m tall."""
    b = BoxBuilder()
    w = _choice(rng, [0.15, 0.2, 0.25])
    b.add((-w / 2, -w / 2, 0.0), (w / 2, w / 2, float(rng.uniform(0.8, 1.1))), raw=RAW_ID["pole"],
          material=Material.METAL, colour=_vary(rng, np.array([0.4, 0.4, 0.42]), 0.1), seed=_seed(rng))
    return b.build()
