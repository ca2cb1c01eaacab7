"""The ``clean`` condition: the identity, with a record like any corruption's."""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from corruptions.base import CorruptionSpec, NoFrameParams, Record, RigGroup, Window
from corruptions.keys import Keys
from corruptions.naming import CLEAN, CLEAN_SEVERITY

if TYPE_CHECKING:
    import torch

SEVERITY = CLEAN_SEVERITY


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


def apply_torch(frames: torch.Tensor, record: Record, depth: Any, intrinsics: Any) -> torch.Tensor:
    return frames.clone()


SPEC = CorruptionSpec(
    name=CLEAN,
    description="the unchanged frames",
    severity_type=CleanSeverity,
    sequence_params_type=CleanParams,
    frame_params_type=NoFrameParams,
    sample=sample,
    apply=apply,
    apply_torch=apply_torch,
    uses_depth=False,
    rig=rig,
)
