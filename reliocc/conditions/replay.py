"""Rebuild a corrupted tree from its ``records.json`` and the clean tree, and verify a tree against both.

A corrupted SemanticKITTI-C condition is then its records (a few hundred kB) plus the clean
download: ``replay_tree`` applies the recorded draws (not new ones) to the clean frames with the
recorded backend and depth source and writes the same bytes; ``verify_tree`` checks that every
image of a tree is there, has its recorded sha256, equals what the records regenerate, and that a
corrupted condition's images are not simply the clean ones (a failed swap that would score as
"robust").

The opencv backend gives the same bytes on every instruction set (``tests/corruptions/test_isa.py``),
so its trees are compared byte for byte. The kornia backend does not (torch picks its vector code
per CPU: ``ATEN_CPU_CAPABILITY=default`` moves some values by one grey level), so a kornia tree is
compared pixel by pixel within ``corruptions.torch_ops.PARITY_TOLERANCE`` (2 grey levels) against
what the records regenerate, and verify says so. A stereo depth source (a real tree without rendered
depth) runs OpenCV's SGBM, whose bytes are the same across runs on one machine; across machines the
same tolerance rule applies only to kornia.
"""

from __future__ import annotations

import json
import tempfile
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

import corruptions
from corruptions.errors import CorruptionError
from corruptions.torch_ops import PARITY_TOLERANCE
from reliocc.conditions.tree import RECORDS_FILE, SEQUENCE_FILES, TREE_FORMAT, Condition, file_sha256, write_trees
from reliocc.data import semantickitti as sk
from reliocc.errors import DataFormatError
from reliocc.stereo.settings import StereoSettings

__all__ = ["TreeRecords", "Verified", "VerifyError", "read_tree_records", "replay_tree", "verify_tree"]


class VerifyError(DataFormatError):
    """A corrupted tree that does not match its records, its clean tree, or holds only clean images."""


@dataclass(frozen=True, slots=True, kw_only=True)
class TreeRecords:
    """A corrupted tree's ``records.json``, read back: the condition, how it was made, every record and hash."""

    path: Path
    condition: Condition
    seed: int
    backend: str
    cameras: tuple[str, ...]
    labels: str
    stereo: StereoSettings | None
    records: dict[str, dict[str, corruptions.Record]]
    images: dict[str, dict[str, dict[str, str]]]
    document: dict[str, Any]

    @property
    def frames(self) -> dict[str, list[int]]:
        return {seq: list(next(iter(cameras.values())).frames) for seq, cameras in self.records.items()}


def read_tree_records(path: Path) -> TreeRecords:
    """Read ``records.json`` of a tree written by ``write_trees`` (a folder: its ``records.json``).

    Raises:
        DataFormatError: not such a file, or records that do not agree with it (one line naming it).
    """
    path = Path(path)
    if path.is_dir():
        path = path / RECORDS_FILE
    try:
        doc = json.loads(path.read_text())
    except FileNotFoundError:
        raise DataFormatError(f"{path}: no records file (a tree written by `reliocc corrupt tree` holds one)") from None
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DataFormatError(f"{path}: not a readable records file ({exc.__class__.__name__})") from None
    tree = doc.get("tree") if isinstance(doc, dict) else None
    if not isinstance(tree, dict) or tree.get("format") != TREE_FORMAT:
        raise DataFormatError(f"{path}: not the records of a corrupted tree (expected tree.format {TREE_FORMAT!r})")
    try:
        records = corruptions.rig_records_from_document(doc)
        corruption, severity = doc["corruption"], doc["severity"]
        table = corruptions.severity_from_mapping(corruption, doc["severity_table"])
    except (CorruptionError, KeyError, TypeError) as exc:
        raise DataFormatError(f"{path}: {exc}") from None
    stereo = None
    for cameras in doc.get("depth", {}).values():
        for source in cameras.values():
            if source.get("source") == "stereo":
                stereo = StereoSettings(**{k: tuple(v) if isinstance(v, list) else v for k, v in source["settings"].items()})
    name = doc["condition"]
    return TreeRecords(path=path, condition=Condition(name=name, corruption=corruption, severity_name=severity, table=table),
                       seed=int(doc["seed"]), backend=str(doc.get("backend", "opencv")), cameras=tuple(tree["cameras"]),
                       labels=str(tree["labels"]), stereo=stereo, records=records, images=doc.get("images", {}), document=doc)


def replay_tree(records: Path, root: Path, out: Path, *, jobs: int = 1, force: bool = False,
                check: bool = True) -> TreeRecords:
    """Rebuild the tree of ``records`` from the clean tree ``root`` into ``out``, byte for byte
    (``check``: and compare the rebuilt records, depth sources and image hashes with the stored ones).

    Raises:
        DataFormatError: unreadable records, a clean frame or depth the records need that ``root`` lacks,
            or a rebuilt tree whose records differ from the stored ones (another depth source, say).
    """
    stored = read_tree_records(records)
    condition = stored.condition

    def compare(_: Condition, tmp: Path) -> None:  # before the tree is renamed into place
        rebuilt = json.loads((tmp / RECORDS_FILE).read_text())
        for key in ("depth", "sequences", "images") if check else ():
            if rebuilt[key] != stored.document.get(key):
                detail = _first_difference(stored.document.get(key), rebuilt[key])
                raise DataFormatError(f"{out}: the replay's {key} differ from {stored.path} ({detail}); is {root} the "
                                      "clean tree the records were made from?")

    write_trees(root, {condition.name: out}, [condition], stored.frames, seed=stored.seed, backend=stored.backend,
                stereo=stored.stereo, cameras=stored.cameras, jobs=jobs, labels=stored.labels, force=force,
                recorded={condition.name: stored.records}, finish=compare)
    return stored


def _first_difference(a: Any, b: Any, where: str = "") -> str:
    if isinstance(a, dict) and isinstance(b, dict):
        for key in sorted(set(a) | set(b)):
            if a.get(key) != b.get(key):
                return _first_difference(a.get(key), b.get(key), f"{where}.{key}" if where else str(key))
    return f"{where}: {str(a)[:60]} vs {str(b)[:60]}"


def _check_layout(folder: Path, root: Path, stored: TreeRecords) -> None:
    for sequence in stored.frames:
        target, clean = folder / "sequences" / sequence, sk.sequence_dir(root, sequence)
        for name in SEQUENCE_FILES:
            if (clean / name).is_file() and not (target / name).is_file():
                raise VerifyError(f"{target / name}: missing (the clean tree has it)")
        if stored.labels == "link" and (clean / "voxels").is_dir():
            link = target / "voxels"
            if not link.is_dir() or link.resolve() != (clean / "voxels").resolve():
                raise VerifyError(f"{link}: does not lead to {clean / 'voxels'} (the labels of the clean tree)")


def _check_hashes(folder: Path, stored: TreeRecords) -> None:
    for sequence, cameras in stored.records.items():
        for camera, record in cameras.items():
            expected = stored.images.get(sequence, {}).get(camera, {})
            for frame in record.frames:
                path = folder / "sequences" / sequence / camera / f"{sk.frame_name(frame)}.png"
                if not path.is_file():
                    raise VerifyError(f"{path}: missing (its record lists frame {frame})")
                if file_sha256(path) != expected.get(sk.frame_name(frame)):
                    raise VerifyError(f"{path}: sha256 differs from its record in {stored.path}")
            extra = sorted({int(p.stem) for p in (folder / "sequences" / sequence / camera).glob("*.png")} - set(record.frames))
            if extra:
                raise VerifyError(f"{folder / 'sequences' / sequence / camera}: frame {extra[0]:06d}.png has no record")


def _check_not_clean(folder: Path, root: Path, stored: TreeRecords) -> None:
    """Refuse a corrupted condition whose every image holds the clean pixels (a silent clean run)."""
    if stored.condition.corruption == corruptions.CLEAN:
        return
    for sequence, cameras in stored.records.items():
        for camera, record in cameras.items():
            for frame in record.frames:
                name = f"{sk.frame_name(frame)}.png"
                corrupted = sk.read_image(folder / "sequences" / sequence / camera / name)
                if not np.array_equal(corrupted, sk.read_image(sk.sequence_dir(root, sequence) / camera / name)):
                    return
    raise VerifyError(f"{folder}: every image of {stored.condition.name} equals the clean one in {root}: the tree "
                      "holds clean frames (a failed copy or link would score as robust)")


@dataclass(frozen=True, slots=True, kw_only=True)
class Verified:
    """What ``verify_tree`` checked: the records, how images were compared, how many differ within the tolerance."""

    records: TreeRecords
    exact: bool
    within_tolerance: int = 0


def verify_tree(folder: Path, root: Path, *, jobs: int = 1) -> Verified:
    """Check a corrupted tree: layout, that a corrupted condition's images are not the clean ones, every
    image against its recorded sha256 and against what its records regenerate from ``root`` (byte for
    byte; a kornia tree within ``PARITY_TOLERANCE`` grey levels, the module docstring says why).

    Raises:
        VerifyError: the first problem, naming the file.
    """
    folder = Path(folder)
    stored = read_tree_records(folder)
    exact = stored.backend != "kornia"
    _check_layout(folder, root, stored)
    _check_not_clean(folder, root, stored)
    if exact:
        _check_hashes(folder, stored)
    differ = 0
    with tempfile.TemporaryDirectory(prefix="reliocc-verify-") as scratch:
        again = Path(scratch) / "tree"
        replay_tree(stored.path, root, again, jobs=jobs, check=False)
        for sequence, cameras in stored.records.items():
            for camera, record in cameras.items():
                for frame in record.frames:
                    rel = Path("sequences") / sequence / camera / f"{sk.frame_name(frame)}.png"
                    if not (folder / rel).is_file():
                        raise VerifyError(f"{folder / rel}: missing (its record lists frame {frame})")
                    if file_sha256(again / rel) == file_sha256(folder / rel):
                        continue
                    if exact:
                        raise VerifyError(f"{folder / rel}: differs from the bytes its records regenerate from {root}")
                    gap = np.abs(sk.read_image(again / rel).astype(np.int16) - sk.read_image(folder / rel).astype(np.int16))
                    if int(gap.max()) > PARITY_TOLERANCE:
                        raise VerifyError(f"{folder / rel}: differs from what its records regenerate by {int(gap.max())} "
                                          f"grey levels (kornia tolerance {PARITY_TOLERANCE})")
                    differ += 1
    return Verified(records=stored, exact=exact, within_tolerance=differ)
