"""Deterministic procedural textures: hashed value noise and one pattern per material.

No random generator is involved: a texel's value is a hash of its integer lattice coordinates and
a salt (the object's seed), so the same point of the same object looks the same in every frame.
Every function works on flat arrays of hit points (metres, world frame).
"""

from __future__ import annotations

from enum import IntEnum

import numpy as np

__all__ = ["Material", "hash01", "value_noise", "fbm", "albedo"]


class Material(IntEnum):
    ASPHALT = 0
    PAVING = 1
    GRASS = 2
    CONCRETE = 3
    FACADE = 4
    PAINT = 5          # car / truck body
    CABIN = 6          # car cabin: glass on the sides, paint on top
    TYRE = 7
    BARK = 8
    LEAVES = 9
    METAL = 10
    SIGN = 11
    CLOTH = 12
    SKIN = 13
    FENCE = 14
    KERB = 15
    CARGO = 16


_M1 = np.uint32(0x9E3779B1)
_M2 = np.uint32(0x85EBCA77)
_M3 = np.uint32(0xC2B2AE3D)


def hash01(ix: np.ndarray, iy: np.ndarray, salt: np.ndarray | int) -> np.ndarray:
    """Hash of integer coordinates and a salt to floats in [0, 1) (same shapes broadcast)."""
    with np.errstate(over="ignore"):
        h = np.asarray(ix).astype(np.int64).astype(np.uint32) * _M1
        h ^= np.asarray(iy).astype(np.int64).astype(np.uint32) * _M2
        h ^= np.asarray(salt).astype(np.uint32) * _M3
        h ^= h >> np.uint32(15)
        h *= _M2
        h ^= h >> np.uint32(13)
        h *= _M3
        h ^= h >> np.uint32(16)
    return h.astype(np.float64) / 4294967296.0


def value_noise(x: np.ndarray, y: np.ndarray, salt: np.ndarray | int) -> np.ndarray:
    """Smooth value noise in [0, 1) at (x, y) in texel units (bilinear with smoothstep weights)."""
    fx, fy = np.floor(x), np.floor(y)
    ix, iy = fx.astype(np.int64), fy.astype(np.int64)
    tx, ty = x - fx, y - fy
    tx, ty = tx * tx * (3 - 2 * tx), ty * ty * (3 - 2 * ty)
    a = hash01(ix, iy, salt)
    b = hash01(ix + 1, iy, salt)
    c = hash01(ix, iy + 1, salt)
    d = hash01(ix + 1, iy + 1, salt)
    return (a * (1 - tx) + b * tx) * (1 - ty) + (c * (1 - tx) + d * tx) * ty


def fbm(x: np.ndarray, y: np.ndarray, salt: np.ndarray | int, octaves: int = 3) -> np.ndarray:
    """Fractal sum of ``octaves`` value noises, in [0, 1)."""
    total = np.zeros(np.broadcast(x, y).shape)
    amp, norm, f = 1.0, 0.0, 1.0
    for k in range(octaves):
        total += amp * value_noise(x * f, y * f, np.asarray(salt, dtype=np.uint32) + np.uint32(1013 * k))
        norm += amp
        amp *= 0.5
        f *= 2.0
    return total / norm


def _plane_coords(p: np.ndarray, axis: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """In-plane coordinates of hit points on faces of ``axis``: (horizontal, vertical or second horizontal)."""
    h = np.where(axis == 0, p[:, 1], p[:, 0])
    v = np.where(axis == 2, p[:, 1], p[:, 2])
    return h, v


def albedo(material: np.ndarray, base: np.ndarray, p: np.ndarray, axis: np.ndarray, seed: np.ndarray,
           params: np.ndarray) -> np.ndarray:
    """Albedo (N, 3) of hit points ``p`` (N, 3) on faces of ``axis`` (N,) given each box's material and base colour.

    Points are grouped by material once (a stable sort), so each pattern runs on a contiguous slice.
    """
    order = np.argsort(material, kind="stable")
    counts = np.bincount(material, minlength=len(Material))
    ps, axs = p[order], axis[order]
    out = base[order].astype(np.float64)
    h, v = _plane_coords(ps, axs)
    top = axs == 2
    seed, params = seed[order], params[order]
    start = 0
    for mat, n in enumerate(counts.tolist()):
        if n == 0:
            continue
        fn = _PATTERNS.get(Material(mat))
        sl = slice(start, start + n)
        if fn is not None:
            out[sl] = fn(out[sl], ps[sl], h[sl], v[sl], top[sl], seed[sl], params[sl])
        start += n
    result = np.empty_like(out)
    result[order] = np.clip(out, 0.0, 1.0)
    return result


def _speckle(base, h, v, seed, scale, amount, octaves=2):
    n = fbm(h * scale, v * scale, seed, octaves)
    return base * (1.0 + amount * (n[:, None] - 0.5) * 2.0)


def _asphalt(base, p, h, v, top, seed, params):
    out = _speckle(base, h, v, seed, 6.0, 0.18)
    patches = value_noise(h * 0.15, v * 0.15, seed + 7)
    return out * (0.85 + 0.3 * patches[:, None])


def _paving(base, p, h, v, top, seed, params):
    size = np.where(params[:, 0] > 0, params[:, 0], 0.5)
    gu, gv = h / size, v / size
    joint = (np.abs(gu - np.round(gu)) < 0.06) | (np.abs(gv - np.round(gv)) < 0.06)
    tile = hash01(np.floor(gu), np.floor(gv), seed)
    out = base * (0.88 + 0.24 * tile[:, None])
    out = _speckle(out, h, v, seed, 8.0, 0.08)
    out[joint & top] *= 0.7
    return out


def _grass(base, p, h, v, top, seed, params):
    """Grass with patches of dry earth and blade-scale speckle."""
    n1 = fbm(h * 0.6, v * 0.6, seed, 2)
    n2 = value_noise(h * 9.0, v * 9.0, seed + 3)
    earth = np.array([0.10, 0.075, 0.045])  # linear albedo of dry soil
    mix = np.clip((n1 - 0.55) * 3.0, 0.0, 1.0)[:, None]
    return (base * (1 - mix) + earth * mix) * (0.75 + 0.5 * n2[:, None])


def _concrete(base, p, h, v, top, seed, params):
    out = _speckle(base, h, v, seed, 3.0, 0.12)
    slab = (np.abs(h / 3.0 - np.round(h / 3.0)) < 0.01) | (np.abs(v / 3.0 - np.round(v / 3.0)) < 0.01)
    out[slab] *= 0.75
    return out


def _facade(base, p, h, v, top, seed, params):
    """Windows on side faces (floor height, window pitch, window width, window height in ``params``); roof on top."""
    out = _speckle(base, h, v, seed, 1.5, 0.10)
    side = ~top
    floor_h, pitch, win_w, win_h = (params[:, i] for i in range(4))
    floor_h = np.where(floor_h > 0, floor_h, 3.0)
    pitch = np.where(pitch > 0, pitch, 2.6)
    z = p[:, 2]
    floor = np.floor(z / floor_h)
    fz = z - floor * floor_h
    col = np.floor(h / pitch)
    fh = h - col * pitch - pitch / 2
    sill = 0.9 + 0.2 * hash01(floor, 0, seed)
    in_win = side & (np.abs(fh) < win_w / 2) & (fz > sill) & (fz < sill + win_h) & (z > 0.4)
    ground_floor = floor == 0
    shop = (hash01(col, 5, seed) < 0.5) & ground_floor & (fz > 0.3) & (fz < 2.4) & (np.abs(fh) < pitch * 0.42)
    in_win = (in_win & ~ground_floor) | (side & shop)
    frame = side & (np.abs(fh) < win_w / 2 + 0.12) & (fz > sill - 0.12) & (fz < sill + win_h + 0.12) & ~in_win & ~ground_floor
    lit = hash01(col, floor, seed + 11)
    glass = np.stack([0.10 + 0.10 * lit, 0.13 + 0.10 * lit, 0.17 + 0.12 * lit], axis=1)
    out[frame] = out[frame] * 0.55 + 0.35
    out[in_win] = glass[in_win]
    roof = top
    out[roof] = _speckle(np.full((int(roof.sum()), 3), 0.22) * (0.8 + 0.4 * base[roof].mean(1, keepdims=True)),
                         h[roof], v[roof], seed[roof], 2.0, 0.2)
    return out


def _paint(base, p, h, v, top, seed, params):
    out = _speckle(base, h, v, seed, 2.0, 0.04)
    return out * np.where(top, 1.08, 1.0)[:, None]


def _cabin(base, p, h, v, top, seed, params):
    out = base.copy()
    side = ~top
    glass = np.array([0.08, 0.10, 0.12]) + 0.06 * value_noise(h * 0.8, v * 3.0, seed)[:, None]
    out[side] = glass[side]
    return out


def _tyre(base, p, h, v, top, seed, params):
    return base * (0.8 + 0.4 * value_noise(h * 10, v * 10, seed)[:, None])


def _bark(base, p, h, v, top, seed, params):
    stripes = value_noise(h * 12.0, v * 1.5, seed)
    return base * (0.65 + 0.6 * stripes[:, None])


def _leaves(base, p, h, v, top, seed, params):
    n1 = fbm(h * 2.5, v * 2.5, seed, 2)
    n2 = hash01(np.floor(h * 12), np.floor(v * 12), seed + 5)
    tint = np.stack([0.9 + 0.3 * n1, 1.0 + 0.15 * (n1 - 0.5), 0.85 + 0.2 * n1], axis=1)
    return base * tint * (0.6 + 0.7 * n2[:, None])


def _metal(base, p, h, v, top, seed, params):
    return _speckle(base, h, v, seed, 4.0, 0.08)


def _sign(base, p, h, v, top, seed, params):
    """A white rim around the coloured face of a sign plate (plate centre in ``params[:, :2]``)."""
    out = base.copy()
    dh = np.abs(h - params[:, 0])
    dv = np.abs(v - params[:, 1])
    rim = (np.maximum(dh, dv) > params[:, 2] * 0.38) & ~top
    out[rim] = 0.85
    return out


def _cloth(base, p, h, v, top, seed, params):
    return _speckle(base, h, v, seed, 10.0, 0.15)


def _fence(base, p, h, v, top, seed, params):
    slat = np.abs(h / 0.25 - np.round(h / 0.25)) < 0.15
    rail = np.abs(v - 0.3) < 0.05
    out = _speckle(base, h, v, seed, 5.0, 0.12)
    out[slat | rail] *= 0.6
    return out


def _kerb(base, p, h, v, top, seed, params):
    out = _speckle(base, h, v, seed, 5.0, 0.1)
    return out * np.where(top, 1.0, 1.25)[:, None]


def _cargo(base, p, h, v, top, seed, params):
    ribs = np.abs(h / 0.6 - np.round(h / 0.6)) < 0.05
    out = _speckle(base, h, v, seed, 2.0, 0.05)
    out[ribs & ~top] *= 0.8
    return out


_PATTERNS = {
    Material.ASPHALT: _asphalt, Material.PAVING: _paving, Material.GRASS: _grass, Material.CONCRETE: _concrete,
    Material.FACADE: _facade, Material.PAINT: _paint, Material.CABIN: _cabin, Material.TYRE: _tyre,
    Material.BARK: _bark, Material.LEAVES: _leaves, Material.METAL: _metal, Material.SIGN: _sign,
    Material.CLOTH: _cloth, Material.SKIN: _cloth, Material.FENCE: _fence, Material.KERB: _kerb,
    Material.CARGO: _cargo,
}
