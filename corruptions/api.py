"""The package's front door: sample a record, apply it (OpenCV or kornia backend), read records back."""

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
from corruptions.keys import DEFAULT_CAMERA, Keys, check_camera
from corruptions import clean
from corruptions.registry import CLEAN, get
from corruptions.rig import check_rig, rig_section

if TYPE_CHECKING:
    import torch

BACKENDS = ("opencv", "kornia")
STEREO_CAMERAS = ("image_2", "image_3")  # KITTI's rectified colour pair: left (P2), right (P3)


def sample(
    corruption: str,
    severity_name: str,
    severity: Any,
    *,
    seed: int,
    sequence: str,
    frames: Sequence[int],
    camera: str = DEFAULT_CAMERA,
) -> Record:
    """Draw every random parameter of ``corruption`` at one level for stored ``frames`` of one camera of ``sequence``.

    Args:
        corruption: a registry name or ``clean``.
        severity_name: the level's name (``weak``, ``strong``, ...); part of the random key.
        severity: the level's table, the corruption's severity dataclass (ignored for clean).
        seed: the corruptions seed, 0 <= seed < 2**63.
        sequence: the sequence id (``"08"``).
        frames: absolute stored frame indices, oldest first.
        camera: the camera of the rig (``image_2`` left, ``image_3`` right); the draws the cameras
            share (see the corruption's ``rig`` groups) do not depend on it.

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
    check_camera(camera)
    window = Window(sequence=sequence, frames=tuple(frames))
    keys = Keys(seed=seed, corruption=corruption, severity=severity_name, sequence=sequence, camera=camera)
    sequence_params, frame_params = spec.sample(keys, window, severity)
    return Record(
        corruption=corruption,
        severity=severity_name,
        seed=int(seed),
        sequence=sequence,
        camera=camera,
        frames=window.frames,
        sequence_params=sequence_params,
        frame_params=tuple(frame_params),
    )


def sample_rig(
    corruption: str,
    severity_name: str,
    severity: Any,
    *,
    seed: int,
    sequence: str,
    frames: Sequence[int],
    cameras: Sequence[str] = STEREO_CAMERAS,
) -> dict[str, Record]:
    """:func:`sample` for every camera of a rig: ``{camera: record}``, agreeing on every shared draw."""
    if isinstance(cameras, str) or not cameras or len(set(cameras)) != len(cameras):
        raise BadParameter(f"cameras must be a non-empty list of distinct camera ids; got {cameras!r}")
    records = {
        camera: sample(corruption, severity_name, severity, seed=seed, sequence=sequence, frames=frames, camera=camera)
        for camera in cameras
    }
    check_rig(records)
    return records


def check_backend(backend: str, device: Any) -> None:
    """``backend`` must be ``opencv`` (CPU only) or ``kornia``; BadParameter otherwise."""
    if backend not in BACKENDS:
        raise BadParameter(f"backend must be one of {', '.join(BACKENDS)}; got {backend!r}")
    if backend == "opencv" and device not in (None, "cpu"):
        raise BadParameter(f"the opencv backend runs on the CPU; got device {device!r} (use backend='kornia')")


def apply(
    frames: np.ndarray,
    record: Record,
    *,
    depth: np.ndarray | None = None,
    intrinsics: np.ndarray | None = None,
    backend: str = "opencv",
    device: str | torch.device | None = None,
) -> np.ndarray:
    """Apply a record to (T, H, W, 3) uint8 RGB frames of the record's camera, with either backend.

    Args:
        frames: (T, H, W, 3) uint8, ``frames[i]`` is stored frame ``record.frames[i]`` of ``record.camera``.
        record: from :func:`sample` or :func:`record_from_json`.
        depth: optional (T, H, W) float metres along the ray of this camera, inf for sky (fog and rain use it).
        intrinsics: optional (3, 3) pixels of these frames (depth-free fallback of fog and rain).
        backend: ``opencv`` (the numpy/OpenCV reference, CPU) or ``kornia`` (torch/kornia, within
            ``torch_ops.PARITY_TOLERANCE`` grey levels of the reference).
        device: for ``kornia``, the torch device (``"cpu"``, ``"cuda"``, ``"cuda:1"``; None: cpu).

    Returns:
        (T, H, W, 3) uint8 numpy, a new array; the same inputs always give the same bytes.

    Raises:
        BadParameter: an unknown backend, or a device the backend cannot use.
    """
    check_backend(backend, device)
    shape = check_frames(frames)
    check_record_fits(record, shape[0], record.corruption)
    spec = get(record.corruption)
    d = check_depth(depth, shape)
    k = check_intrinsics(intrinsics)
    if backend == "kornia":
        from corruptions import torch_ops

        return torch_ops.apply_uint8(frames, record, d, k, device, spec.apply_torch)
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
    camera: str = DEFAULT_CAMERA,
    backend: str = "opencv",
    device: str | torch.device | None = None,
) -> tuple[np.ndarray, Record]:
    """:func:`sample` then :func:`apply`; ``frame_indices`` default to 0..T-1."""
    check_backend(backend, device)
    t = check_frames(frames)[0]
    indices = list(range(t)) if frame_indices is None else list(frame_indices)
    record = sample(corruption, severity_name, severity, seed=seed, sequence=sequence, frames=indices, camera=camera)
    return apply(frames, record, depth=depth, intrinsics=intrinsics, backend=backend, device=device), record


def _check_format(value: Any, what: str) -> None:
    if value == RECORD_FORMAT:
        return
    if value == 1:
        raise BadRecord(
            f"{what} format 1 predates cameras and sensor noise and cannot be replayed by this version; "
            f"corrupt the frames again to write format {RECORD_FORMAT}"
        )
    if value == 2:
        raise BadRecord(
            f"{what} format 2 was written with the previous sensor-noise model and float maths, whose bytes this "
            f"version does not reproduce; corrupt the frames again to write format {RECORD_FORMAT}"
        )
    raise BadRecord(f"{what} format {value!r} is not supported; expected {RECORD_FORMAT}")


def record_from_json(obj: Mapping[str, Any]) -> Record:
    """Rebuild a record from :meth:`Record.to_json` output.

    Raises:
        BadRecord: a missing or unknown key, another format version (format 1, without cameras,
            is rejected with its own message), or values of the wrong kind.
    """
    if not isinstance(obj, Mapping):
        raise BadRecord(f"a record must be a mapping; got {type(obj).__name__}")
    if "format" in obj:
        _check_format(obj["format"], "record")
    required = ("format", "corruption", "severity", "seed", "sequence", "camera", "frames", "sequence_params", "frame_params")
    missing = [k for k in required if k not in obj]
    if missing:
        raise BadRecord(f"record lacks keys {missing}")
    try:
        spec = get(obj["corruption"])
    except KeyError as exc:
        raise BadRecord(str(exc)) from None
    where = f"record {obj['corruption']}/{obj['sequence']}/{obj['camera']}"
    try:
        check_camera(obj["camera"])
    except BadParameter as exc:
        raise BadRecord(f"{where}: {exc}") from None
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
        camera=obj["camera"],
        frames=window.frames,
        sequence_params=from_jsonable(spec.sequence_params_type, obj["sequence_params"], where),
        frame_params=tuple(
            from_jsonable(spec.frame_params_type, p, f"{where} frame {f}") for f, p in zip(obj["frames"], obj["frame_params"])
        ),
    )


RigRecords = Mapping[str, Record | Mapping[str, Record]]


def _by_camera(sequence: str, entry: Record | Mapping[str, Record]) -> dict[str, Record]:
    """One sequence's records as ``{camera: record}`` (a bare record is filed under its own camera)."""
    records = {entry.camera: entry} if isinstance(entry, Record) else dict(entry)
    if not records:
        raise BadRecord(f"sequence {sequence}: no camera records")
    for camera, record in records.items():
        if not isinstance(record, Record):
            raise BadRecord(f"sequence {sequence} camera {camera}: expected a Record; got {type(record).__name__}")
        if record.sequence != sequence:
            raise BadRecord(f"record of sequence {record.sequence!r} is filed under sequence {sequence!r}")
    check_rig(records)
    return records


def records_document(
    corruption: str, severity_name: str, severity: Any, seed: int, records: RigRecords
) -> dict[str, Any]:
    """The ``records.json`` of a corrupted output: the condition, its table, the rig rule and every camera's records.

    Args:
        corruption, severity_name, severity, seed: the condition the records were sampled for.
        records: ``{sequence: {camera: record}}``, or ``{sequence: record}`` for one camera each
            (filed under ``record.camera``).

    Returns:
        ``{"format", "condition", "corruption", "severity", "seed", "severity_table", "rig",
        "sequences": {sequence: {camera: record JSON}}}``; ``rig`` holds ``cameras`` and, per group
        of record fields, ``groups`` (``shared`` / ``per_camera``) and ``fields``.

    Raises:
        BadRecord: records of another condition or seed, filed under the wrong sequence or camera,
            or cameras that disagree on a shared draw.
    """
    nested = {sequence: _by_camera(sequence, entry) for sequence, entry in records.items()}
    condition = "clean" if corruption == CLEAN else f"{corruption}-{severity_name}"
    flat = [record for cameras in nested.values() for record in cameras.values()]
    for record in flat:
        if (record.corruption, record.seed) != (corruption, int(seed)) or (corruption != CLEAN and record.severity != severity_name):
            raise BadRecord(f"record {record.condition}/{record.sequence}/{record.camera} (seed {record.seed}) "
                            f"does not belong to {condition} with seed {seed}")
    return {
        "format": RECORD_FORMAT,
        "condition": condition,
        "corruption": corruption,
        "severity": severity_name,
        "seed": int(seed),
        "severity_table": to_jsonable(severity),
        "rig": rig_section(flat, (camera for cameras in nested.values() for camera in cameras)),
        "sequences": {
            sequence: {camera: record.to_json() for camera, record in cameras.items()} for sequence, cameras in nested.items()
        },
    }


def rig_records_from_document(document: Mapping[str, Any]) -> dict[str, dict[str, Record]]:
    """``{sequence: {camera: record}}`` from a ``records.json`` written with :func:`records_document`.

    Raises:
        BadRecord: not such a document, format 1 (no cameras), a record filed under another
            sequence or camera, cameras that disagree on a shared draw, or a ``rig`` section that
            is not the library's rule for these records.
    """
    if not isinstance(document, Mapping) or not isinstance(document.get("sequences"), Mapping):
        raise BadRecord("a records document must be a mapping with a 'sequences' mapping")
    _check_format(document.get("format"), "records")
    out: dict[str, dict[str, Record]] = {}
    for sequence, cameras in document["sequences"].items():
        if not isinstance(cameras, Mapping) or not cameras:
            raise BadRecord(f"records document: sequence {sequence} must map camera ids to records")
        records = {str(camera): record_from_json(obj) for camera, obj in cameras.items()}
        out[str(sequence)] = _by_camera(str(sequence), records)
    flat = [record for cameras in out.values() for record in cameras.values()]
    expected = rig_section(flat, (camera for cameras in out.values() for camera in cameras))
    if document.get("rig") != expected:
        raise BadRecord(f"records document: its 'rig' section {_short(document.get('rig'))} is not the rule of its records {_short(expected)}")
    return out


def records_from_document(document: Mapping[str, Any], camera: str = DEFAULT_CAMERA) -> dict[str, Record]:
    """Sequence id -> the record of one camera, from a ``records.json`` (the single-camera view).

    Raises:
        BadRecord: as :func:`rig_records_from_document`, or a sequence without that camera.
    """
    out = {}
    for sequence, cameras in rig_records_from_document(document).items():
        if camera not in cameras:
            raise BadRecord(f"records document: sequence {sequence} has no record of camera {camera!r} (it has {', '.join(cameras)})")
        out[sequence] = cameras[camera]
    return out


def _short(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."
