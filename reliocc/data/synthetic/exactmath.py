"""Elementary functions built from IEEE basic operations only, so their bits are the same on every CPU.

numpy's transcendental ufuncs (``np.exp``, ``np.sin``, ``np.power``, ``np.arctan2``, ...) take SIMD
paths chosen at run time (AVX-512 SVML on one machine, the C library on another) whose last bits
differ; BLAS (``@``, ``np.linalg``) picks CPU-specific kernels that sum in another order. A rendered
pixel or a voxel label that lands near a rounding boundary then differs between machines. The
generator therefore computes every such function here: +, -, *, /, ``sqrt``, ``rint``, ``floor``,
``frexp`` and comparisons, which IEEE 754 defines to the bit and every SIMD width implements exactly,
with fixed polynomials (Cody-Waite range reduction, Taylor / atanh series). The results agree with
the C library to a few units in the last place (tests) and are identical on every x86-64 or ARM CPU.

Every function takes float64 array-likes and returns float64 arrays (0-d for scalars; wrap in
``float`` for a Python float).
"""

from __future__ import annotations

import math

import numpy as np

__all__ = ["PI", "exp", "log", "power", "sin", "cos", "sincos", "tan", "atan", "atan2", "radians", "hypot"]

PI = 3.141592653589793
_LN2_HI = 6.93147180369123816490e-01   # ln 2 split so that k * _LN2_HI is exact for |k| < 2**20 (fdlibm)
_LN2_LO = 1.90821492927058770002e-10
_INV_LN2 = 1.44269504088896338700e00
_SQRT_HALF = 0.7071067811865476
_PIO2_1 = 1.57079632673412561417e00    # pi / 2 in three parts, the first 33 bits exact in n * _PIO2_1 (fdlibm)
_PIO2_2 = 6.07710050630396597660e-11
_PIO2_3 = 2.02226624871116645580e-21
_TWO_OVER_PI = 6.36619772367581382433e-01
_PIO4 = 0.7853981633974483
_EXP_TERMS = tuple(1.0 / float(np.prod(np.arange(1, n + 1, dtype=np.float64))) for n in range(14))
"""1 / n! for n = 0..13: exp(r) on |r| <= ln(2) / 2 to below 1e-17 relative."""


_SMALL = 8
"""Inputs of at most this many values run the same operations on Python floats (numpy's per-call cost dominates)."""


def _f64(x) -> np.ndarray:
    return np.asarray(x, dtype=np.float64)


def _each(fn, *args) -> np.ndarray:
    """``fn`` of Python floats applied element-wise over broadcast float64 arrays."""
    arrays = np.broadcast_arrays(*(_f64(a) for a in args))
    flat = [a.ravel().tolist() for a in arrays]
    return np.array([fn(*v) for v in zip(*flat)], dtype=np.float64).reshape(arrays[0].shape)


# ---- the scalar twins: the same operations in the same order on Python floats (IEEE doubles)

def _exp1(x: float) -> float:
    if x != x:
        return math.nan
    if x > 709.782712893384:
        return math.inf
    if x < -745.1332191019412:
        return 0.0
    xc = min(max(x, -745.5), 709.8)
    k = float(round(xc * _INV_LN2))
    r = (xc - k * _LN2_HI) - k * _LN2_LO
    p = _EXP_TERMS[-1]
    for c in _EXP_TERMS[-2::-1]:
        p = p * r + c
    k1 = float(math.floor(k * 0.5))
    return p * math.ldexp(1.0, int(k1)) * math.ldexp(1.0, int(k - k1))


def _log1(x: float) -> float:
    if x != x or x < 0:
        return math.nan
    if x == 0:
        return -math.inf
    if x == math.inf:
        return math.inf
    m, e = math.frexp(x)
    if m < _SQRT_HALF:
        m, e = m * 2.0, e - 1
    e = float(e)
    f = (m - 1.0) / (m + 1.0)
    s = f * f
    series = 1.0 / 23.0
    for n in range(21, 0, -2):
        series = series * s + 1.0 / n
    return e * _LN2_HI + (2.0 * f * series + e * _LN2_LO)


def _pow1(x: float, y: float) -> float:
    if x < 0 or x != x:
        return math.nan
    if x == 0:
        return 0.0 if y > 0 else 1.0 if y == 0 else math.inf
    return _exp1(y * _log1(x))


def _sin_poly1(r: float) -> float:
    s = r * r
    p = -1.0 / 1307674368000.0
    for c in (1.0 / 6227020800.0, -1.0 / 39916800.0, 1.0 / 362880.0, -1.0 / 5040.0, 1.0 / 120.0, -1.0 / 6.0):
        p = p * s + c
    return r + r * s * p


def _cos_poly1(r: float) -> float:
    s = r * r
    p = 1.0 / 20922789888000.0
    for c in (-1.0 / 87178291200.0, 1.0 / 479001600.0, -1.0 / 3628800.0, 1.0 / 40320.0, -1.0 / 720.0, 1.0 / 24.0):
        p = p * s + c
    return 1.0 - 0.5 * s + s * s * p


def _sincos1(x: float) -> tuple[float, float]:
    n = float(round(x * _TWO_OVER_PI))
    r = ((x - n * _PIO2_1) - n * _PIO2_2) - n * _PIO2_3
    q = int(n) % 4
    s, c = _sin_poly1(r), _cos_poly1(r)
    return ((s, c), (c, -s), (-s, -c), (-c, s))[q]


def _atan1(x: float) -> float:
    a = abs(x)
    inverted = a > 1.0
    t = 1.0 / a if inverted else a
    for _ in range(2):
        t = t / (1.0 + math.sqrt(1.0 + t * t))
    s = t * t
    series = -1.0 / 23.0
    for n in range(21, 2, -2):
        series = series * s + (1.0 if (n // 2) % 2 == 0 else -1.0) / n
    small = 4.0 * (t + t * s * series)
    out = 2.0 * _PIO4 - small if inverted else small
    return -out if x < 0 else out


def _pow2(k: np.ndarray) -> np.ndarray:
    """2**k for integer-valued k in [-1022, 1023], built from the exponent bits (exact)."""
    return ((k.astype(np.int64) + 1023) << 52).view(np.float64)


def exp(x) -> np.ndarray:
    """e**x; 0 below -745, inf above 709.78 (as the C library), NaN stays NaN."""
    x = _f64(x)
    if x.size <= _SMALL:
        return _each(_exp1, x)
    xc = np.clip(x, -745.5, 709.8)
    k = np.rint(xc * _INV_LN2)
    r = (xc - k * _LN2_HI) - k * _LN2_LO
    p = np.full(r.shape, _EXP_TERMS[-1])
    for c in _EXP_TERMS[-2::-1]:
        p = p * r + c
    k1 = np.floor(k * 0.5)
    with np.errstate(over="ignore", under="ignore"):
        out = p * _pow2(k1) * _pow2(k - k1)
    out = np.where(x > 709.782712893384, np.inf, np.where(x < -745.1332191019412, 0.0, out))
    return np.where(np.isnan(x), np.nan, out)


def log(x) -> np.ndarray:
    """Natural logarithm; -inf at 0, NaN below 0, inf at inf."""
    x = _f64(x)
    if x.size <= _SMALL:
        return _each(_log1, x)
    positive = (x > 0) & np.isfinite(x)
    safe = np.where(positive, x, 1.0)
    m, e = np.frexp(safe)                # safe = m * 2**e, m in [0.5, 1)
    low = m < _SQRT_HALF
    m = np.where(low, m * 2.0, m)        # m in [sqrt(1/2), sqrt(2))
    e = (e - low.astype(e.dtype)).astype(np.float64)
    f = (m - 1.0) / (m + 1.0)            # |f| <= 0.1716: log(m) = 2 atanh(f)
    s = f * f
    series = np.full(s.shape, 1.0 / 23.0)
    for n in range(21, 0, -2):
        series = series * s + 1.0 / n
    out = e * _LN2_HI + (2.0 * f * series + e * _LN2_LO)
    out = np.where(x == 0, -np.inf, out)
    out = np.where(x == np.inf, np.inf, out)
    return np.where((x < 0) | np.isnan(x), np.nan, out)


def power(x, y) -> np.ndarray:
    """x**y for x >= 0 (0**y = 0 for y > 0, 1 for y = 0); NaN for x < 0."""
    x, y = np.broadcast_arrays(_f64(x), _f64(y))
    if x.size <= _SMALL:
        return _each(_pow1, x, y)
    out = exp(y * log(np.where(x > 0, x, 1.0)))
    out = np.where(x == 0, np.where(y > 0, 0.0, np.where(y == 0, 1.0, np.inf)), out)
    return np.where(x < 0, np.nan, out)


def _sin_poly(r: np.ndarray) -> np.ndarray:
    s = r * r
    p = np.full(r.shape, -1.0 / 1307674368000.0)  # -1/15!
    for c in (1.0 / 6227020800.0, -1.0 / 39916800.0, 1.0 / 362880.0, -1.0 / 5040.0, 1.0 / 120.0, -1.0 / 6.0):
        p = p * s + c
    return r + r * s * p


def _cos_poly(r: np.ndarray) -> np.ndarray:
    s = r * r
    p = np.full(r.shape, 1.0 / 20922789888000.0)   # 1/16!
    for c in (-1.0 / 87178291200.0, 1.0 / 479001600.0, -1.0 / 3628800.0, 1.0 / 40320.0, -1.0 / 720.0, 1.0 / 24.0):
        p = p * s + c
    return 1.0 - 0.5 * s + s * s * p


def sincos(x) -> tuple[np.ndarray, np.ndarray]:
    """(sin x, cos x) for |x| < 1e5 radians (the range reduction is exact there)."""
    x = _f64(x)
    if x.size <= _SMALL:
        return _each(lambda v: _sincos1(v)[0], x), _each(lambda v: _sincos1(v)[1], x)
    n = np.rint(x * _TWO_OVER_PI)
    r = ((x - n * _PIO2_1) - n * _PIO2_2) - n * _PIO2_3   # |r| <= pi / 4
    q = np.mod(n.astype(np.int64), 4)
    s, c = _sin_poly(r), _cos_poly(r)
    sin = np.where(q == 0, s, np.where(q == 1, c, np.where(q == 2, -s, -c)))
    cos = np.where(q == 0, c, np.where(q == 1, -s, np.where(q == 2, -c, s)))
    return sin, cos


def sin(x) -> np.ndarray:
    return sincos(x)[0]


def cos(x) -> np.ndarray:
    return sincos(x)[1]


def tan(x) -> np.ndarray:
    s, c = sincos(x)
    return s / c


def atan(x) -> np.ndarray:
    """Arc tangent in (-pi/2, pi/2)."""
    x = _f64(x)
    if x.size <= _SMALL:
        return _each(_atan1, x)
    a = np.abs(x)
    inverted = a > 1.0
    t = np.where(inverted, 1.0 / np.where(inverted, a, 1.0), a)     # t in [0, 1]
    for _ in range(2):                                                # atan t = 2 atan(t / (1 + sqrt(1 + t^2)))
        t = t / (1.0 + np.sqrt(1.0 + t * t))                          # t <= tan(pi / 16) = 0.199
    s = t * t
    series = np.full(s.shape, -1.0 / 23.0)
    for n in range(21, 2, -2):
        series = series * s + (1.0 if (n // 2) % 2 == 0 else -1.0) / n
    small = 4.0 * (t + t * s * series)                                # undo the two halvings
    out = np.where(inverted, 2.0 * _PIO4 - small, small)
    return np.where(x < 0, -out, out)


def atan2(y, x) -> np.ndarray:
    """Angle of (x, y) in [-pi, pi]; atan2(0, 0) = 0."""
    y, x = np.broadcast_arrays(_f64(y), _f64(x))
    ax, ay = np.abs(x), np.abs(y)
    big = np.maximum(ax, ay)
    small = np.minimum(ax, ay)
    ratio = np.where(big > 0, small / np.where(big > 0, big, 1.0), 0.0)
    a = atan(ratio)
    a = np.where(ay > ax, 2.0 * _PIO4 - a, a)
    a = np.where(x < 0, PI - a, a)
    return np.where(y < 0, -a, a)


def radians(degrees) -> np.ndarray:
    return _f64(degrees) * (PI / 180.0)


def hypot(x, y) -> np.ndarray:
    x, y = _f64(x), _f64(y)
    return np.sqrt(x * x + y * y)
