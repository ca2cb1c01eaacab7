"""Property-based: any frame size, seed, sequence id and depth gives a valid output or a project error."""

from __future__ import annotations

import numpy as np
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

import corruptions
from corruptions.errors import CorruptionError
from tests.corruptions.conftest import CONDITIONS, corrupt


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(
    condition=st.sampled_from(CONDITIONS),
    t=st.integers(0, 3),
    h=st.integers(1, 48),
    w=st.integers(1, 64),
    seed=st.integers(-5, 2**64),
    sequence=st.text(max_size=6),
    first_frame=st.integers(-2, 10**6),
    depth_kind=st.sampled_from(["none", "random", "sky", "wrong"]),
    data=st.data(),
)
def test_only_project_errors(condition, t, h, w, seed, sequence, first_frame, depth_kind, data) -> None:
    rng = np.random.Generator(np.random.PCG64(abs(seed) % 1000))
    frames = rng.integers(0, 256, (t, h, w, 3), dtype=np.uint8)
    depth = None
    if depth_kind == "random":
        depth = rng.uniform(0.0, 100.0, (t, h, w)).astype(np.float32)
    elif depth_kind == "sky":
        depth = np.full((t, h, w), np.inf, np.float32)
    elif depth_kind == "wrong":
        depth = np.ones((t, h + 1, w), np.float32)
    indices = [first_frame + i for i in range(t)]
    try:
        out, record = corrupt(condition, frames, frame_indices=indices, sequence=sequence, seed=seed, depth=depth)
    except CorruptionError as exc:
        assert str(exc) and "\n" not in str(exc)
        return
    assert out.shape == frames.shape and out.dtype == np.uint8
    assert np.array_equal(corruptions.apply(frames, corruptions.record_from_json(record.to_json()), depth=depth), out)
