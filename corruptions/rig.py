"""Several cameras of one rig: which draws they share, and checks that their records agree on them.

Each corruption groups its record's fields (:class:`~corruptions.base.RigGroup`) and says per
group whether the cameras share the draw (it comes from the camera-less key, so every camera's
record holds the same values) or draw it per camera (the key holds the camera). The rule and its
reason per corruption are in ``docs/corruptions.md``; :func:`rig_groups` gives it for a record.
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping
from typing import Any

from corruptions.base import SHARED, Record, RigGroup
from corruptions.errors import BadRecord
from corruptions.registry import get


def rig_groups(record: Record) -> tuple[RigGroup, ...]:
    """The field groups of a record's corruption, each ``shared`` or ``per_camera``."""
    return get(record.corruption).rig(record.sequence_params)


def _show(value: Any) -> str:
    text = repr(value)
    return text if len(text) <= 40 else text[:37] + "..."


def check_rig_agreement(first: Record, second: Record) -> None:
    """Two cameras' records of one sequence must agree on every shared draw.

    The records must be of the same condition, seed and sequence; shared sequence fields must be
    equal, and shared per-frame fields equal on every frame both records hold. Per-camera
    fields are free to differ.

    Raises:
        BadRecord: one line naming the group, the field and the two values that differ.
    """
    where = f"records {first.condition}/{first.sequence}/{first.camera} and {second.condition}/{second.sequence}/{second.camera}"
    for name in ("corruption", "severity", "seed", "sequence"):
        a, b = getattr(first, name), getattr(second, name)
        if a != b:
            raise BadRecord(f"{where} are not of one rig: {name} {_show(a)} vs {_show(b)}")
    groups, other = rig_groups(first), rig_groups(second)
    if groups != other:
        raise BadRecord(f"{where} disagree on which draws the cameras share")
    second_frames = {f: p for f, p in zip(second.frames, second.frame_params)}
    for group in groups:
        if group.sharing != SHARED:
            continue
        for field in group.sequence_fields:
            a, b = getattr(first.sequence_params, field), getattr(second.sequence_params, field)
            if a != b:
                raise BadRecord(f"{where} disagree on shared draw {group.name!r}: sequence_params.{field} {_show(a)} vs {_show(b)}")
        for frame, params in zip(first.frames, first.frame_params):
            if frame not in second_frames:
                continue
            for field in group.frame_fields:
                a, b = getattr(params, field), getattr(second_frames[frame], field)
                if a != b:
                    raise BadRecord(
                        f"{where} disagree on shared draw {group.name!r}: frame {frame} frame_params.{field} {_show(a)} vs {_show(b)}"
                    )


def check_rig(records: Mapping[str, Record]) -> None:
    """Every camera's record of one sequence (``{camera: record}``) agrees with the first on the shared draws.

    Raises:
        BadRecord: a record filed under another camera than its own, or a disagreement.
    """
    for camera, record in records.items():
        if record.camera != camera:
            raise BadRecord(f"record {record.condition}/{record.sequence} of camera {record.camera!r} is filed under {camera!r}")
    items = list(records.values())
    for record in items[1:]:
        check_rig_agreement(items[0], record)


def rig_section(records: Iterable[Record], cameras: Iterable[str]) -> dict[str, Any]:
    """The ``rig`` part of ``records.json``: the cameras, and per group ``shared`` / ``per_camera`` and its fields.

    Raises:
        BadRecord: the records do not share one rule (e.g. frame drop per rig and per camera mixed).
    """
    groups: tuple[RigGroup, ...] | None = None
    for record in records:
        these = rig_groups(record)
        if groups is not None and these != groups:
            raise BadRecord(f"records of {record.condition} follow different rig rules (e.g. per_camera mixed)")
        groups = these
    groups = groups or ()
    return {
        "cameras": sorted(set(cameras)),
        "groups": {g.name: g.sharing for g in groups},
        "fields": {g.name: g.fields() for g in groups},
    }
