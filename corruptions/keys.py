"""Random generators keyed by (seed, corruption, severity, sequence[, camera], frame): no global state.

Every random draw of the package comes from a generator built here. The key is turned into a
``numpy.random.SeedSequence`` whose entropy holds the seed and a stable 64-bit BLAKE2b hash of
each string (never Python's ``hash()``, which is salted per process), so a draw depends on the
key only: not on call order, batch composition, worker or thread count.

- Sequence-level draws (sun position, fog airlight, rain angle) use ``spawn_key=(0,)``.
- Per-frame draws (drops, rain streak positions) use ``spawn_key=(1, frame)``.
- A draw that belongs to one camera of a rig (a lens's rain streaks, a sensor's noise, a camera's
  own frame drop) appends ``[CAMERA_TAG, h(camera)]`` to the entropy. Draws the cameras share
  (the fog, the sun, a lost rig frame) use the camera-less key, so they are identical in the
  records of every camera, and identical to the draws of record format 1.
- A frame key holds several noise seeds, one per :class:`Stream` (rain streaks, sensor noise):
  word ``stream`` of the key's ``generate_state`` (the words do not depend on how many are asked).

Only ``Generator.random`` and the raw PCG64 stream (``bit_generator.random_raw``) are used; for
PCG64 ``random`` is ``(raw >> 11) * 2**-53`` of the raw stream, which numpy keeps stable, so records
and noise fields regenerate identically across numpy versions.
"""

from __future__ import annotations

import enum
import hashlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from corruptions.errors import BadParameter

if TYPE_CHECKING:
    import torch

_DOMAIN = 0x52454C494F434331  # "RELIOCC1": separates our keys from any other use of the seed
_CAMERA_TAG = 0x43414D45524131  # "CAMERA1": marks the camera part of a per-camera key
_SEQUENCE_SCOPE = 0
_FRAME_SCOPE = 1
MAX_SEED = 2**63 - 1
DEFAULT_CAMERA = "image_2"  # KITTI's left colour camera (P2), the camera of single-camera callers


class Stream(enum.IntEnum):
    """Which noise seed of a frame key: one word of the key's state each."""

    STREAKS = 0  # rain streak positions (format 1's ``noise_seed``)
    SENSOR = 1  # the sensor-noise field of :mod:`corruptions.sensor`


def check_camera(camera: object) -> str:
    """A camera id (``image_2``, ``image_3``) is a non-empty string, like a sequence id."""
    if not isinstance(camera, str) or not camera:
        raise BadParameter(f"camera id must be a non-empty string; got {camera!r}")
    return camera


def stable_hash(text: str) -> int:
    """64-bit hash of ``text`` that is the same in every process and on every machine."""
    return int.from_bytes(hashlib.blake2b(text.encode("utf-8"), digest_size=8).digest(), "little")


def seed_sequence(
    seed: int,
    corruption: str,
    severity: str,
    sequence: str,
    frame: int | None = None,
    camera: str | None = None,
) -> np.random.SeedSequence:
    """The SeedSequence of one key; ``frame=None`` gives the sequence-level stream.

    ``camera=None`` gives the key the cameras of a rig share; a camera id gives that camera's own.
    """
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) <= MAX_SEED:
        raise BadParameter(f"seed must be an integer in [0, 2**63 - 1]; got {seed!r}")
    for name, value in (("corruption", corruption), ("severity", severity), ("sequence", sequence)):
        if not isinstance(value, str):
            raise BadParameter(f"{name} must be a string; got {value!r}")
    entropy = [_DOMAIN, int(seed), stable_hash(corruption), stable_hash(severity), stable_hash(sequence)]
    if camera is not None:
        entropy += [_CAMERA_TAG, stable_hash(check_camera(camera))]
    if frame is None:
        return np.random.SeedSequence(entropy, spawn_key=(_SEQUENCE_SCOPE,))
    if isinstance(frame, bool) or not isinstance(frame, (int, np.integer)) or int(frame) < 0:
        raise BadParameter(f"frame index must be a non-negative integer; got {frame!r}")
    return np.random.SeedSequence(entropy, spawn_key=(_FRAME_SCOPE, int(frame)))


def rng_for(
    seed: int,
    corruption: str,
    severity: str,
    sequence: str,
    frame: int | None = None,
    camera: str | None = None,
) -> np.random.Generator:
    """A fresh PCG64 generator for the key (the same key always gives the same stream)."""
    return np.random.Generator(np.random.PCG64(seed_sequence(seed, corruption, severity, sequence, frame, camera)))


def noise_seed_for(
    seed: int,
    corruption: str,
    severity: str,
    sequence: str,
    frame: int,
    camera: str | None = None,
    stream: Stream = Stream.STREAKS,
) -> int:
    """A 63-bit integer derived from a frame key, stored in records to regenerate per-frame noise.

    Args:
        seed, corruption, severity, sequence, frame: the frame key.
        camera: None for a noise the cameras share, else the camera whose noise it is.
        stream: which of the key's noise seeds (word ``stream`` of its state).
    """
    stream = Stream(stream)
    state = seed_sequence(seed, corruption, severity, sequence, frame, camera).generate_state(len(Stream), np.uint64)
    return int(state[stream]) & MAX_SEED


def noise_rng(noise_seed: int) -> np.random.Generator:
    """The generator of per-frame noise (rain streaks, a sensor-noise field) recorded as ``noise_seed``."""
    if isinstance(noise_seed, bool) or not isinstance(noise_seed, (int, np.integer)) or not 0 <= noise_seed <= MAX_SEED:
        raise BadParameter(f"noise_seed must be an integer in [0, 2**63 - 1]; got {noise_seed!r}")
    return np.random.Generator(np.random.PCG64(np.random.SeedSequence([_DOMAIN, int(noise_seed)])))


def torch_generator_for(
    seed: int,
    corruption: str,
    severity: str,
    sequence: str,
    frame: int | None = None,
    device: str | torch.device = "cpu",
    camera: str | None = None,
) -> torch.Generator:
    """The torch twin of :func:`rng_for`: a ``torch.Generator`` on ``device`` seeded from the key.

    The package's own torch backend draws nothing (it replays the numpy-sampled record), so its
    output matches the numpy backend; this generator is for callers who add torch-side noise.
    """
    import torch

    state = seed_sequence(seed, corruption, severity, sequence, frame, camera).generate_state(1, np.uint64)
    generator = torch.Generator(device=device)
    generator.manual_seed(int(state[0]))
    return generator


@dataclass(frozen=True, slots=True, kw_only=True)
class Keys:
    """The key of one (seed, corruption, severity, sequence) seen by one camera; frames are added per draw.

    ``sequence_rng``, ``frame_rng`` and ``noise_seed`` are the draws every camera of the rig
    shares (the camera is not in their key); the ``camera_*`` methods are this camera's own.
    """

    seed: int
    corruption: str
    severity: str
    sequence: str
    camera: str = DEFAULT_CAMERA

    def __post_init__(self) -> None:
        seed_sequence(self.seed, self.corruption, self.severity, self.sequence, camera=self.camera)  # validates

    def sequence_rng(self) -> np.random.Generator:
        """Generator of the draws that stay put along the sequence (shared by the cameras)."""
        return rng_for(self.seed, self.corruption, self.severity, self.sequence)

    def frame_rng(self, frame: int) -> np.random.Generator:
        """Generator of the shared draws of one stored frame (the same in any window that reads it)."""
        return rng_for(self.seed, self.corruption, self.severity, self.sequence, frame)

    def noise_seed(self, frame: int, stream: Stream = Stream.STREAKS) -> int:
        """The recorded seed of a frame's noise field that the cameras share."""
        return noise_seed_for(self.seed, self.corruption, self.severity, self.sequence, frame, None, stream)

    def camera_frame_rng(self, frame: int) -> np.random.Generator:
        """Generator of this camera's own draws of one stored frame."""
        return rng_for(self.seed, self.corruption, self.severity, self.sequence, frame, self.camera)

    def camera_noise_seed(self, frame: int, stream: Stream) -> int:
        """The recorded seed of this camera's own noise field of one frame (rain streaks, sensor noise)."""
        return noise_seed_for(self.seed, self.corruption, self.severity, self.sequence, frame, self.camera, stream)
