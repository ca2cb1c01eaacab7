"""The package's front door: sample a record, apply it (numpy or torch), read a record back."""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from corruptions.base import (
    RECORD_FORMAT,
    Record,
    Window,
    check_depth,
    check_frames,
    check_intrinsics,
    check_record_fits,
    check_severity_name,
    from_jsonable,
    to_jsonable,
)
from corruptions.errors import BadParameter, BadRecord
from corruptions.keys import Keys
from corruptions import clean
from corruptions.registry import CLEAN, get

if TYPE_CHECKING:
    import torch


def sample(
    corruption: str,
    severity_name: str,
    severity: Any,
    *,
    seed: int,
    sequence: str,
    frames: Sequence[int],
) -> Record:
    """Draw every random parameter of ``corruption`` at one level for stored ``frames`` of ``sequence``.

    Args:
        corruption: a registry name or ``clean``.
        severity_name: the level's name (``weak``, ``strong``, ...); part of the random key.
        severity: the level's table, the corruption's severity dataclass (ignored for clean).
        seed: the corruptions seed, 0 <= seed < 2**63.
        sequence: the sequence id (``"08"``).
        frames: absolute stored frame indices, oldest first.

    Returns:
        A frozen, JSON-serialisable record; the same arguments always give the same record, and
        frame ``k``'s entry is the same in every window that holds ``k``.
    """
    spec = get(corruption)
    if corruption == CLEAN:
        severity_name, severity = clean.SEVERITY, clean.CleanSeverity()
    check_severity_name(severity_name)
    if not isinstance(severity, spec.severity_type):
        raise BadParameter(
            f"{corruption}: severity table must be a {spec.severity_type.__name__}; got {type(severity).__name__}"
        )
    window = Window(sequence=sequence, frames=tuple(frames))
    keys = Keys(seed=seed, corruption=corruption, severity=severity_name, sequence=sequence)
    sequence_params, frame_params = spec.sample(keys, window, severity)
    return Record(
        corruption=corruption,
        severity=severity_name,
        seed=int(seed),
        sequence=sequence,
        frames=window.frames,
        sequence_params=sequence_params,
        frame_params=tuple(frame_params),
    )


def apply(
    frames: np.ndarray,
    record: Record,
    *,
    depth: np.ndarray | None = None,
    intrinsics: np.ndarray | None = None,
) -> np.ndarray:
    """Apply a record to (T, H, W, 3) uint8 RGB frames (OpenCV/numpy reference backend).

    Args:
        frames: (T, H, W, 3) uint8, ``frames[i]`` is stored frame ``record.frames[i]``.
        record: from :func:`sample` or :func:`record_from_json`.
        depth: optional (T, H, W) float metres along the ray, inf for sky (fog and rain use it).
        intrinsics: optional (3, 3) pixels of these frames (depth-free fallback of fog and rain).

    Returns:
        (T, H, W, 3) uint8, a new array; the same inputs always give the same bytes.
    """
    shape = check_frames(frames)
    check_record_fits(record, shape[0], record.corruption)
    spec = get(record.corruption)
    d = check_depth(depth, shape)
    k = check_intrinsics(intrinsics)
    return spec.apply(frames, record, d, k)


def apply_torch(
    frames: torch.Tensor,
    record: Record,
    *,
    depth: torch.Tensor | np.ndarray | None = None,
    intrinsics: np.ndarray | None = None,
) -> torch.Tensor:
    """Apply a record to float (T, 3, H, W) frames in [0, 1] on any device (torch/kornia backend).

    Matches :func:`apply` within ``torch_ops.PARITY_TOLERANCE`` grey levels after quantisation.
    """
    from corruptions import torch_ops

    t, h, w = torch_ops.check_frames(frames)
    check_record_fits(record, t, record.corruption)
    d = torch_ops.check_depth(depth, (t, h, w), frames.device)
    k = check_intrinsics(intrinsics)
    return get(record.corruption).apply_torch(frames, record, d, k)


def corrupt(
    frames: np.ndarray,
    corruption: str,
    severity_name: str,
    severity: Any,
    *,
    seed: int,
    sequence: str,
    frame_indices: Sequence[int] | None = None,
    depth: np.ndarray | None = None,
    intrinsics: np.ndarray | None = None,
) -> tuple[np.ndarray, Record]:
    """:func:`sample` then :func:`apply`; ``frame_indices`` default to 0..T-1."""
    t = check_frames(frames)[0]
    indices = list(range(t)) if frame_indices is None else list(frame_indices)
    record = sample(corruption, severity_name, severity, seed=seed, sequence=sequence, frames=indices)
    return apply(frames, record, depth=depth, intrinsics=intrinsics), record


def record_from_json(obj: Mapping[str, Any]) -> Record:
    """Rebuild a record from :meth:`Record.to_json` output.

    Raises:
        BadRecord: a missing or unknown key, another format version, or values of the wrong kind.
    """
    if not isinstance(obj, Mapping):
        raise BadRecord(f"a record must be a mapping; got {type(obj).__name__}")
    required = ("format", "corruption", "severity", "seed", "sequence", "frames", "sequence_params", "frame_params")
    missing = [k for k in required if k not in obj]
    if missing:
        raise BadRecord(f"record lacks keys {missing}")
    if obj["format"] != RECORD_FORMAT:
        raise BadRecord(f"record format {obj['format']!r} is not supported; expected {RECORD_FORMAT}")
    try:
        spec = get(obj["corruption"])
    except KeyError as exc:
        raise BadRecord(str(exc)) from None
    where = f"record {obj['corruption']}/{obj['sequence']}"
    if not isinstance(obj["frame_params"], list) or not isinstance(obj["frames"], list):
        raise BadRecord(f"{where}: frames and frame_params must be lists")
    if len(obj["frame_params"]) != len(obj["frames"]):
        raise BadRecord(f"{where}: {len(obj['frames'])} frames but {len(obj['frame_params'])} frame_params")
    try:
        window = Window(sequence=obj["sequence"], frames=tuple(obj["frames"]))
    except BadParameter as exc:
        raise BadRecord(f"{where}: {exc}") from None
    return Record(
        corruption=spec.name,
        severity=str(obj["severity"]),
        seed=int(obj["seed"]),
        sequence=window.sequence,
        frames=window.frames,
        sequence_params=from_jsonable(spec.sequence_params_type, obj["sequence_params"], where),
        frame_params=tuple(
            from_jsonable(spec.frame_params_type, p, f"{where} frame {f}") for f, p in zip(obj["frames"], obj["frame_params"])
        ),
    )


def records_document(
    corruption: str, severity_name: str, severity: Any, seed: int, records: Mapping[str, Record]
) -> dict[str, Any]:
    """The ``records.json`` of a corrupted output: the condition, its table, and one record per sequence."""
    first = next(iter(records.values()), None)
    condition = first.condition if first is not None else ("clean" if corruption == CLEAN else f"{corruption}-{severity_name}")
    return {
        "format": RECORD_FORMAT,
        "condition": condition,
        "corruption": corruption,
        "severity": severity_name,
        "seed": int(seed),
        "severity_table": to_jsonable(severity),
        "sequences": {sequence: record.to_json() for sequence, record in records.items()},
    }


def records_from_document(document: Mapping[str, Any]) -> dict[str, Record]:
    """Sequence id -> record, from a ``records.json`` written with :func:`records_document`.

    Raises:
        BadRecord: not such a document.
    """
    if not isinstance(document, Mapping) or not isinstance(document.get("sequences"), Mapping):
        raise BadRecord("a records document must be a mapping with a 'sequences' mapping")
    if document.get("format") != RECORD_FORMAT:
        raise BadRecord(f"records format {document.get('format')!r} is not supported; expected {RECORD_FORMAT}")
    return {str(sequence): record_from_json(obj) for sequence, obj in document["sequences"].items()}
