"""Random generators keyed by (seed, corruption, severity, sequence, frame): no global state.

Every random draw of the package comes from a generator built here. The key is turned into a
``numpy.random.SeedSequence`` whose entropy holds the seed and a stable 64-bit BLAKE2b hash of
each string (never Python's ``hash()``, which is salted per process), so a draw depends on the
key only: not on call order, batch composition, worker or thread count.

- Sequence-level draws (sun position, fog airlight, rain angle) use ``spawn_key=(0,)``.
- Per-frame draws (drops, rain streak positions) use ``spawn_key=(1, frame)``.

Only ``Generator.random`` is used by the samplers; for PCG64 it is ``(raw >> 11) * 2**-53`` of the
raw stream, which numpy keeps stable, so records regenerate identically across numpy versions.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from corruptions.errors import BadParameter

if TYPE_CHECKING:
    import torch

_DOMAIN = 0x52454C494F434331  # "RELIOCC1": separates our keys from any other use of the seed
_SEQUENCE_SCOPE = 0
_FRAME_SCOPE = 1
MAX_SEED = 2**63 - 1


def stable_hash(text: str) -> int:
    """64-bit hash of ``text`` that is the same in every process and on every machine."""
    return int.from_bytes(hashlib.blake2b(text.encode("utf-8"), digest_size=8).digest(), "little")


def seed_sequence(
    seed: int, corruption: str, severity: str, sequence: str, frame: int | None = None
) -> np.random.SeedSequence:
    """The SeedSequence of one key; ``frame=None`` gives the sequence-level stream."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) <= MAX_SEED:
        raise BadParameter(f"seed must be an integer in [0, 2**63 - 1]; got {seed!r}")
    for name, value in (("corruption", corruption), ("severity", severity), ("sequence", sequence)):
        if not isinstance(value, str):
            raise BadParameter(f"{name} must be a string; got {value!r}")
    entropy = [_DOMAIN, int(seed), stable_hash(corruption), stable_hash(severity), stable_hash(sequence)]
    if frame is None:
        return np.random.SeedSequence(entropy, spawn_key=(_SEQUENCE_SCOPE,))
    if isinstance(frame, bool) or not isinstance(frame, (int, np.integer)) or int(frame) < 0:
        raise BadParameter(f"frame index must be a non-negative integer; got {frame!r}")
    return np.random.SeedSequence(entropy, spawn_key=(_FRAME_SCOPE, int(frame)))


def rng_for(
    seed: int, corruption: str, severity: str, sequence: str, frame: int | None = None
) -> np.random.Generator:
    """A fresh PCG64 generator for the key (the same key always gives the same stream)."""
    return np.random.Generator(np.random.PCG64(seed_sequence(seed, corruption, severity, sequence, frame)))


def noise_seed_for(seed: int, corruption: str, severity: str, sequence: str, frame: int) -> int:
    """A 63-bit integer derived from a frame key, stored in records to regenerate per-frame noise."""
    state = seed_sequence(seed, corruption, severity, sequence, frame).generate_state(1, np.uint64)
    return int(state[0]) & MAX_SEED


def noise_rng(noise_seed: int) -> np.random.Generator:
    """The generator of per-frame noise (e.g. rain streaks) recorded as ``noise_seed``."""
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
) -> torch.Generator:
    """The torch twin of :func:`rng_for`: a ``torch.Generator`` on ``device`` seeded from the key.

    The package's own torch backend draws nothing (it replays the numpy-sampled record), so its
    output matches the numpy backend; this generator is for callers who add torch-side noise.
    """
    import torch

    state = seed_sequence(seed, corruption, severity, sequence, frame).generate_state(1, np.uint64)
    generator = torch.Generator(device=device)
    generator.manual_seed(int(state[0]))
    return generator


@dataclass(frozen=True, slots=True, kw_only=True)
class Keys:
    """The key of one (seed, corruption, severity, sequence); frames are added per draw."""

    seed: int
    corruption: str
    severity: str
    sequence: str

    def __post_init__(self) -> None:
        seed_sequence(self.seed, self.corruption, self.severity, self.sequence)  # validates

    def sequence_rng(self) -> np.random.Generator:
        """Generator of the draws that stay put along the sequence."""
        return rng_for(self.seed, self.corruption, self.severity, self.sequence)

    def frame_rng(self, frame: int) -> np.random.Generator:
        """Generator of the draws of one stored frame (the same in any window that reads it)."""
        return rng_for(self.seed, self.corruption, self.severity, self.sequence, frame)

    def noise_seed(self, frame: int) -> int:
        """The recorded seed of a frame's noise field."""
        return noise_seed_for(self.seed, self.corruption, self.severity, self.sequence, frame)
