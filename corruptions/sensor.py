"""Sensor noise after the optics: give a corrupted frame back the noise level of its camera.

The corruptions act on 8-bit frames that already hold the sensor's noise ``n`` (standard
deviation ``sigma``). An optical corruption maps a pixel to ``out = g x + offset``, so the noise
it keeps is ``g n``: fog, rain and glare would leave a frame cleaner than a real capture through
the same medium, where the sensor adds its noise *after* the optics. The model re-adds the
missing part, zero-mean noise of per-pixel variance

    sigma_c^2 (1 - g^2)            (channel c; g the gain the corruption applied to the input)

so the output's noise variance is ``g^2 sigma^2 + sigma^2 (1 - g^2) = sigma^2`` again. The gain is
fog's transmission ``t``, rain's combined gain ``g t (1 - h)(1 - S)``, snow's ``c t (1 - S)`` and
sunlight's gain on ``255 - x``. The noise is added to the offset before the one quantisation
(:func:`corruptions.blend.affine_frame`).

**Estimator** (:func:`estimate_sigma`): Immerkaer's "Fast noise variance estimation" (CVIU 1996)
on the flattest pixels, in exact integer arithmetic. Per channel, the response ``r = I * N`` of the
3 x 3 mask ``N = [[1, -2, 1], [-2, 4, -2], [1, -2, 1]]`` (the product of the second differences
along x and y: zero on any signal that is affine along the rows or along the columns;
``std(r) = 6 sigma`` on white noise) gives ``sigma = sqrt(pi / 2) / 6 * mean |r|``. Edges and
texture leak into ``r``, so the mean is taken over the flattest usable pixels only. A pixel is
usable when its 3 x 3 window holds no saturated value (0 or 255 in any channel: there the noise was
clipped away); of those, the mean reads the ones whose Sobel gradient ``|gx| + |gy|`` of the
integer luma ``R + 2 G + B`` is at most its ``FLAT_FRACTION`` (10 %) order statistic among the
usable pixels (Tai & Yang 2008 drop the 10 % strongest edges the same way; keeping only the
flattest 10 % cuts the texture bias several-fold, measured in ``docs/corruptions.md``). ``N`` is
even and the Sobel masks are odd, so on Gaussian white noise a pixel's ``r`` and its gradient are
uncorrelated: the selection does not bias the estimate. It reads at most ``ESTIMATOR_PIXELS``
interior pixels, in bands of ``BAND_ROWS`` rows spread evenly over the frame (all of a small
frame), so its cost is bounded at any frame size. Every step is an integer operation (an exact
histogram order statistic, integer sums divided once by the count), so the estimate is a function
of the frame's bytes on any machine and instruction set.

**Noise field** (:func:`standard_normal_field`): drawn per camera and per frame from the record's
``sensor_seed``, one byte of the raw PCG64 stream per value (channel planes), mapped through a
table of the 256 equiprobable standard-normal quantiles (rescaled to unit variance; tails cut at
2.9 sigma), the table scaled by ``sigma_c`` so that one lookup per value gives the noise in grey
levels (:func:`scaled_field`). Only the raw stream is used, so the field is the same on every
numpy version, and the torch backend moves this very array to its device.
"""

from __future__ import annotations

import functools
import math
import statistics

import cv2
import numpy as np

from corruptions.keys import noise_rng

FLAT_FRACTION = 0.1  # share of usable pixels, flattest first, that the estimator reads
IMMERKAER_MASK = np.array([[1, -2, 1], [-2, 4, -2], [1, -2, 1]], dtype=np.float32)
IMMERKAER_MASK.setflags(write=False)
MEAN_ABS_TO_SIGMA = math.sqrt(math.pi / 2.0) / 6.0  # sigma = this * mean |I * N| on white noise
ESTIMATOR_PIXELS = 1 << 15  # interior pixels the estimator reads at most
BAND_ROWS = 8  # interior rows per band of the estimator
NORMAL_LEVELS = 1 << 8  # quantiles of the noise table (one byte of the raw stream each)


def flat_rank(count: int) -> int:
    """0-based rank of the gradient threshold among ``count`` usable pixels (both backends use it)."""
    return int(math.floor(FLAT_FRACTION * (count - 1)))


@functools.lru_cache(maxsize=32)
def estimator_rows(height: int, width: int) -> tuple[tuple[int, int], ...]:
    """The interior rows the estimator reads: ``((y0, y1), ...)``, bands ``y0 <= y < y1`` within ``1 .. H - 2``.

    All interior rows when they hold at most ``ESTIMATOR_PIXELS`` pixels; else bands of
    ``BAND_ROWS`` rows, as many as the budget allows, spread evenly (a function of the size only).
    """
    interior = height - 2
    if interior < 1:
        return ()
    wanted = ESTIMATOR_PIXELS // max(1, width - 2)
    if wanted >= interior:
        return ((1, height - 1),)
    bands = max(1, wanted // BAND_ROWS)
    gap = interior - bands * BAND_ROWS  # rows left out, shared between the bands
    return tuple(
        (1 + k * BAND_ROWS + (k * gap) // max(1, bands - 1), 1 + k * BAND_ROWS + (k * gap) // max(1, bands - 1) + BAND_ROWS)
        for k in range(bands)
    )


def estimator_bands(frame: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The bands of ``frame`` the estimator reads, each with its one-row halo, stacked: (h', W, 3) uint8,
    and (h' - 2,) bool, True for the rows of the 3 x 3 window centres that lie inside a band."""
    height, width = frame.shape[:2]
    rows = estimator_rows(height, width)
    stacked = np.concatenate([frame[y0 - 1 : y1 + 1] for y0, y1 in rows], axis=0)
    centre = np.zeros(stacked.shape[0] - 2, dtype=bool)
    start = 0
    for y0, y1 in rows:
        centre[start : start + (y1 - y0)] = True
        start += y1 - y0 + 2
    return stacked, centre


_WINDOW = np.ones((3, 3), dtype=np.uint8)


def window_extremes(planes: tuple[np.ndarray, ...]) -> tuple[np.ndarray, np.ndarray]:
    """Min and max over each 3 x 3 window and the channels of (h, w) uint8 planes: (h - 2, w - 2) each."""
    r, g, b = planes
    low = cv2.erode(cv2.min(cv2.min(r, g), b), _WINDOW)[1:-1, 1:-1]
    high = cv2.dilate(cv2.max(cv2.max(r, g), b), _WINDOW)[1:-1, 1:-1]
    return low, high


def flat_gradient(planes: tuple[np.ndarray, ...]) -> np.ndarray:
    """``|gx| + |gy|`` of the 3 x 3 Sobel masks on the luma ``R + 2 G + B``, (h - 2, w - 2) int32.

    Integer inputs and masks: every float32 sum is an integer below 2^13, so exact in any order.
    """
    r, g, b = planes
    luma = cv2.add(cv2.add(r, b, dtype=cv2.CV_16U), cv2.add(g, g, dtype=cv2.CV_16U))
    gx = cv2.Sobel(luma, cv2.CV_32F, 1, 0, ksize=3)
    gy = cv2.Sobel(luma, cv2.CV_32F, 0, 1, ksize=3)
    return np.add(np.abs(gx), np.abs(gy))[1:-1, 1:-1].astype(np.int32)


def immerkaer_response(x: np.ndarray) -> np.ndarray:
    """``|I * N|`` per channel of (h, w, 3) uint8, (h - 2, w - 2, 3) int16 (exact: integer sums below 2^12)."""
    return np.abs(cv2.filter2D(x, cv2.CV_16S, IMMERKAER_MASK))[1:-1, 1:-1]


def estimate_sigma(frame: np.ndarray) -> np.ndarray:
    """The frame's noise level per channel, by Immerkaer's estimator on its flattest pixels.

    Args:
        frame: (H, W, 3) uint8 RGB.

    Returns:
        (3,) float64 standard deviations in grey levels (0..255); zeros when no pixel is usable
        (or the frame is smaller than 3 x 3).
    """
    if frame.shape[0] < 3 or frame.shape[1] < 3:
        return np.zeros(3)
    x, centre = estimator_bands(frame)
    planes = cv2.split(x)
    low, high = window_extremes(planes)
    usable = (low > 0) & (high < 255) & centre[:, None]
    count = int(np.count_nonzero(usable))
    if count == 0:
        return np.zeros(3)
    gradient = flat_gradient(planes)
    histogram = np.bincount(gradient[usable])
    threshold = int(np.searchsorted(np.cumsum(histogram), flat_rank(count) + 1))  # the exact order statistic
    keep = (usable & (gradient <= threshold)).view(np.uint8)
    # cv2.mean of int16 values: integer sums per block, then one division by the count (exact and order-free)
    means = cv2.mean(immerkaer_response(x), mask=keep)[:3]
    return MEAN_ABS_TO_SIGMA * np.array(means, dtype=np.float64)


@functools.lru_cache(maxsize=1)
def normal_table() -> np.ndarray:
    """(256,) float64, read-only: the standard-normal quantiles at (i + 1/2) / 256, rescaled to unit variance."""
    inv_cdf = statistics.NormalDist().inv_cdf
    table = np.array([inv_cdf((i + 0.5) / NORMAL_LEVELS) for i in range(NORMAL_LEVELS)], dtype=np.float64)
    table /= math.sqrt(float(np.mean(table**2)))
    table.setflags(write=False)
    return table


def noise_bytes(sensor_seed: int, height: int, width: int) -> np.ndarray:
    """The raw bytes of one frame's noise field, (3, H, W) uint8, channel planes: value ``k`` (in that
    order) is the k-th little-endian byte of the raw PCG64 stream of ``noise_rng(sensor_seed)``."""
    count = height * width * 3
    raw = noise_rng(sensor_seed).bit_generator.random_raw((count + 7) // 8)
    return raw.astype("<u8", copy=False).view(np.uint8)[:count].reshape(3, height, width)


@functools.lru_cache(maxsize=256)
def _scaled_table(sigma: float) -> np.ndarray:
    return np.ascontiguousarray((normal_table() * sigma).astype(np.float32).reshape(1, NORMAL_LEVELS))


def scaled_field(raw: np.ndarray, sigma: float) -> np.ndarray:
    """``sigma * z``: float32 grey levels of one channel's raw bytes (any shape), one lookup per value."""
    return cv2.LUT(raw, _scaled_table(float(sigma)))


def standard_normal_field(sensor_seed: int, height: int, width: int) -> np.ndarray:
    """The unit noise field of one frame of one camera, (3, H, W) float32 channel planes: ``normal_table()[noise_bytes]``."""
    raw = noise_bytes(sensor_seed, height, width)
    return np.stack([scaled_field(plane, 1.0) for plane in raw])


def restoring_scale(gain: np.ndarray) -> np.ndarray:
    """``sqrt(1 - g^2)`` for a gain ``0 <= g <= 1`` (so ``1 - g^2 >= 0`` exactly): the share of the sensor
    noise the optics took away, same shape float32."""
    scale = np.multiply(gain, gain, dtype=np.float32)
    np.subtract(np.float32(1.0), scale, out=scale)
    return np.sqrt(scale, out=scale)


class FrameNoise:
    """One frame's sensor noise: its estimated level per channel and its raw field, cut into strips on demand.

    ``FrameNoise(frame, seed)`` estimates ``sigma`` (:func:`estimate_sigma`) and draws the field's
    bytes (:func:`noise_bytes`); ``field(c, rows)`` is ``sigma_c z`` of channel ``c`` over those
    rows (a fresh float32 array); ``silent`` is True when the estimated noise is 0 (nothing to restore).
    """

    __slots__ = ("raw", "sigma")

    def __init__(self, frame: np.ndarray, sensor_seed: int) -> None:
        self.sigma = estimate_sigma(frame)
        self.raw = noise_bytes(sensor_seed, frame.shape[0], frame.shape[1]) if self.sigma.any() else None

    @property
    def silent(self) -> bool:
        return self.raw is None

    def field(self, channel: int, rows: slice) -> np.ndarray:
        """(h, W) float32 ``sigma_c z`` of channel ``channel`` over rows ``rows``."""
        return scaled_field(self.raw[channel, rows], self.sigma[channel])


def frame_noise(frame: np.ndarray, sensor_seed: int, enabled: bool) -> FrameNoise | None:
    """The frame's :class:`FrameNoise` when the sensor model is on, else None."""
    return FrameNoise(frame, sensor_seed) if enabled else None

