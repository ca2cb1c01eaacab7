"""A labelled contact sheet: one row per condition, one column per frame, to judge corruptions at a glance."""

from __future__ import annotations

from collections.abc import Sequence

import cv2
import numpy as np

from corruptions.errors import BadImage

LABEL_BAR_PX = 22
GAP_PX = 4
BACKGROUND = (24, 24, 24)


def _label(panel: np.ndarray, text: str) -> np.ndarray:
    """``panel`` (H, W, 3) uint8 with a dark bar on top holding ``text``."""
    bar = np.full((LABEL_BAR_PX, panel.shape[1], 3), BACKGROUND, dtype=np.uint8)
    cv2.putText(bar, text, (6, LABEL_BAR_PX - 7), cv2.FONT_HERSHEY_SIMPLEX, 0.5, (235, 235, 235), 1, cv2.LINE_AA)
    return np.concatenate([bar, panel], axis=0)


def contact_sheet(
    rows: Sequence[tuple[str, np.ndarray, Sequence[str]]],
    *,
    max_panel_width: int = 640,
) -> np.ndarray:
    """Grid image of ``rows`` = [(condition, frames (T, H, W, 3) uint8, T frame labels)], one T for all.

    Each panel is labelled "<condition>   <frame label>" and scaled down to ``max_panel_width``.

    Returns:
        (H', W', 3) uint8 RGB.
    """
    if not rows:
        raise BadImage("contact sheet needs at least one row")
    n = rows[0][1].shape[0]
    if any(frames.shape != rows[0][1].shape or len(labels) != n for _, frames, labels in rows):
        raise BadImage("contact sheet rows must hold frames of one shape, one label per frame")
    h, w = rows[0][1].shape[1:3]
    scale = min(1.0, max_panel_width / w)
    size = (max(1, round(w * scale)), max(1, round(h * scale)))
    gap_v = np.full((size[1] + LABEL_BAR_PX, GAP_PX, 3), BACKGROUND, dtype=np.uint8)
    lines = []
    for label, frames, frame_labels in rows:
        panels = []
        for frame, frame_label in zip(frames, frame_labels):
            small = frame if scale == 1.0 else cv2.resize(frame, size, interpolation=cv2.INTER_AREA)
            panels += [_label(small, f"{label}   {frame_label}"), gap_v]
        lines.append(np.concatenate(panels[:-1], axis=1))
    gap_h = np.full((GAP_PX, lines[0].shape[1], 3), BACKGROUND, dtype=np.uint8)
    out = []
    for line in lines:
        out += [line, gap_h]
    return np.concatenate(out[:-1], axis=0)
