"""Frame drop: sensor failure. Each stored frame is lost with probability ``probability``.

The loss of frame ``k`` is drawn from the generator of (seed, corruption, severity, sequence, k),
so a frame is lost or kept whatever window reads it. A lost frame becomes black (``mode:
black``, as RoboBEV and MultiCorrupt do), or repeats the last kept frame of the sequence before
it (``mode: stale``, a frozen driver buffer; black when no earlier frame was kept). The pattern is
in the record (``Record.dropped()``), for model inputs and reports.

Rig: by default a lost frame is a lost RIG frame (the synchronised capture of every camera is
lost together; the drop is drawn from the camera-less key). With ``per_camera: true`` each
camera loses frames on its own (drawn from the key with the camera, as RoboBEV's FrameLost drops
each camera independently). A stale frame repeats the last frame *that camera* kept, so stale
mode is consistent per camera in both settings.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

import numpy as np

from corruptions.base import PER_CAMERA, SHARED, CorruptionSpec, Record, RigGroup, Window, check_flag, check_number
from corruptions.errors import BadImage, BadParameter
from corruptions.keys import Keys

if TYPE_CHECKING:
    import torch

MODES = ("black", "stale")


@dataclass(frozen=True, slots=True, kw_only=True)
class FrameDropSeverity:
    """One frame-drop level.

    Attributes:
        probability: loss probability per frame (0..1).
        mode: what a lost frame shows, ``black`` or ``stale``.
        per_camera: False: a lost frame is lost by every camera of the rig; True: each camera
            loses frames independently.
    """

    probability: float
    mode: str
    per_camera: bool = False

    def __post_init__(self) -> None:
        check_number("frame_drop.probability", self.probability, 0.0, 1.0)
        if self.mode not in MODES:
            raise BadParameter(f"frame_drop.mode must be one of {', '.join(MODES)}; got {self.mode!r}")
        check_flag("frame_drop.per_camera", self.per_camera)


@dataclass(frozen=True, slots=True, kw_only=True)
class FrameDropParams:
    """The level applied to the sequence."""

    probability: float
    mode: str
    per_camera: bool


@dataclass(frozen=True, slots=True, kw_only=True)
class FrameDropFrameParams:
    """One frame: lost or not; for a lost frame in stale mode, the stored frame it repeats (or None)."""

    dropped: bool
    source: int | None


def rig(params: FrameDropParams) -> tuple[RigGroup, ...]:
    """The level is shared; the drops (and stale sources) are shared or per camera as the level says."""
    return (
        RigGroup(name="level", sharing=SHARED, sequence_fields=("probability", "mode", "per_camera")),
        RigGroup(name="drops", sharing=PER_CAMERA if params.per_camera else SHARED, frame_fields=("dropped", "source")),
    )


def is_dropped(keys: Keys, frame: int, probability: float, per_camera: bool = False) -> bool:
    """Whether stored frame ``frame`` is lost (one uniform draw of its own generator, the rig's or the camera's)."""
    rng = keys.camera_frame_rng(frame) if per_camera else keys.frame_rng(frame)
    return bool(rng.random() < probability)


def sample(
    keys: Keys, window: Window, severity: FrameDropSeverity
) -> tuple[FrameDropParams, tuple[FrameDropFrameParams, ...]]:
    """Draw each window frame's loss; for stale frames walk back to the last frame this camera kept."""
    p = float(severity.probability)
    per_camera = bool(severity.per_camera)
    memo: dict[int, bool] = {}

    def dropped(frame: int) -> bool:
        if frame not in memo:
            memo[frame] = is_dropped(keys, frame, p, per_camera)
        return memo[frame]

    entries = []
    for frame in window.frames:
        if not dropped(frame):
            entries.append(FrameDropFrameParams(dropped=False, source=None))
            continue
        source = None
        if severity.mode == "stale":
            j = frame - 1
            while j >= 0 and dropped(j):
                j -= 1
            source = j if j >= 0 else None
        entries.append(FrameDropFrameParams(dropped=True, source=source))
    return FrameDropParams(probability=p, mode=severity.mode, per_camera=per_camera), tuple(entries)


def source_positions(record: Record) -> list[int | None]:
    """For each window frame, the window position whose clean pixels it shows (None = black).

    Raises:
        BadImage: a stale frame repeats a stored frame that is not in the window.
    """
    position = {f: i for i, f in enumerate(record.frames)}
    out: list[int | None] = []
    for i, (frame, fp) in enumerate(zip(record.frames, record.frame_params)):
        if not fp.dropped:
            out.append(i)
        elif fp.source is None:
            out.append(None)
        elif fp.source in position:
            out.append(position[fp.source])
        else:
            raise BadImage(
                f"frame_drop stale: frame {frame} of sequence {record.sequence} ({record.camera}) repeats frame {fp.source}, "
                f"which is not among the given frames; pass frames from {fp.source} on"
            )
    return out


def apply(
    frames: np.ndarray, record: Record, depth: np.ndarray | None, intrinsics: np.ndarray | None
) -> np.ndarray:
    """Black or stale frames where the record says lost; kept frames unchanged."""
    out = np.zeros_like(frames)
    for i, src in enumerate(source_positions(record)):
        if src is not None:
            out[i] = frames[src]
    return out


def apply_torch(frames: torch.Tensor, record: Record, depth: Any, intrinsics: Any) -> torch.Tensor:
    """Twin of :func:`apply` on float (T, 3, H, W) tensors."""
    import torch

    out = torch.zeros_like(frames)
    for i, src in enumerate(source_positions(record)):
        if src is not None:
            out[i] = frames[src]
    return out


SPEC = CorruptionSpec(
    name="frame_drop",
    description="sensor failure: each frame lost with a probability, black or stale",
    severity_type=FrameDropSeverity,
    sequence_params_type=FrameDropParams,
    frame_params_type=FrameDropFrameParams,
    sample=sample,
    apply=apply,
    apply_torch=apply_torch,
    uses_depth=False,
    rig=rig,
)
