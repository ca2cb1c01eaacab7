"""Keyed generators: same key, same stream, in any process; any part of the key changes it."""

from __future__ import annotations

import hashlib
import subprocess
import sys

import numpy as np
import pytest
import torch

from corruptions.errors import BadParameter
from corruptions.keys import Keys, Stream, noise_rng, noise_seed_for, rng_for, stable_hash, torch_generator_for


def test_stable_hash_is_blake2b_not_python_hash() -> None:
    expected = int.from_bytes(hashlib.blake2b(b"fog", digest_size=8).digest(), "little")
    assert stable_hash("fog") == expected


def test_same_key_same_stream_other_key_other_stream() -> None:
    base = rng_for(0, "fog", "strong", "08", 3).random(4)
    assert np.array_equal(base, rng_for(0, "fog", "strong", "08", 3).random(4))
    others = [
        rng_for(1, "fog", "strong", "08", 3),
        rng_for(0, "rain", "strong", "08", 3),
        rng_for(0, "fog", "weak", "08", 3),
        rng_for(0, "fog", "strong", "09", 3),
        rng_for(0, "fog", "strong", "08", 4),
        rng_for(0, "fog", "strong", "08"),  # sequence scope
    ]
    for rng in others:
        assert not np.array_equal(base, rng.random(4))


def test_generator_random_is_the_raw_pcg64_stream() -> None:
    """Samplers use Generator.random only: it must equal (raw >> 11) * 2**-53, so records regenerate."""
    a = rng_for(7, "rain", "weak", "00", 11)
    raw = rng_for(7, "rain", "weak", "00", 11).bit_generator.random_raw(5)
    assert np.array_equal(a.random(5), (raw >> np.uint64(11)).astype(np.float64) * 2.0**-53)


def test_keys_across_processes() -> None:
    """A fresh interpreter (another hash salt) draws the same numbers."""
    code = (
        "from corruptions.keys import rng_for, noise_rng, Keys;"
        "k = Keys(seed=3, corruption='rain', severity='strong', sequence='08');"
        "print(repr(list(rng_for(3, 'rain', 'strong', '08', 5).random(3))), k.noise_seed(5), noise_rng(k.noise_seed(5)).random())"
    )
    outputs = {
        subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True,
                       env={"PYTHONHASHSEED": str(salt), "PATH": ""}).stdout
        for salt in (1, 2)
    }
    keys = Keys(seed=3, corruption="rain", severity="strong", sequence="08")
    local = f"{list(rng_for(3, 'rain', 'strong', '08', 5).random(3))!r} {keys.noise_seed(5)} {noise_rng(keys.noise_seed(5)).random()}\n"
    assert outputs == {local}


def test_torch_generator_twin_is_keyed() -> None:
    a = torch.rand(3, generator=torch_generator_for(0, "fog", "weak", "08", 2))
    b = torch.rand(3, generator=torch_generator_for(0, "fog", "weak", "08", 2))
    c = torch.rand(3, generator=torch_generator_for(0, "fog", "weak", "08", 3))
    assert torch.equal(a, b) and not torch.equal(a, c)


@pytest.mark.parametrize("seed", [-1, 2**63, 1.5, True, "0"])
def test_bad_seed(seed) -> None:
    with pytest.raises(BadParameter, match="seed"):
        rng_for(seed, "fog", "weak", "08")


@pytest.mark.parametrize("frame", [-1, 2.0, None.__class__])
def test_bad_frame(frame) -> None:
    with pytest.raises(BadParameter, match="frame index"):
        rng_for(0, "fog", "weak", "08", frame)


def test_bad_strings() -> None:
    with pytest.raises(BadParameter, match="sequence"):
        Keys(seed=0, corruption="fog", severity="weak", sequence=8)  # type: ignore[arg-type]
    with pytest.raises(BadParameter, match="noise_seed"):
        noise_rng(-3)


def test_camera_keys_are_their_own_streams_and_the_shared_ones_unchanged() -> None:
    shared = rng_for(0, "rain", "strong", "08", 3).random(4)
    assert np.array_equal(shared, rng_for(0, "rain", "strong", "08", 3, camera=None).random(4))
    left = rng_for(0, "rain", "strong", "08", 3, camera="image_2").random(4)
    right = rng_for(0, "rain", "strong", "08", 3, camera="image_3").random(4)
    assert not np.array_equal(left, right) and not np.array_equal(left, shared)
    keys = Keys(seed=0, corruption="rain", severity="strong", sequence="08", camera="image_3")
    assert keys.frame_rng(3).random() == shared[0]  # shared: the camera-less key
    assert keys.camera_frame_rng(3).random() == right[0]
    streaks, sensor = keys.camera_noise_seed(3, Stream.STREAKS), keys.camera_noise_seed(3, Stream.SENSOR)
    assert streaks != sensor
    assert streaks == noise_seed_for(0, "rain", "strong", "08", 3, "image_3")  # stream 0 is the first word
    assert Keys(seed=0, corruption="rain", severity="strong", sequence="08").noise_seed(3) == noise_seed_for(0, "rain", "strong", "08", 3)


@pytest.mark.parametrize("camera", ["", 2, b"image_2"])
def test_bad_camera(camera) -> None:
    with pytest.raises(BadParameter, match="camera id"):
        Keys(seed=0, corruption="fog", severity="weak", sequence="08", camera=camera)  # type: ignore[arg-type]
