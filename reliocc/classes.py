"""SemanticKITTI semantic scene completion classes: ids, names, colours, label remapping.

The 20 training classes (0 = empty, 1..19 semantic) and the ``learning_map`` from raw
SemanticKITTI label ids, as published in ``semantic-kitti.yaml``. Raw ids that map to 0 other
than raw 0 ("unlabeled") are ignored (``IGNORE``); only raw 0 is ``EMPTY``.
"""

from __future__ import annotations

import numpy as np

EMPTY = 0
"""Training id of free space."""
IGNORE = 255
"""Training id of voxels that are invalid (never observed) or of an ignored raw class."""

CLASS_NAMES: tuple[str, ...] = (
    "empty", "car", "bicycle", "motorcycle", "truck", "other-vehicle", "person", "bicyclist",
    "motorcyclist", "road", "parking", "sidewalk", "other-ground", "building", "fence",
    "vegetation", "trunk", "terrain", "pole", "traffic-sign",
)
NUM_CLASSES = len(CLASS_NAMES)
"""S + 1 = 20: empty plus the 19 semantic classes."""
SEMANTIC_CLASSES = tuple(range(1, NUM_CLASSES))
"""The 19 classes the SemanticKITTI mIoU averages over."""

# Raw SemanticKITTI label id -> training id, before the "mapped to 0 means ignored" rule.
LEARNING_MAP: dict[int, int] = {
    0: 0, 1: 0, 10: 1, 11: 2, 13: 5, 15: 3, 16: 5, 18: 4, 20: 5, 30: 6, 31: 7, 32: 8,
    40: 9, 44: 10, 48: 11, 49: 12, 50: 13, 51: 14, 52: 0, 60: 9, 70: 15, 71: 16, 72: 17,
    80: 18, 81: 19, 99: 0, 252: 1, 253: 7, 254: 6, 255: 8, 256: 5, 257: 5, 258: 4, 259: 5,
}
UNLABELED_RAW = 0
"""The only raw id that becomes ``EMPTY``; other raw ids mapped to 0 become ``IGNORE``."""

# Raw ids the synthetic world writes, one per class (moving objects use the static ids).
RAW_ID: dict[str, int] = {
    "empty": 0, "car": 10, "bicycle": 11, "motorcycle": 15, "truck": 18, "other-vehicle": 20,
    "person": 30, "bicyclist": 31, "motorcyclist": 32, "road": 40, "parking": 44,
    "sidewalk": 48, "other-ground": 49, "building": 50, "fence": 51, "vegetation": 70,
    "trunk": 71, "terrain": 72, "pole": 80, "traffic-sign": 81,
}

# RGB colours per training id (the palette SSC visualisations use), IGNORE drawn separately.
CLASS_COLORS = np.array(
    [
        [0, 0, 0], [100, 150, 245], [100, 230, 245], [30, 60, 150], [80, 30, 180],
        [100, 80, 250], [255, 30, 30], [255, 40, 200], [150, 30, 90], [255, 0, 255],
        [255, 150, 255], [75, 0, 75], [175, 0, 75], [255, 200, 0], [255, 120, 50],
        [0, 175, 0], [135, 60, 0], [150, 240, 80], [255, 240, 150], [255, 0, 0],
    ],
    dtype=np.uint8,
)
IGNORE_COLOR = np.array([128, 128, 128], dtype=np.uint8)


def remap_lut() -> np.ndarray:
    """Lookup table raw id -> training id, shape (65536,) uint8.

    Raw ids absent from ``LEARNING_MAP`` map to ``IGNORE`` here; readers that must reject
    unknown ids check ``known_raw_ids()`` first.
    """
    lut = np.full(1 << 16, IGNORE, dtype=np.uint8)
    for raw, train in LEARNING_MAP.items():
        lut[raw] = IGNORE if (train == EMPTY and raw != UNLABELED_RAW) else train
    return lut


def known_raw_ids() -> np.ndarray:
    """Sorted array of the raw label ids ``LEARNING_MAP`` knows."""
    return np.array(sorted(LEARNING_MAP), dtype=np.uint16)
