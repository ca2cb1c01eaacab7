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


def normal_quantiles() -> np.ndarray:
    """(256,) float64: ``statistics.NormalDist().inv_cdf((i + 1/2) / 256)``, rescaled to unit mean square.

    How :data:`NORMAL_TABLE_UPPER` was made (``inv_cdf`` calls the C library's ``log``, whose last
    bit may differ between machines, so the shipped table is these values written out).
    """
    inv_cdf = statistics.NormalDist().inv_cdf
    table = np.array([inv_cdf((i + 0.5) / NORMAL_LEVELS) for i in range(NORMAL_LEVELS)], dtype=np.float64)
    return table / math.sqrt(float(np.mean(table**2)))


@functools.lru_cache(maxsize=1)
def normal_table() -> np.ndarray:
    """(256,) float64, read-only: the 256 equiprobable standard-normal quantiles, unit variance (mirrored
    :data:`NORMAL_TABLE_UPPER`: the same bits on every machine)."""
    upper = np.array(NORMAL_TABLE_UPPER, dtype=np.float64)
    table = np.concatenate([-upper[::-1], upper])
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


NORMAL_TABLE_UPPER = (
    0.0049081057678776446, 0.014724787899978753, 0.024542882137030306, 0.034363330935925786, 0.04418707833587464,
    0.054015070595187696, 0.06384825683193701, 0.07368758966961889, 0.08353402588896548, 0.09338852708707181,
    0.1032520603450275, 0.11312559890527375, 0.12301012285993647, 0.13290661985142574, 0.14281608578663285,
    0.1527395255661032, 0.16267795382961583, 0.17263239571965722, 0.18260388766434138, 0.1925934781813967,
    0.20260222870491704, 0.212631214436657, 0.2226815252237423, 0.23275426646476552, 0.2428505600463438,
    0.25297154531233224, 0.2631183800680151, 0.2732922416217339, 0.28349432786655815, 0.29372585840477583,
    0.3039880757181458, 0.314282246387057, 0.32460966236193944, 0.33497164229050425, 0.3453695329046332,
    0.35580471047100654, 0.36627858230985033, 0.37679258838650004, 0.38734820298082484, 0.39794693643993223,
    0.4085903370199851, 0.4192799928234105, 0.4300175338382724, 0.44080463408711373, 0.4516430138931657,
    0.4625344422724576, 0.47348073946107694, 0.48448377958758915, 0.4955454935014989, 0.5066678717695468,
    0.5178529678526855, 0.5291029014777111, 0.5404198622187764, 0.5518061133054049, 0.563263995675162,
    0.5747959322908347, 0.586404432743864, 0.5980920981678729, 0.6098616264884611, 0.6217158180380423,
    0.6336575815674028, 0.6456899406888984, 0.6578160407898432, 0.6700391564587086, 0.6823626994713261,
    0.6947902273894301, 0.7073254528296758, 0.7199722534678054, 0.732734682850053, 0.7456169820922632,
    0.7586235925567321, 0.7717591696076419, 0.7850285975583251, 0.7984370059377552, 0.8119897872198732,
    0.8256926161779872, 0.8395514710479318, 0.853572656708435, 0.8677628301158046, 0.8821290282633281,
    0.8966786989745001, 0.911419734884439, 0.9263605110168236, 0.9415099264259362, 0.9568774504468109,
    0.9724731741833391, 0.9883078679673458, 1.0043930456446404, 1.0207410366912641, 1.0373650673401367,
    1.0542793521119926, 1.0714991974037034, 1.0890411191030722, 1.1069229765863076, 1.1251641259313314,
    1.143785595770901, 1.1628102899460067, 1.1822632220437403, 1.2021717880704579, 1.222566084994847,
    1.2434792847973077, 1.2649480761193554, 1.2870131888095813, 1.3097200208761062, 1.3331193929539331,
    1.3572684629145, 1.3822318434604663, 1.408082979603461, 1.4349058625235955, 1.462797184054006,
    1.4918690759471058, 1.5222526365319216, 1.5541025346782193, 1.5876031142699016, 1.62297663090885,
    1.6604945878817343, 1.7004936947081495, 1.7433989280119373, 1.789757888144755, 1.8402938676154603,
    1.8959914661362554, 1.9582422936500565, 2.0291102110594923, 2.1118585173285283, 2.2121315048853436,
    2.3411132965104047, 2.526848992499021, 2.8929011136969227,
)
"""The upper 128 entries of :func:`normal_table`, as :func:`normal_quantiles` computed them (a test compares)."""
