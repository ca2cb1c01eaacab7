"""Named random streams of a master seed: the one way the library derives seeds (no global RNG).

A stream is a master seed plus a path of names, e.g. ``(seed, "train", "order", epoch)``; its
``numpy.random.SeedSequence`` holds the seed and a stable 64-bit BLAKE2b hash of each name
(integers are used as they are), never Python's salted ``hash()``, so a stream depends on its
name only: not on call order, worker or thread count, or which other streams were drawn.

Streams in use (the second argument onward): ``("train", "order", epoch)`` sample order, ``("train", "noise", rank)`` eps / pairings / dropout
masks, ``("train", "loader")`` DataLoader worker seeds, ``("evaluate", "mc_dropout")`` MC-dropout
test masks, ``("calibrate", method)`` one offline method's fit, ``("synthetic", split, index,
stream, ...)`` the synthetic world (its layout, each camera's sensor noise of a frame),
``("bootstrap", ...)`` the report's resampling of the val scans. Initial weights are drawn from
``torch.Generator().manual_seed(seed)`` (``reliocc.models.factory``). The corruptions package keeps its
own keyed generators (``corruptions.keys``): it is standalone, and its keys are part of the
records it replays.
"""

from __future__ import annotations

import hashlib

from typing import TYPE_CHECKING

import numpy as np

if TYPE_CHECKING:
    import torch

MAX_SEED = 2**63 - 1


def _word(name: str | int) -> int:
    if isinstance(name, bool):
        raise TypeError(f"stream names are strings or integers, got {name!r}")
    if isinstance(name, (int, np.integer)):
        if name < 0:
            raise ValueError(f"integer stream names must be >= 0, got {name}")
        return int(name)
    return int.from_bytes(hashlib.blake2b(str(name).encode("utf-8"), digest_size=8).digest(), "little")


def seed_sequence(seed: int, *names: str | int) -> np.random.SeedSequence:
    """The SeedSequence of stream ``names`` of master ``seed`` (0 <= seed < 2**63)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or not 0 <= int(seed) <= MAX_SEED:
        raise ValueError(f"seed must be an integer in [0, 2**63 - 1]; got {seed!r}")
    return np.random.SeedSequence([int(seed), *[_word(n) for n in names]])


def stream_seed(seed: int, *names: str | int) -> int:
    """A 63-bit integer seed of stream ``names`` (for ``torch.Generator.manual_seed``)."""
    return int(seed_sequence(seed, *names).generate_state(1, np.uint64)[0]) & MAX_SEED


def numpy_rng(seed: int, *names: str | int) -> np.random.Generator:
    """A fresh PCG64 generator of stream ``names``."""
    return np.random.Generator(np.random.PCG64(seed_sequence(seed, *names)))


def torch_generator(seed: int, *names: str | int, device: str | torch.device = "cpu") -> torch.Generator:
    """A ``torch.Generator`` on ``device`` seeded from stream ``names`` (torch is imported here only,
    so that the numpy streams, e.g. the synthetic world's, do not load it)."""
    import torch

    return torch.Generator(device=device).manual_seed(stream_seed(seed, *names))


SEED_FOLDER_PREFIX = "seed"


def seed_folder(seed: int) -> str:
    """``seed3``: the folder level that holds training seed 3's checkpoints, logs, metrics, samples and
    states (``models/seed3/baseline.pt``, ``reports/metrics/clean/seed3/baseline.json``, ...)."""
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise ValueError(f"a training seed is an integer >= 0, got {seed!r}")
    return f"{SEED_FOLDER_PREFIX}{int(seed)}"


def parse_seed_folder(name: str) -> int | None:
    """The seed of a ``seed_folder`` name, None for any other name."""
    digits = name[len(SEED_FOLDER_PREFIX):] if name.startswith(SEED_FOLDER_PREFIX) else ""
    return int(digits) if digits.isdigit() and seed_folder(int(digits)) == name else None
