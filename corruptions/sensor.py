"""Sensor noise after the optics: give a corrupted frame back the noise level of its camera.

The corruptions act on 8-bit frames that already hold the sensor's noise ``n`` (standard
deviation ``sigma``). An optical corruption maps a pixel to ``out = g x + offset``, so the noise
it keeps is ``g n``: fog, rain and glare would leave a frame cleaner than a real capture through
the same medium, where the sensor adds its noise *after* the optics. The model re-adds the
missing part, zero-mean Gaussian of per-pixel variance

    sigma_c^2 (1 - g^2)            (channel c; g the gain the corruption applied to the input)

so the output's noise variance is ``g^2 sigma^2 + sigma^2 (1 - g^2) = sigma^2`` again. The gain is
fog's transmission ``t``, rain's combined gain ``g t (1 - h)(1 - S)`` and sunlight's gain on
``255 - x``. The noise is added to the offset before the one quantisation of the frame.

**Estimator** (:func:`estimate_sigma`): Immerkaer's "Fast noise variance estimation" (CVIU 1996)
on the flattest pixels. Per channel, the response ``r = I * N`` of the 3 x 3 mask
``N = [[1, -2, 1], [-2, 4, -2], [1, -2, 1]]`` (twice the difference of two Laplacians, i.e. the
product of the second differences along x and y: zero on any signal that is affine along the rows
or along the columns; ``std(r) = 6 sigma`` on white noise) gives
``sigma = sqrt(pi / 2) / 6 * mean |r|``. Edges and texture leak into ``r``, so the mean is taken
over the flattest usable interior pixels only. A pixel is usable when its 3 x 3 window holds no
saturated value (0 or 255 in any channel: there the noise was clipped away); of those, the mean
reads the ones whose luma Sobel gradient ``|gx| + |gy|`` is at most its ``FLAT_FRACTION`` (10 %)
order statistic among the usable pixels. Tai & Yang (2008) drop the 10 % strongest
edges the same way; keeping only the flattest 10 % cuts the texture bias several-fold (measured in
``docs/corruptions.md``). ``N`` is even and the Sobel masks are odd, so on Gaussian white noise a
pixel's ``r`` and its gradient are uncorrelated, hence independent: the selection does not bias the
estimate. Everything is a deterministic function of the frame's bytes (an exact order statistic).

**Noise field** (:func:`standard_normal_field`): drawn per camera and per frame from the
record's ``sensor_seed``, as 16-bit words of the raw PCG64 stream mapped through a table of the
65536 equiprobable standard-normal quantiles (rescaled to unit variance; tails cut at 4.3 sigma).
Only the raw stream is used, so the field is the same on every numpy version, and the torch
backend moves this very array to its device.
"""

from __future__ import annotations

import functools
import math
import statistics

import cv2
import numpy as np

from corruptions.keys import noise_rng

FLAT_FRACTION = 0.1  # share of interior pixels, flattest first, that the estimator reads
IMMERKAER_MASK = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], dtype=np.float32)
IMMERKAER_MASK.setflags(write=False)
MEAN_ABS_TO_SIGMA = math.sqrt(math.pi / 2.0) / 6.0  # sigma = this * mean |I * N| on white noise
NORMAL_LEVELS = 1 << 16  # quantiles of the noise table (one 16-bit word of the raw stream each)
_SATURATION_KERNEL = np.ones((3, 3), dtype=np.uint8)


def flat_rank(count: int) -> int:
    """0-based rank of the gradient threshold among ``count`` interior pixels (both backends use it)."""
    return int(math.floor(FLAT_FRACTION * (count - 1)))


def estimate_sigma(frame: np.ndarray) -> np.ndarray:
    """The frame's noise level per channel, by Immerkaer's estimator on its flattest pixels.

    Args:
        frame: (H, W, 3) uint8 RGB, H, W >= 3.

    Returns:
        (3,) float64 standard deviations in grey levels (0..255); zeros when no pixel is usable.
    """
    r, g, b = cv2.split(frame)
    low = cv2.erode(cv2.min(cv2.min(r, g), b), _SATURATION_KERNEL)[1:-1, 1:-1]  # min over window and channels
    high = cv2.dilate(cv2.max(cv2.max(r, g), b), _SATURATION_KERNEL)[1:-1, 1:-1]
    usable = (low > 0) & (high < 255)
    if not usable.any():
        return np.zeros(3)
    x = frame.astype(np.float32)
    grey = cv2.cvtColor(x, cv2.COLOR_RGB2GRAY)
    gradient = cv2.add(
        np.abs(cv2.Sobel(grey, cv2.CV_32F, 1, 0, ksize=3)[1:-1, 1:-1]),
        np.abs(cv2.Sobel(grey, cv2.CV_32F, 0, 1, ksize=3)[1:-1, 1:-1]),
    )
    candidates = gradient[usable]
    rank = flat_rank(candidates.size)
    keep = usable & (gradient <= np.partition(candidates, rank)[rank])
    response = np.abs(cv2.filter2D(x, cv2.CV_32F, IMMERKAER_MASK)[1:-1, 1:-1])
    mean_abs = cv2.mean(response, mask=keep.view(np.uint8))[:3]  # double accumulation: exact on integer responses
    return MEAN_ABS_TO_SIGMA * np.array(mean_abs, dtype=np.float64)


@functools.lru_cache(maxsize=1)
def normal_table() -> np.ndarray:
    """(65536,) float32, read-only: the standard-normal quantiles at (i + 1/2) / 65536, unit variance."""
    inv_cdf = statistics.NormalDist().inv_cdf
    table = np.array([inv_cdf((i + 0.5) / NORMAL_LEVELS) for i in range(NORMAL_LEVELS)], dtype=np.float64)
    table /= math.sqrt(float(np.mean(table**2)))
    out = table.astype(np.float32)
    out.setflags(write=False)
    return out


def standard_normal_field(sensor_seed: int, height: int, width: int) -> np.ndarray:
    """The unit Gaussian noise field of one frame of one camera, (H, W, 3) float32.

    Value ``k`` (row-major over H, W, channel) is ``normal_table()[w_k]``, ``w_k`` the k-th
    little-endian 16-bit word of the raw PCG64 stream of ``noise_rng(sensor_seed)``.
    """
    count = height * width * 3
    raw = noise_rng(sensor_seed).bit_generator.random_raw((count + 3) // 4)
    words = raw.astype("<u8", copy=False).view("<u2")[:count]
    return np.take(normal_table(), words).reshape(height, width, 3)


def restoring_scale(gain: np.ndarray) -> np.ndarray:
    """``sqrt(max(0, 1 - g^2))``: the share of the sensor noise the optics took away, same shape float32."""
    return cv2.sqrt(cv2.max(1.0 - cv2.multiply(gain, gain), 0.0))


def restoring_noise(gain: np.ndarray, sigma: np.ndarray, field: np.ndarray) -> np.ndarray:
    """The noise the optics took away: ``sigma_c sqrt(max(0, 1 - g^2)) z``, grey levels.

    Args:
        gain: (h, w) float32, the corruption's gain on the input (0..1), the same for the channels.
        sigma: (3,) the frame's noise level per channel, grey levels.
        field: (h, w, 3) float32 unit Gaussian noise (a strip of :func:`standard_normal_field`).

    Returns:
        (h, w, 3) float32 grey levels, to add to the corruption's offset before quantising.
    """
    scale = restoring_scale(np.ascontiguousarray(gain, dtype=np.float32))
    return cv2.multiply(field, cv2.merge([scale * np.float32(s) for s in sigma]))


def scaled_noise(scale: np.ndarray, sigma: np.ndarray, field: np.ndarray) -> np.ndarray:
    """``scale * sigma_c * z`` for a precomputed (h, w, 3) float32 ``scale`` (sunlight caches it), grey levels."""
    return field * (scale * sigma.astype(np.float32))
