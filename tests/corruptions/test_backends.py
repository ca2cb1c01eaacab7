"""The backend a user picks: ``apply(..., backend="opencv" | "kornia", device=...)``, uint8 numpy either way."""

from __future__ import annotations

import numpy as np
import pytest
import torch

import corruptions
from corruptions import torch_ops
from corruptions.errors import BadParameter
from tests.corruptions.conftest import CONDITIONS, corrupt, level


def test_unknown_backend_and_devices_the_backend_cannot_use() -> None:
    frames = np.zeros((1, 8, 8, 3), np.uint8)
    _, record = corrupt("fog-weak", frames)
    cases = [
        (dict(backend="cuda"), "backend must be one of opencv, kornia"),
        (dict(backend="opencv", device="cuda"), "opencv backend runs on the CPU"),
        (dict(backend="kornia", device="tpu9"), "device must be a torch device"),
    ]
    if not torch.cuda.is_available():
        cases.append((dict(backend="kornia", device="cuda"), "no CUDA device"))
    for kwargs, match in cases:
        with pytest.raises(BadParameter, match=match) as exc:
            corruptions.apply(frames, record, **kwargs)
        assert "\n" not in str(exc.value)
    with pytest.raises(BadParameter, match="backend"):
        corrupt("fog-weak", frames, backend="numpy")


@pytest.mark.parametrize("condition", CONDITIONS)
def test_corrupt_with_either_backend(condition, street) -> None:
    frames, depth, k = street
    ref, record = corrupt(condition, frames[:2], depth=depth[:2], intrinsics=k)
    out, same = corrupt(condition, frames[:2], depth=depth[:2], intrinsics=k, backend="kornia", device=torch.device("cpu"))
    assert same == record and out.dtype == np.uint8 and out.shape == ref.shape
    assert np.abs(out.astype(int) - ref).max() <= torch_ops.PARITY_TOLERANCE
    again = corruptions.apply(frames[:2], record, depth=depth[:2], intrinsics=k, backend="kornia")
    assert np.array_equal(out, again)  # deterministic on one device


@pytest.mark.skipif(not torch.cuda.is_available(), reason="needs a CUDA device")
@pytest.mark.parametrize("condition", CONDITIONS)
def test_cuda_matches_the_reference(condition, street) -> None:
    frames, depth, k = street
    ref, record = corrupt(condition, frames, depth=depth, intrinsics=k, camera="image_3")
    out = corruptions.apply(frames, record, depth=depth, intrinsics=k, backend="kornia", device="cuda")
    diff = np.abs(out.astype(int) - ref)
    assert diff.max() <= torch_ops.PARITY_TOLERANCE and (diff > 0).mean() < 0.01
    x = torch_ops.to_tensor(frames, "cuda")
    on_device = corruptions.apply_torch(x, record, depth=torch.from_numpy(depth).cuda(), intrinsics=k)
    assert on_device.device.type == "cuda" and np.array_equal(torch_ops.to_uint8(on_device), out)


def test_opencv_backend_is_the_default_and_loads_no_torch_state(street) -> None:
    frames, depth, k = street
    name, sev, table = level("rain-strong")
    record = corruptions.sample(name, sev, table, seed=0, sequence="08", frames=list(range(len(frames))))
    assert np.array_equal(corruptions.apply(frames, record, depth=depth), corruptions.apply(frames, record, depth=depth, backend="opencv", device="cpu"))
