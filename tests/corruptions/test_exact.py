"""The instruction-set-exact maths: accurate, exact where it says so, and the estimator an integer computation."""

from __future__ import annotations

import math

import cv2
import numpy as np
import pytest

from corruptions import exact, sensor
from tests.corruptions.scene import street_scene


def test_exp2_neg_is_accurate_has_no_subnormals_and_maps_inf_to_zero() -> None:
    v = np.linspace(0.0, 40.0, 400001)
    for dtype, bound in ((np.float32, 6e-5), (np.float64, 1e-15)):
        got = exact.exp2_neg(v, dtype)
        assert got.dtype == dtype
        assert np.max(np.abs(got / 2.0 ** -v.astype(dtype).astype(np.float64) - 1.0)) < bound
    big = exact.exp2_neg(np.array([[125.4, 125.6, 126.0, 1e9, np.inf]], np.float32))
    assert big[0, 0] >= np.finfo(np.float32).tiny and (big[0, 1:] == 0.0).all()
    tiny = exact.exp2_neg(np.linspace(100.0, 130.0, 3001, dtype=np.float32))
    assert ((tiny == 0.0) | (tiny >= np.finfo(np.float32).tiny)).all()  # zero or normal, never subnormal
    assert exact.exp2_neg(np.zeros(3, np.float32)).tolist() == [1.0, 1.0, 1.0]
    u = np.array([0.0, 10.0, 50.0, np.inf], np.float32)
    assert np.allclose(exact.exp_neg(u, 0.06), np.exp(-0.06 * u.astype(np.float64)), rtol=6e-5, atol=0)


def test_scalar_functions_match_the_c_library_to_the_last_bits() -> None:
    for x in np.linspace(-40.0, 5.0, 1001):
        assert exact.exp_scalar(float(x)) == pytest.approx(math.exp(x), rel=2e-15)
    for y in np.exp(np.linspace(-20.0, 20.0, 1001)):
        assert exact.log_scalar(float(y)) == pytest.approx(math.log(y), abs=4e-15)
        assert exact.pow_scalar(float(y), 0.67) == pytest.approx(y**0.67, rel=4e-15)
    for a in np.linspace(-math.pi, math.pi, 1001):
        assert exact.sin_scalar(float(a)) == pytest.approx(math.sin(a), abs=2e-15)
        assert exact.cos_scalar(float(a)) == pytest.approx(math.cos(a), abs=2e-15)
    assert exact.pow_scalar(0.0, 0.67) == 0.0 and exact.pow_scalar(3.0, 0.0) == 1.0
    with pytest.raises(ValueError):
        exact.log_scalar(0.0)


def _convolve_rows(values: np.ndarray, kernel: np.ndarray, axis: int) -> np.ndarray:
    """Float64 reference of one separable pass with replicated borders, summed in plain order."""
    r = len(kernel) // 2
    padded = np.pad(values.astype(np.float64), [(r, r) if a == axis else (0, 0) for a in range(2)], mode="edge")
    n = values.shape[axis]
    out = np.zeros(values.shape, dtype=np.float64)
    for i, w in enumerate(kernel.astype(np.float64)):
        out += w * (padded[i : i + n] if axis == 0 else padded[:, i : i + n])
    return out


@pytest.mark.parametrize("sigma", [0.9, 1.86, 3.5])
def test_blur_is_exact_on_its_grid_and_close_to_a_gaussian(sigma) -> None:
    rng = np.random.Generator(np.random.PCG64(1))
    values = np.zeros((60, 90), np.float32)
    values.flat[rng.integers(0, values.size, 300)] = exact.quantise(rng.random(300, dtype=np.float32))
    size = 2 * int(math.ceil(3 * sigma)) + 1
    kernel = exact.dyadic_kernel(size, sigma)
    assert float(kernel.astype(np.float64).sum()) == 1.0 and (kernel * 2048 % 1 == 0).all()
    got = exact.blur_exact(values * np.float32(2048), size, sigma)
    along_x = exact.quantise(_convolve_rows(values, kernel, 1).astype(np.float32))
    reference = _convolve_rows(along_x, kernel, 0)  # every value on the 2^-22 grid: float64 sums are exact too
    assert np.array_equal(got.astype(np.float64), reference)
    gauss = cv2.GaussianBlur(values, (size, size), sigma, borderType=cv2.BORDER_REPLICATE)
    assert np.abs(got - gauss).max() < 2e-3  # the 2^-11 grids cost at most about a grey level's half of a percent


def test_estimator_is_integer_sums_over_an_exact_order_statistic() -> None:
    """An independent int64 computation of the same definition gives the very same float."""
    frame = street_scene(185, 610, noise_sigma=0.012, texture=0.05)[0]
    x, centre = sensor.estimator_bands(frame)
    i = x.astype(np.int64)
    low = np.min(np.stack([i[a : a + x.shape[0] - 2, b : b + x.shape[1] - 2].min(axis=2) for a in range(3) for b in range(3)]), axis=0)
    high = np.max(np.stack([i[a : a + x.shape[0] - 2, b : b + x.shape[1] - 2].max(axis=2) for a in range(3) for b in range(3)]), axis=0)
    usable = (low > 0) & (high < 255) & centre[:, None]
    luma = i[..., 0] + 2 * i[..., 1] + i[..., 2]
    dx, dy = luma[:, 2:] - luma[:, :-2], luma[2:] - luma[:-2]
    gradient = np.abs(dx[:-2] + 2 * dx[1:-1] + dx[2:]) + np.abs(dy[:, :-2] + 2 * dy[:, 1:-1] + dy[:, 2:])
    threshold = np.sort(gradient[usable])[sensor.flat_rank(int(usable.sum()))]
    keep = usable & (gradient <= threshold)
    ax = i[:, :-2] - 2 * i[:, 1:-1] + i[:, 2:]
    response = np.abs(ax[:-2] - 2 * ax[1:-1] + ax[2:])
    expected = sensor.MEAN_ABS_TO_SIGMA * (response[keep].sum(axis=0) / float(keep.sum()))
    assert sensor.estimate_sigma(frame).tolist() == expected.tolist()


def test_estimator_reads_a_bounded_number_of_pixels() -> None:
    for height, width in ((96, 320), (185, 610), (376, 1241), (1080, 1920)):
        rows = sensor.estimator_rows(height, width)
        read = sum(y1 - y0 for y0, y1 in rows) * (width - 2)
        assert read <= sensor.ESTIMATOR_PIXELS
        assert all(1 <= y0 < y1 <= height - 1 for y0, y1 in rows) and all(a[1] < b[0] for a, b in zip(rows, rows[1:]))
        assert rows[0][0] == 1 and rows[-1][1] == height - 1  # spread over the whole frame
    assert sensor.estimator_rows(96, 320) == ((1, 95),)  # a small frame is read whole
