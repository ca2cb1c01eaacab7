"""What every corruption shares: the sampled record, the corruption protocol, input checks.

A corruption is applied in two steps:

1. ``sample(keys, window, severity) -> Record``: every random draw, from generators keyed by
   (seed, corruption, severity, sequence[, camera], frame), into a frozen, JSON-serialisable
   record of one camera of one sequence.
2. ``apply(frames, record, depth=None, intrinsics=None) -> frames``: a pure function of its
   arguments; ``apply(frames, record_from_json(record.to_json()))`` gives the same bytes.

Shapes: frames ``(T, H, W, 3)`` uint8 RGB, oldest first; depth ``(T, H, W)`` float metres along
the ray, ``inf`` for sky; intrinsics ``(3, 3)`` pixels of the given frames.

Each corruption also states, per group of its record's fields, whether the cameras of a rig
share the draw (drawn from the camera-less key, identical in every camera's record) or draw it
per camera (:class:`RigGroup`).
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

import numpy as np

from corruptions.errors import BadImage, BadParameter, BadRecord
from corruptions.keys import DEFAULT_CAMERA, Keys
from corruptions.naming import SEVERITY_NAME, check_severity_name  # noqa: F401 - re-exported; the grammar lives there

RECORD_FORMAT = 3  # 3: 2 replayed by instruction-set-exact maths and the 8-bit noise field; 2: a camera per
# record, per-frame sensor-noise seeds; 1 (no camera). Formats 1 and 2 are refused, each with its reason.
MIN_SIDE_PX = 4
SHARED = "shared"
PER_CAMERA = "per_camera"


@dataclass(frozen=True, slots=True, kw_only=True)
class Window:
    """Which stored frames of which sequence a call covers (absolute frame indices, oldest first)."""

    sequence: str
    frames: tuple[int, ...]

    def __post_init__(self) -> None:
        if not isinstance(self.sequence, str) or not self.sequence:
            raise BadParameter(f"sequence id must be a non-empty string; got {self.sequence!r}")
        frames = tuple(self.frames)
        if not frames:
            raise BadParameter(f"sequence {self.sequence}: a window needs at least one frame index")
        for f in frames:
            if isinstance(f, bool) or not isinstance(f, (int, np.integer)) or f < 0:
                raise BadParameter(f"sequence {self.sequence}: frame indices must be integers >= 0; got {f!r}")
        if len(set(frames)) != len(frames):
            raise BadParameter(f"sequence {self.sequence}: frame indices repeat in {list(frames)}")
        object.__setattr__(self, "frames", tuple(int(f) for f in frames))


@dataclass(frozen=True, slots=True, kw_only=True)
class NoFrameParams:
    """Per-frame parameters of a corruption that draws nothing per frame."""


@dataclass(frozen=True, slots=True, kw_only=True)
class RigGroup:
    """A group of record fields and whether the cameras of a rig share their draw.

    Attributes:
        name: the group's name in the ``rig`` section of ``records.json`` (``medium``, ``streaks``).
        sharing: ``shared`` (drawn from the camera-less key: equal in every camera's record) or
            ``per_camera`` (keyed by the camera too).
        sequence_fields: fields of the record's ``sequence_params`` in the group.
        frame_fields: fields of each entry of the record's ``frame_params`` in the group.
    """

    name: str
    sharing: str
    sequence_fields: tuple[str, ...] = ()
    frame_fields: tuple[str, ...] = ()

    def __post_init__(self) -> None:
        if self.sharing not in (SHARED, PER_CAMERA):
            raise BadParameter(f"rig group {self.name}: sharing must be {SHARED} or {PER_CAMERA}; got {self.sharing!r}")

    def fields(self) -> list[str]:
        """``sequence_params.<field>`` and ``frame_params.<field>`` names of the group."""
        return [f"sequence_params.{f}" for f in self.sequence_fields] + [f"frame_params.{f}" for f in self.frame_fields]


@dataclass(frozen=True, slots=True, kw_only=True)
class Record:
    """Everything ``apply`` needs: the sampled parameters of one window of one sequence, one camera.

    ``sequence_params`` stay put along the sequence; ``frame_params[i]`` belongs to stored frame
    ``frames[i]``. For ``clean`` the severity is ``"none"``. ``camera`` is the camera of the rig
    whose frames the record corrupts (``image_2``, ``image_3``).
    """

    corruption: str
    severity: str
    seed: int
    sequence: str
    frames: tuple[int, ...]
    sequence_params: Any
    frame_params: tuple[Any, ...]
    camera: str = DEFAULT_CAMERA
    format: int = RECORD_FORMAT

    def __post_init__(self) -> None:
        if not isinstance(self.camera, str) or not self.camera:
            raise BadRecord(f"record {self.condition}/{self.sequence}: camera id must be a non-empty string; got {self.camera!r}")
        if len(self.frames) != len(self.frame_params):
            raise BadRecord(
                f"record {self.condition}/{self.sequence}: {len(self.frames)} frames but "
                f"{len(self.frame_params)} frame parameter entries"
            )

    @property
    def condition(self) -> str:
        """``clean`` or ``<corruption>-<severity>``."""
        return "clean" if self.corruption == "clean" else f"{self.corruption}-{self.severity}"

    def dropped(self) -> tuple[bool, ...]:
        """The drop pattern: True where a frame was lost (only frame_drop ever drops)."""
        return tuple(bool(getattr(p, "dropped", False)) for p in self.frame_params)

    def subset(self, frames: Sequence[int]) -> Record:
        """The record of some of its frames, in the given order."""
        index = {f: i for i, f in enumerate(self.frames)}
        missing = [f for f in frames if f not in index]
        if missing:
            raise BadRecord(f"record {self.condition}/{self.sequence}/{self.camera} holds no parameters for frames {missing[:5]}")
        return dataclasses.replace(
            self, frames=tuple(int(f) for f in frames), frame_params=tuple(self.frame_params[index[f]] for f in frames)
        )

    def merged(self, other: Record) -> Record:
        """This record extended by another window of the same sequence, camera and condition."""
        if (other.corruption, other.severity, other.seed, other.sequence, other.camera, other.sequence_params) != (
            self.corruption, self.severity, self.seed, self.sequence, self.camera, self.sequence_params
        ):
            raise BadRecord(
                f"cannot merge records of {self.condition}/{self.sequence}/{self.camera} and "
                f"{other.condition}/{other.sequence}/{other.camera}"
            )
        params = dict(zip(self.frames, self.frame_params))
        for f, p in zip(other.frames, other.frame_params):
            if f in params and params[f] != p:
                raise BadRecord(f"records of {self.condition}/{self.sequence} disagree on frame {f}")
            params[f] = p
        frames = tuple(sorted(params))
        return dataclasses.replace(self, frames=frames, frame_params=tuple(params[f] for f in frames))

    def to_json(self) -> dict[str, Any]:
        """A plain dict (lists, numbers, strings) that :func:`corruptions.record_from_json` reads back."""
        return {
            "format": self.format,
            "corruption": self.corruption,
            "severity": self.severity,
            "condition": self.condition,
            "seed": self.seed,
            "sequence": self.sequence,
            "camera": self.camera,
            "frames": list(self.frames),
            "sequence_params": to_jsonable(self.sequence_params),
            "frame_params": [to_jsonable(p) for p in self.frame_params],
            "dropped": list(self.dropped()),
        }


def to_jsonable(obj: Any) -> Any:
    """A frozen dataclass (or tuple of them) as nested dicts and lists."""
    if dataclasses.is_dataclass(obj) and not isinstance(obj, type):
        return {f.name: to_jsonable(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, (tuple, list)):
        return [to_jsonable(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


def _tuples(value: Any) -> Any:
    if isinstance(value, list):
        return tuple(_tuples(v) for v in value)
    return value


def from_jsonable(cls: type, obj: Any, where: str) -> Any:
    """Rebuild a flat frozen dataclass from :func:`to_jsonable` output (lists become tuples)."""
    if not isinstance(obj, Mapping):
        raise BadRecord(f"{where}: expected a mapping for {cls.__name__}; got {type(obj).__name__}")
    names = {f.name for f in dataclasses.fields(cls)}
    unknown = sorted(set(obj) - names)
    missing = sorted(names - set(obj))
    if unknown or missing:
        raise BadRecord(f"{where}: {cls.__name__} has unknown keys {unknown} / missing keys {missing}")
    try:
        return cls(**{k: _tuples(v) for k, v in obj.items()})
    except (TypeError, ValueError) as exc:
        raise BadRecord(f"{where}: invalid {cls.__name__}: {exc}".splitlines()[0]) from None


def check_number(where: str, value: Any, lo: float, hi: float, *, integer: bool = False) -> None:
    """``lo <= value <= hi`` (a finite real, or an integer when asked), else BadParameter."""
    ok_type = isinstance(value, (int, np.integer)) if integer else isinstance(value, (int, float, np.floating, np.integer))
    if isinstance(value, bool) or not ok_type or not (lo <= value <= hi):
        kind = "an integer" if integer else "a number"
        raise BadParameter(f"{where} must be {kind} in [{lo}, {hi}]; got {value!r}")


def check_flag(where: str, value: Any) -> None:
    """A severity switch must be a real bool (YAML ``true`` / ``false``), else BadParameter."""
    if not isinstance(value, (bool, np.bool_)):
        raise BadParameter(f"{where} must be true or false; got {value!r}")


def check_interval(where: str, pair: Any, lo: float, hi: float, *, integer: bool = False) -> None:
    """``(a, b)`` with ``lo <= a <= b <= hi``, else BadParameter."""
    if not isinstance(pair, tuple) or len(pair) != 2:
        raise BadParameter(f"{where} must be a pair [low, high]; got {pair!r}")
    check_number(f"{where}[0]", pair[0], lo, hi, integer=integer)
    check_number(f"{where}[1]", pair[1], lo, hi, integer=integer)
    if pair[0] > pair[1]:
        raise BadParameter(f"{where} must have low <= high; got {list(pair)}")


def check_frames(frames: Any) -> tuple[int, int, int]:
    """Validate ``(T, H, W, 3)`` uint8 frames and return (T, H, W)."""
    if not isinstance(frames, np.ndarray):
        raise BadImage(f"frames must be a numpy array (T, H, W, 3) uint8; got {type(frames).__name__}")
    if frames.dtype != np.uint8:
        raise BadImage(f"frames must have dtype uint8; got {frames.dtype}")
    if frames.ndim != 4 or frames.shape[-1] != 3:
        raise BadImage(f"frames must have shape (T, H, W, 3); got {tuple(frames.shape)}")
    t, h, w = frames.shape[:3]
    if t < 1 or h < MIN_SIDE_PX or w < MIN_SIDE_PX:
        raise BadImage(f"frames need T >= 1 and H, W >= {MIN_SIDE_PX} px; got {tuple(frames.shape)}")
    return t, h, w


def check_depth(depth: Any, shape: tuple[int, int, int]) -> np.ndarray | None:
    """Validate ``(T, H, W)`` depth in metres (``inf`` = sky) against the frames; float32 result."""
    if depth is None:
        return None
    if not isinstance(depth, np.ndarray):
        raise BadImage(f"depth must be a numpy array (T, H, W) of metres; got {type(depth).__name__}")
    if depth.shape != shape:
        raise BadImage(f"depth must have shape {shape} (T, H, W) like the frames; got {tuple(depth.shape)}")
    if not np.issubdtype(depth.dtype, np.floating):
        raise BadImage(f"depth must be floating point metres; got dtype {depth.dtype}")
    depth = depth.astype(np.float32, copy=False)
    if not (depth >= 0).all():  # NaN fails the comparison too
        raise BadImage("depth must be >= 0 metres (inf for sky); found NaN or negative values")
    return depth


def check_intrinsics(intrinsics: Any) -> np.ndarray | None:
    """Validate a (3, 3) pinhole matrix with positive focal lengths; float64 result."""
    if intrinsics is None:
        return None
    k = np.asarray(intrinsics, dtype=np.float64)
    if k.shape != (3, 3) or not np.isfinite(k).all() or k[0, 0] <= 0 or k[1, 1] <= 0:
        raise BadImage(f"intrinsics must be a finite (3, 3) matrix with fx, fy > 0; got shape {k.shape}")
    return k


def check_record_fits(record: Record, n_frames: int, corruption: str) -> None:
    """The record must be of this corruption and hold one entry per frame."""
    if record.corruption != corruption:
        raise BadRecord(f"record is for {record.corruption!r}, not {corruption!r}")
    if len(record.frames) != n_frames:
        raise BadRecord(
            f"record {record.condition}/{record.sequence}/{record.camera} covers {len(record.frames)} frames; got {n_frames} frames"
        )


class Sampler(Protocol):
    def __call__(self, keys: Keys, window: Window, severity: Any) -> tuple[Any, tuple[Any, ...]]: ...


class NumpyApply(Protocol):
    def __call__(
        self, frames: np.ndarray, record: Record, depth: np.ndarray | None, intrinsics: np.ndarray | None
    ) -> np.ndarray: ...


@dataclass(frozen=True, slots=True, kw_only=True)
class CorruptionSpec:
    """One corruption: its severity table type, record parameter types, sampler, rig rule and two backends.

    Each corruption module ``corruptions.<name>`` builds its own ``SPEC`` from its own functions
    (the torch ``apply_torch`` imports torch when called, so numpy users never load it);
    :mod:`corruptions.registry` collects them. ``sample`` returns (sequence_params, frame_params per window frame) for the camera of its
    keys; ``apply`` works on uint8 ``(T, H, W, 3)`` numpy frames; ``apply_torch`` on float
    ``(T, 3, H, W)`` tensors in [0, 1]; ``rig(sequence_params)`` gives the groups of the record's
    fields and whether the cameras share each (every field in exactly one group).
    """

    name: str
    description: str
    severity_type: type
    sequence_params_type: type
    frame_params_type: type
    sample: Sampler
    apply: NumpyApply
    apply_torch: Callable[..., Any]
    uses_depth: bool
    rig: Callable[[Any], tuple[RigGroup, ...]]
