"""Where a depth-aware corruption's depth comes from, per camera, and the depth of a clean stereo pair.

Fog and rain need each pixel's distance along its ray. A camera's depth comes from, in this order:

- ``given``: ``--depth``, a folder holding ``depth_2/`` (and ``depth_3/``) like a sequence, or the
  depth files of camera 2 themselves (``FFFFFF.png`` uint16 mm, or ``.npy`` float metres);
- ``rendered``: the sequence's own ``depth_2/`` / ``depth_3/`` (the synthetic world writes them);
- ``stereo``: OpenCV SGBM of the clean rectified pair (``image_2`` + ``image_3``, P2/P3 of
  ``calib.txt``, the ``stereo`` settings of the params with ``num_disparities`` raised where the image is
  wider and they would not reach ``min_depth_m``: ``reliocc.stereo.settings.reaching``), the right
  camera matched mirrored; pixels
  without a match take the farther of their nearest matched neighbours in the row, and rows
  without any match are sky (:func:`fill_holes`);
- ``flat_road``: the corruptions' documented depth-free model (a flat road, the horizon and
  above at a fixed distance), only when the caller asks for it (``--flat-road-depth``).

A corruption that reads no depth records ``none``. Every records document says, per sequence and
camera, which source was used (:meth:`DepthSource.to_json`), so a replay can use the same.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import numpy as np

from reliocc.stereo.depth import right_stereo_depth, stereo_depth
from reliocc.stereo.settings import StereoSettings

__all__ = ["DEPTH_KINDS", "DepthSource", "fill_holes", "pair_depth"]

DEPTH_KINDS = ("given", "rendered", "stereo", "flat_road", "none")


@dataclass(frozen=True, slots=True, kw_only=True)
class DepthSource:
    """One camera's depth: ``kind`` of :data:`DEPTH_KINDS`; ``folder`` for given / rendered files;
    for ``stereo`` the other camera's frames (``partner``), whether this camera is the pair's right
    one, the baseline (metres) and the matcher settings."""

    kind: str
    folder: Path | None = None
    partner: Mapping[int, Path] | None = None
    right: bool = False
    baseline_m: float = 0.0
    settings: StereoSettings | None = None

    def __post_init__(self) -> None:
        if self.kind not in DEPTH_KINDS:
            raise ValueError(f"depth source must be one of {', '.join(DEPTH_KINDS)}; got {self.kind!r}")

    def to_json(self, relative_to: Path | None = None) -> dict[str, Any]:
        """What a records document says of it: ``{"source": kind}`` plus the folder (relative to
        ``relative_to`` when it lies inside, e.g. ``depth_2`` of a sequence) or the stereo settings."""
        out: dict[str, Any] = {"source": self.kind}
        if self.folder is not None:
            folder = Path(self.folder)
            if relative_to is not None and folder.is_relative_to(relative_to):
                folder = folder.relative_to(relative_to)
            out["folder"] = str(folder)
        if self.kind == "stereo" and self.settings is not None:
            out.update(view="right (mirrored pair)" if self.right else "left", baseline_m=self.baseline_m,
                       settings=asdict(self.settings), holes="farther matched neighbour in the row; rows without one: sky")
        return out


def fill_holes(depth: np.ndarray, valid: np.ndarray) -> np.ndarray:
    """Complete a stereo depth map for the corruptions: each pixel without a match takes the farther of
    the nearest matched pixels to its left and right in its row (occlusions belong to the background),
    one neighbour where the gap reaches the image border; a row without any match is sky (``inf``).

    Args:
        depth: (H, W) float metres along the ray; valid: (H, W) bool.

    Returns:
        (H, W) float32 metres, finite wherever the row has a match.
    """
    depth = np.asarray(depth, dtype=np.float32)
    valid = np.asarray(valid, dtype=bool)
    height, width = depth.shape
    columns = np.arange(width)[None, :]
    before = np.maximum.accumulate(np.where(valid, columns, -1), axis=1)
    after = np.minimum.accumulate(np.where(valid, columns, width)[:, ::-1], axis=1)[:, ::-1]
    rows = np.arange(height)[:, None]
    left = np.where(before >= 0, depth[rows, np.clip(before, 0, width - 1)], np.nan)
    right = np.where(after < width, depth[rows, np.clip(after, 0, width - 1)], np.nan)
    out = np.where(valid, depth, np.fmax(left, right))
    out[np.isnan(out)] = np.inf
    return out.astype(np.float32)


def pair_depth(image: np.ndarray, partner: np.ndarray, K: np.ndarray, source: DepthSource) -> np.ndarray:
    """Depth of ``image`` (H, W, 3) uint8 from it and its rectified ``partner``, holes filled
    (:func:`fill_holes`); ``K`` the (3, 3) intrinsics of ``image``'s camera. (H, W) float32 metres."""
    if source.settings is None:
        raise ValueError("a stereo depth source needs its matcher settings")
    if source.right:
        depth, valid = right_stereo_depth(partner, image, K, source.baseline_m, source.settings)
    else:
        depth, valid = stereo_depth(image, partner, K, source.baseline_m, source.settings)
    return fill_holes(depth, valid)
