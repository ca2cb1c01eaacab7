"""The ``clean`` condition: the identity, with a record like any corruption's."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from corruptions.base import NoFrameParams, Record, RigGroup, Window
from corruptions.keys import Keys

SEVERITY = "none"


@dataclass(frozen=True, slots=True, kw_only=True)
class CleanSeverity:
    """``clean`` has a single level with no parameters."""


@dataclass(frozen=True, slots=True, kw_only=True)
class CleanParams:
    """Nothing is sampled."""


def rig(params: CleanParams) -> tuple[RigGroup, ...]:
    """Nothing is drawn, nothing to share."""
    return ()


def sample(keys: Keys, window: Window, severity: CleanSeverity) -> tuple[CleanParams, tuple[NoFrameParams, ...]]:
    return CleanParams(), tuple(NoFrameParams() for _ in window.frames)


def apply(frames: np.ndarray, record: Record, depth: np.ndarray | None, intrinsics: np.ndarray | None) -> np.ndarray:
    return frames.copy()
