"""Properties every condition of the registry must have: shape, range, determinism, replay, parity."""

from __future__ import annotations

import json

import numpy as np
import pytest
import torch

import corruptions
from corruptions import torch_ops
from tests.corruptions.conftest import CONDITIONS, CORRUPTED, PARAMS, corrupt, level


def test_registry_covers_the_paper_conditions_and_snow() -> None:
    assert corruptions.names() == ("frame_drop", "sunlight", "fog", "rain", "snow")  # the paper's four first
    for name in corruptions.names():
        assert {"weak", "strong"} <= set(PARAMS.levels(name)), name
    assert CONDITIONS[0] == "clean" and len(CONDITIONS) == 11


@pytest.mark.parametrize("condition", CONDITIONS)
@pytest.mark.parametrize("with_depth", [True, False])
def test_shape_dtype_and_input_untouched(condition, with_depth, street) -> None:
    frames, depth, k = street
    before = frames.copy()
    out, record = corrupt(condition, frames, depth=depth if with_depth else None, intrinsics=k)
    assert out.shape == frames.shape and out.dtype == np.uint8
    assert out is not frames and np.array_equal(frames, before)
    assert record.condition == condition and record.frames == tuple(range(len(frames)))


def test_clean_is_the_identity(street) -> None:
    frames, depth, k = street
    out, record = corrupt("clean", frames, depth=depth, intrinsics=k)
    assert np.array_equal(out, frames) and record.dropped() == (False,) * len(frames)


@pytest.mark.parametrize("condition", CORRUPTED)
def test_every_corruption_changes_the_frames(condition, street) -> None:
    frames, depth, k = street
    out, record = corrupt(condition, frames, depth=depth, intrinsics=k)
    if condition.startswith("frame_drop"):
        assert any(record.dropped())  # at p >= 1/3 over 6 frames with seed 0
    assert not np.array_equal(out, frames)


def ssim(a: np.ndarray, b: np.ndarray) -> float:
    """Mean SSIM of two (H, W, 3) uint8 images on grey levels, 7x7 box windows (naive reference)."""
    import cv2

    x, y = (np.asarray(i, np.float64).mean(axis=2) for i in (a, b))
    blur = lambda z: cv2.blur(z, (7, 7))  # noqa: E731
    mx, my = blur(x), blur(y)
    vx, vy, cxy = blur(x * x) - mx**2, blur(y * y) - my**2, blur(x * y) - mx * my
    c1, c2 = (0.01 * 255) ** 2, (0.03 * 255) ** 2
    s = ((2 * mx * my + c1) * (2 * cxy + c2)) / ((mx**2 + my**2 + c1) * (vx + vy + c2))
    return float(s.mean())


def rms_contrast(a: np.ndarray) -> float:
    return float(np.asarray(a, np.float64).mean(axis=2).std())


@pytest.mark.parametrize("name", ["frame_drop", "sunlight", "fog", "rain", "snow"])
def test_strong_changes_the_image_more_than_weak(name, rendered_frames) -> None:
    """On rendered frames: lower SSIM against clean for strong; for fog, rain and snow also lower contrast
    (a sun adds contrast around itself; its veil is checked in test_sunlight)."""
    frames, depth, k = rendered_frames
    scores = {}
    for severity in ("weak", "strong"):
        out, _ = corrupt(f"{name}-{severity}", frames, depth=depth, intrinsics=k, sequence="s")
        scores[severity] = (np.mean([ssim(o, f) for o, f in zip(out, frames)]), np.mean([rms_contrast(o) for o in out]))
    assert scores["strong"][0] < scores["weak"][0] < 1.0, scores
    if name in ("fog", "rain", "snow"):
        assert scores["strong"][1] < scores["weak"][1], scores


@pytest.mark.parametrize("condition", CONDITIONS)
def test_determinism_order_and_batch_size(condition, street) -> None:
    """Each frame's bytes depend on its key only: not on window, batch size or order."""
    frames, depth, k = street
    whole, _ = corrupt(condition, frames, depth=depth, intrinsics=k)
    again, _ = corrupt(condition, frames, depth=depth, intrinsics=k)
    assert np.array_equal(whole, again)
    rng = np.random.Generator(np.random.PCG64(5))
    order = rng.permutation(len(frames))
    shuffled, _ = corrupt(condition, frames[order], frame_indices=list(order), depth=depth[order], intrinsics=k)
    assert np.array_equal(shuffled, whole[order])
    for size in (1, 2, 4):
        for start in range(0, len(frames), size):
            idx = list(range(start, min(len(frames), start + size)))
            part, _ = corrupt(condition, frames[idx], frame_indices=idx, depth=depth[idx], intrinsics=k)
            assert np.array_equal(part, whole[idx]), (size, start)


@pytest.mark.parametrize("condition", CORRUPTED)
def test_key_changes_the_draws(condition, street) -> None:
    """Another seed or sequence gives other draws (frame drop: another pattern over 40 frames)."""
    name, severity, table = level(condition)
    frames = list(range(40))
    base = corruptions.sample(name, severity, table, seed=0, sequence="08", frames=frames)
    for other in (
        corruptions.sample(name, severity, table, seed=1, sequence="08", frames=frames),
        corruptions.sample(name, severity, table, seed=0, sequence="09", frames=frames),
    ):
        assert (other.sequence_params, other.frame_params) != (base.sequence_params, base.frame_params)


@pytest.mark.parametrize("condition", CONDITIONS)
def test_replay_from_saved_record(condition, street) -> None:
    frames, depth, k = street
    out, record = corrupt(condition, frames, depth=depth, intrinsics=k)
    text = json.dumps(record.to_json())
    replayed = corruptions.record_from_json(json.loads(text))
    assert replayed == record
    assert np.array_equal(corruptions.apply(frames, replayed, depth=depth, intrinsics=k), out)
    sub = replayed.subset([4, 2])
    assert np.array_equal(corruptions.apply(frames[[4, 2]], sub, depth=depth[[4, 2]], intrinsics=k), out[[4, 2]])


@pytest.mark.parametrize("condition", CONDITIONS)
@pytest.mark.parametrize("with_depth", [True, False])
@pytest.mark.parametrize("camera", corruptions.STEREO_CAMERAS)
def test_backend_parity(condition, with_depth, camera, stereo) -> None:
    """torch/kornia on float tensors == OpenCV/numpy on uint8 within 2/255 after quantisation, for
    both cameras of a rig (each with its own frames, depth and draws), sensor noise included."""
    frames, depth, k = stereo[camera]
    ref, record = corrupt(condition, frames, depth=depth if with_depth else None, intrinsics=k, camera=camera)
    x = torch_ops.to_tensor(frames)
    d = torch.from_numpy(depth) if with_depth else None
    out = corruptions.apply_torch(x, record, depth=d, intrinsics=k)
    assert out.shape == x.shape and out.dtype == x.dtype and out.device == x.device
    assert float(out.min()) >= 0.0 and float(out.max()) <= 1.0
    diff = np.abs(torch_ops.to_uint8(out).astype(np.int16) - ref.astype(np.int16))
    assert diff.max() <= torch_ops.PARITY_TOLERANCE, (condition, diff.max())
    assert (diff > 0).mean() < 0.01  # almost every pixel agrees exactly
    picked = corruptions.apply(frames, record, depth=depth if with_depth else None, intrinsics=k, backend="kornia", device="cpu")
    assert picked.dtype == np.uint8 and np.array_equal(picked, torch_ops.to_uint8(out))  # the same path, uint8 in and out


def test_torch_backend_keeps_half_precision_and_draws_nothing(street) -> None:
    frames, depth, k = street
    _, record = corrupt("rain-strong", frames, depth=depth, intrinsics=k)
    state = torch.random.get_rng_state()
    out = corruptions.apply_torch(torch_ops.to_tensor(frames).half(), record, depth=torch.from_numpy(depth), intrinsics=k)
    assert out.dtype == torch.float16
    assert torch.equal(state, torch.random.get_rng_state())  # the global torch RNG is never touched
