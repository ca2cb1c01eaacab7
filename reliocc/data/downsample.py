"""Downsample voxel labels 1:2, 1:4, 1:8 by the SemanticKITTI / MonoScene rule.

Per block of ``factor**3`` voxels, with ``n_empty`` voxels of ``EMPTY`` and ``n_ignore`` of ``IGNORE``:

* if ``n_empty + n_ignore > empty_fraction * factor**3`` or the block holds no semantic voxel, the
  block is ``EMPTY`` when ``n_empty > n_ignore`` and ``IGNORE`` otherwise (a tie goes to ``IGNORE``);
* else the block takes the most frequent semantic label (1..254 except ``IGNORE``); a tie goes to
  the smallest id.

``empty_fraction=0.95`` is MonoScene's (SSCNet's) threshold. For ``factor=2`` it equals the plain
rule "most frequent non-empty, non-ignored label; empty if all empty; ignore if all ignored", since
0.95 * 8 = 7.6 means only a block with no semantic voxel is empty or ignored. ``empty_fraction=1.0``
keeps every block that holds any semantic voxel (the occupancy-preserving rule the synthetic
world's writer uses to go from its 0.2 m world to the stored grid).
"""

from __future__ import annotations

import numpy as np

from reliocc.classes import EMPTY, IGNORE
from reliocc.errors import ConfigError

__all__ = ["downsample_labels", "MONOSCENE_EMPTY_FRACTION"]

MONOSCENE_EMPTY_FRACTION = 0.95


def downsample_labels(labels: np.ndarray, factor: int, *, empty_fraction: float = MONOSCENE_EMPTY_FRACTION) -> np.ndarray:
    """Downsample (X, Y, Z) uint8 labels by ``factor`` along every axis.

    Args:
        labels: (X, Y, Z) integer labels in 0..255, ``IGNORE`` = 255; each dim divisible by ``factor``.
        factor: 1 (copy), 2, 4, 8, ... blocks are ``factor`` voxels along each axis.
        empty_fraction: blocks with more than this fraction of empty-or-ignored voxels are empty/ignored.

    Returns:
        (X/f, Y/f, Z/f) uint8 labels.
    """
    labels = np.asarray(labels)
    if labels.ndim != 3:
        raise ConfigError(f"labels must be (X, Y, Z), got shape {labels.shape}")
    if factor < 1 or any(n % factor for n in labels.shape):
        raise ConfigError(f"downsample factor {factor} does not divide the label grid {labels.shape}")
    if not 0.0 <= empty_fraction <= 1.0:
        raise ConfigError(f"empty_fraction must be in [0, 1], got {empty_fraction}")
    if labels.size and (labels.min() < 0 or labels.max() > IGNORE):
        raise ConfigError(f"labels must lie in 0..{IGNORE}")
    labels = labels.astype(np.uint8, copy=False)
    if factor == 1:
        return labels.copy()
    f = factor
    x, y, z = (n // f for n in labels.shape)
    # (x, f, y, f, z, f) -> (blocks, f^3)
    blocks = labels.reshape(x, f, y, f, z, f).transpose(0, 2, 4, 1, 3, 5).reshape(-1, f ** 3)
    n_empty = np.count_nonzero(blocks == EMPTY, axis=1)
    n_ignore = np.count_nonzero(blocks == IGNORE, axis=1)
    n_semantic = f ** 3 - n_empty - n_ignore
    out = np.where(n_empty > n_ignore, np.uint8(EMPTY), np.uint8(IGNORE))
    keep = (n_semantic > 0) & ~((n_empty + n_ignore) > empty_fraction * f ** 3)
    if keep.any():
        out[keep] = _most_frequent_semantic(blocks[keep])
    return out.reshape(x, y, z).astype(np.uint8)



def _most_frequent_semantic(blocks: np.ndarray) -> np.ndarray:
    """Most frequent label of each row other than EMPTY and IGNORE (ties -> smallest id), (N,) uint8."""
    num_blocks, size = blocks.shape
    present = np.bincount(blocks.reshape(-1), minlength=256) > 0
    present[[EMPTY, IGNORE]] = False
    values = np.flatnonzero(present).astype(np.uint8)  # sorted, so argmax ties go to the smallest id
    to_compact = np.where(present, np.cumsum(present) - 1, values.size)  # EMPTY/IGNORE -> a spare bin
    k = values.size + 1
    compact = to_compact[blocks.reshape(-1)]
    block_index = np.repeat(np.arange(num_blocks, dtype=np.int64), size)
    counts = np.bincount(block_index * k + compact, minlength=num_blocks * k).reshape(num_blocks, k)
    return values[counts[:, :-1].argmax(axis=1)]
