"""Maths that gives the same bits on every machine and instruction set.

The OpenCV backend's bytes must not depend on which SIMD path OpenCV, numpy or the C library
picks (``OPENCV_CPU_DISABLE``, ``NPY_DISABLE_CPU_FEATURES``, another CPU): a float that differs in
its last bit flips a grey level wherever the value sits near ``k + 1/2``. ``cv2.exp``,
``np.exp``, ``cv2.GaussianBlur`` on floats, ``cv2.addWeighted`` and ``cv2.scaleAdd`` do differ
(fused multiply-adds, polynomial variants, summation order). Everything here is built from
IEEE-754 basic operations only (``+ - * /``, ``sqrt``, ``floor``, ``rint``, ``ldexp``, min/max,
comparisons), each correctly rounded and each its own numpy ufunc call or Python float operation,
in a fixed order, so no compiler or SIMD path can fuse or reorder them:

- :func:`exp2_neg` / :func:`exp_neg`: ``2^-v`` and ``e^-u`` on arrays (float32: a degree-4
  polynomial on ``[-1/2, 1/2]`` after ``v = n + g``, relative error < 6e-5, under 0.02 of a grey
  level at most; float64: degree 12, < 1e-15); ``cv2.min`` (a comparison, exact in any implementation) caps large values; :func:`exp_scalar`, :func:`log_scalar`, :func:`pow_scalar`, :func:`sin_scalar`,
  :func:`cos_scalar` on Python floats (series to full double precision) for per-sequence values;
- :func:`dyadic_kernel` and :func:`blur_exact`: a separable Gaussian blur whose weights and
  inputs are multiples of ``2^-11``, in float32, where every product and every partial sum is
  exactly representable: the result is exact whatever the order of the sums or the use of fused
  multiply-adds.
"""

from __future__ import annotations

import functools
import math

import cv2
import numpy as np

from corruptions.scratch import scratch

LN2 = 0.6931471805599453  # float64 nearest to ln 2
LOG2E = 1.4426950408889634  # float64 nearest to 1 / ln 2
SQRT_HALF = 0.7071067811865476  # float64 nearest to 2^-1/2
BLUR_BITS = 11  # blur weights and inputs are multiples of 2^-11


def _exp2_coefficients(degree: int) -> tuple[float, ...]:
    """Taylor coefficients ``2 (-ln 2)^k / k!``, k = 0..degree, of ``2 * 2^-g = 2 e^(-g ln 2)`` (Python floats)."""
    out, term = [], 2.0
    for k in range(degree + 1):
        out.append(term)
        term = term * -LN2 / (k + 1)
    return tuple(out)


_COEFFICIENTS = {np.dtype(np.float32): _exp2_coefficients(4), np.dtype(np.float64): _exp2_coefficients(12)}


_FLOAT_BITS = {  # dtype: (unsigned int view, exponent bias, mantissa bits)
    np.dtype(np.float32): (np.int32, 127, 23),
    np.dtype(np.float64): (np.int64, 1023, 52),
}


def exp2_neg(v: np.ndarray, dtype: type = np.float32, *, overwrite: bool = False) -> np.ndarray:
    """``2^-v`` for ``v >= 0`` (``inf`` gives 0), same shape, ``dtype`` (float32 or float64).

    ``v = n + g`` with ``n = rint(v)`` and ``|g| <= 1/2``; ``2 * 2^-g = sum_k 2 (-g ln 2)^k / k!`` by
    Horner (degree 4 in float32, 12 in float64), times ``2^-(n + 1)`` built from its exponent bits
    ``bias - 1 - n``. ``v`` is first capped at ``bias - 1`` (126 or 1022), where those bits are 0 and
    the result is exactly 0, so no result is subnormal (``2^-125.5`` is the smallest non-zero one in
    float32). ``overwrite``: ``v`` is a ``dtype`` array the caller no longer needs (it is used as a
    work buffer).
    """
    dt = np.dtype(dtype)
    as_int, bias, mantissa = _FLOAT_BITS[dt]
    top = float(bias - 1)
    v = np.asarray(v, dtype=dt)
    v = np.minimum(v, dt.type(top), out=v if overwrite and v.dtype == dt else None)  # the steps below work in place
    n = np.rint(v)
    scale = n.astype(as_int)
    g = np.subtract(v, n, out=v)
    coefficients = _COEFFICIENTS[dt]
    p = np.multiply(g, dt.type(coefficients[-1]), out=n)
    for c in coefficients[-2:0:-1]:
        np.add(p, dt.type(c), out=p)
        np.multiply(p, g, out=p)
    np.add(p, dt.type(coefficients[0]), out=p)
    np.subtract(as_int(bias - 1), scale, out=scale)  # biased exponent of 2^-(n + 1); 0 at the cap
    np.left_shift(scale, mantissa, out=scale)
    return np.multiply(p, scale.view(dt), out=p)


def exp_neg(u: np.ndarray, scale: float = 1.0, dtype: type = np.float32) -> np.ndarray:
    """``e^(-scale u)`` for ``scale u >= 0`` (``inf`` gives 0): ``2^-(u (scale log2 e))``, see :func:`exp2_neg`."""
    dt = np.dtype(dtype)
    return exp2_neg(np.multiply(np.asarray(u, dtype=dt), dt.type(scale * LOG2E)), dt, overwrite=True)


def exp_scalar(x: float) -> float:
    """``e^x`` of a Python float, to full double precision, from basic operations only."""
    if x != x:
        return x
    if x < -745.0:
        return 0.0
    n = math.floor(x * LOG2E + 0.5)
    r = (x - n * 0.6931471803691238) - n * 1.9082149292705877e-10  # Cody-Waite: ln 2 in two parts
    term, total, k = 1.0, 1.0, 1
    while abs(term) > 1e-18 * abs(total):
        term = term * r / k
        total += term
        k += 1
    return math.ldexp(total, int(n))


def log_scalar(x: float) -> float:
    """``ln x`` of a positive Python float, to full double precision: ``2 atanh((m - 1)/(m + 1)) + e ln 2``."""
    if not x > 0.0:
        raise ValueError(f"log_scalar needs x > 0; got {x!r}")
    m, e = math.frexp(x)  # x = m 2^e, m in [0.5, 1)
    if m < SQRT_HALF:
        m, e = m * 2.0, e - 1
    s = (m - 1.0) / (m + 1.0)
    s2, term, total, k = s * s, s, s, 1
    while abs(term) > 1e-18 * abs(total) and term != 0.0:
        term = term * s2
        k += 2
        total += term / k
    return 2.0 * total + e * LN2


def pow_scalar(x: float, y: float) -> float:
    """``x^y`` of Python floats (``x >= 0``) as ``exp(y ln x)``; ``0^y = 0`` for ``y > 0``, ``x^0 = 1``."""
    if y == 0.0:
        return 1.0
    if x == 0.0:
        return 0.0
    return exp_scalar(y * log_scalar(x))


def _sin_series(x: float) -> float:
    term, total, k = x, x, 1
    while abs(term) > 1e-18 * max(abs(total), 1e-300):
        term = -term * x * x / ((k + 1) * (k + 2))
        total += term
        k += 2
    return total


def sin_scalar(x: float) -> float:
    """``sin x`` of a Python float with ``|x| <= pi`` (the angles of a record), full double precision."""
    if abs(x) > math.pi:
        raise ValueError(f"sin_scalar needs |x| <= pi; got {x!r}")
    return _sin_series(x)


def cos_scalar(x: float) -> float:
    """``cos x`` of a Python float with ``|x| <= pi``: ``1 - 2 sin^2(x / 2)``."""
    if abs(x) > math.pi:
        raise ValueError(f"cos_scalar needs |x| <= pi; got {x!r}")
    s = _sin_series(x / 2.0)
    return 1.0 - 2.0 * s * s


def quantise(values: np.ndarray, bits: int = BLUR_BITS, dtype: type = np.float32) -> np.ndarray:
    """``rint(values 2^bits) 2^-bits``: onto the grid of multiples of ``2^-bits`` (each step exact), ``dtype``."""
    scale = np.dtype(dtype).type(1 << bits)
    return np.rint(np.multiply(values, scale, dtype=dtype)) / scale


@functools.lru_cache(maxsize=32)
def dyadic_kernel(size: int, sigma: float) -> np.ndarray:
    """(size,) float32 Gaussian weights of std ``sigma`` px, multiples of ``2^-11`` summing to exactly 1.

    Weights ``exp(-x^2 / 2 sigma^2)`` (:func:`exp_neg`, float64) normalised, rounded to the grid; the
    rounding remainder goes to the centre weight. Read-only.
    """
    x = np.arange(size, dtype=np.float64) - (size // 2)
    w = exp_neg(x * x, 1.0 / (2.0 * sigma * sigma), np.float64)
    w = w / w.sum()
    q = np.rint(w * float(1 << BLUR_BITS))
    q[size // 2] += float(1 << BLUR_BITS) - q.sum()
    out = (q / float(1 << BLUR_BITS)).astype(np.float32)
    out.setflags(write=False)
    return out


_ONE = np.ones(1, dtype=np.float32)


def blur_exact(units: np.ndarray, size: int, sigma: float) -> np.ndarray:
    """Separable Gaussian blur (border replicated) of (H, W) float32 integers ``0..2^11`` (values in
    units of ``2^-11``): the blurred values in [0, 1], exact.

    Along x with the weights of :func:`dyadic_kernel` (numerators up to ``2^11``), rounded to whole
    units (``rint``, an error below half a unit), then along y with the weights divided by ``2^11``.
    In each pass an input is at most 12 bits (a sum of two, as OpenCV's symmetric-kernel trick
    forms, 13) and a weight's numerator at most 12: every product is below ``2^24`` units and every
    partial sum below ``2^23``, so float32 holds them exactly and any order of summation and any
    fused multiply-add give the same sums. Returns (H, W) float32 on the ``2^-22`` grid.
    """
    kernel = dyadic_kernel(size, sigma)
    along_x = cv2.sepFilter2D(units, cv2.CV_32F, kernel, _ONE, dst=scratch("exact.blur", units.shape, np.float32),
                              borderType=cv2.BORDER_REPLICATE)
    np.rint(along_x, out=along_x)
    return cv2.sepFilter2D(along_x, cv2.CV_32F, _ONE, _unit_kernel(size, sigma), borderType=cv2.BORDER_REPLICATE)


@functools.lru_cache(maxsize=32)
def _unit_kernel(size: int, sigma: float) -> np.ndarray:
    """:func:`dyadic_kernel` divided by ``2^11`` (exact: a power of two), read-only."""
    out = dyadic_kernel(size, sigma) / np.float32(1 << BLUR_BITS)
    out.setflags(write=False)
    return out
