"""The dataset manifest: what a dataset folder holds, where its tree is, and a hash of its content.

``DATASET/manifest.json`` is written beside a synthetic tree (``kind: synthetic``, the tree is the
folder itself) or alone, pointing at a real SemanticKITTI tree (``kind: real``, ``root``)::

    {"format": "semantickitti", "kind": "synthetic" | "real", "root": ".", "version": 1,
     "grid": {"shape": [X, Y, Z], "voxel_size": m, "origin": [x, y, z]},
     "image_size": [W, H] | null, "generator": {...} | null,
     "splits": {"train": {"sequences": [...], "frames": N, "labelled_frames": M,
                          "class_histogram": {"empty": n, ..., "ignore": n} | null}, ...},
     "cameras": {"00": ["image_2", "image_3"], ...},
     "content_hash": "sha256:...", "num_files": N}

``cameras`` lists per sequence the camera folders it has (``image_2``, and ``image_3`` when it holds
the same frames; ``cameras_for`` reads it, or looks at the tree for a manifest written before it).
A synthetic tree's hash covers every file (relative path and bytes, in sorted order); a real
tree's is a cheap fingerprint (file names and sizes, and the bytes of calib.txt and poses.txt).
"""

from __future__ import annotations

import hashlib
import json
import os
from pathlib import Path
from typing import Any

import numpy as np

from reliocc.atomic import write_json
from reliocc.classes import CLASS_NAMES, IGNORE
from reliocc.data.grid import VoxelGrid
from reliocc.data.semantickitti import (
    list_frames, list_labelled_frames, read_calib, read_poses, sequence_cameras, sequence_dir,
)
from reliocc.errors import DataFormatError
from reliocc.outputs import OWNER_MARKER

__all__ = [
    "MANIFEST_NAME", "MANIFEST_VERSION", "resolve_tree", "read_manifest", "write_manifest", "grid_from_manifest",
    "grid_to_json", "splits_for", "content_hash", "histogram_to_json", "prepare_real_manifest", "tree_files",
    "cameras_for",
]

MANIFEST_NAME = "manifest.json"
MANIFEST_VERSION = 1
_SPLITS = ("train", "calib", "val")


def grid_to_json(grid: VoxelGrid) -> dict[str, Any]:
    return {"shape": list(grid.shape), "voxel_size": round(float(grid.voxel_size), 9), "origin": list(grid.origin)}


def grid_from_manifest(manifest: dict[str, Any]) -> VoxelGrid:
    try:
        g = manifest["grid"]
        return VoxelGrid(shape=tuple(int(v) for v in g["shape"]), voxel_size=float(g["voxel_size"]),  # type: ignore[arg-type]
                         origin=tuple(float(v) for v in g["origin"]))  # type: ignore[arg-type]
    except (KeyError, TypeError, ValueError):
        raise DataFormatError("manifest.json: 'grid' must hold shape [X, Y, Z], voxel_size and origin") from None


def histogram_to_json(counts: np.ndarray) -> dict[str, int]:
    """(256,) counts of training ids -> {class name: count, "ignore": count}."""
    out = {name: int(counts[i]) for i, name in enumerate(CLASS_NAMES)}
    out["ignore"] = int(counts[IGNORE])
    return out


def tree_files(root: Path) -> list[str]:
    """Relative paths (POSIX) of every file under ``root`` except the manifest and reliocc's owner marker, sorted."""
    files = []
    for dirpath, _, names in os.walk(root):
        for name in names:
            rel = (Path(dirpath) / name).relative_to(root).as_posix()
            if rel not in (MANIFEST_NAME, OWNER_MARKER):
                files.append(rel)
    return sorted(files)


def content_hash(root: Path, files: list[str]) -> str:
    """``sha256:<hex>`` over (relative path, NUL, size, NUL, bytes) of each file in the given order."""
    h = hashlib.sha256()
    for rel in files:
        data = (root / rel).read_bytes()
        h.update(rel.encode() + b"\0" + str(len(data)).encode() + b"\0")
        h.update(data)
    return "sha256:" + h.hexdigest()


def write_manifest(folder: Path, manifest: dict[str, Any]) -> None:
    write_json(Path(folder) / MANIFEST_NAME, manifest)


def read_manifest(dataset_dir: str | os.PathLike[str]) -> dict[str, Any]:
    path = Path(dataset_dir) / MANIFEST_NAME
    if not Path(dataset_dir).is_dir():
        raise DataFormatError(f"{dataset_dir}: dataset folder not found")
    try:
        manifest = json.loads(path.read_text())
    except FileNotFoundError:
        raise DataFormatError(f"{path}: no manifest; make one with `reliocc data generate` or `reliocc data prepare`") from None
    except (OSError, ValueError) as exc:
        raise DataFormatError(f"{path}: not a readable JSON manifest ({exc.__class__.__name__})") from None
    if not isinstance(manifest, dict) or manifest.get("format") != "semantickitti" or "splits" not in manifest:
        raise DataFormatError(f"{path}: expected a reliocc dataset manifest (format 'semantickitti' with 'splits')")
    return manifest


def resolve_tree(dataset_dir: str | os.PathLike[str]) -> tuple[Path, dict[str, Any]]:
    """The SemanticKITTI tree (folder holding ``sequences/``) a dataset folder stands for, and its manifest."""
    dataset_dir = Path(dataset_dir)
    manifest = read_manifest(dataset_dir)
    if manifest.get("kind") == "real":
        root = Path(manifest.get("root", ""))
        if not root.is_absolute():
            root = (dataset_dir / root).resolve()
    else:
        root = dataset_dir
    if not (root / "sequences").is_dir():
        raise DataFormatError(f"{root}: no sequences/ folder (the tree {dataset_dir / MANIFEST_NAME} points at)")
    return root, manifest


def splits_for(root: str | os.PathLike[str], manifest: dict[str, Any], split: str) -> list[str]:
    """Sequence names of ``split`` (train, calib, val) from the manifest; each must exist under ``root``."""
    splits = manifest.get("splits", {})
    if split not in splits:
        raise DataFormatError(f"manifest has no split {split!r} (expected one of {', '.join(sorted(splits))})")
    sequences = [str(s) for s in splits[split].get("sequences", [])]
    for seq in sequences:
        if not sequence_dir(root, seq).is_dir():
            raise DataFormatError(f"{sequence_dir(root, seq)}: sequence of split {split!r} not found")
    return sequences


def cameras_for(root: str | os.PathLike[str], manifest: dict[str, Any]) -> dict[str, list[str]]:
    """Sequence name -> its camera folders (e.g. ``["image_2", "image_3"]``) for every sequence of the splits.

    From the manifest's ``cameras``; a sequence it does not list (a manifest written before cameras
    were recorded) is looked up in the tree under ``root`` (``semantickitti.sequence_cameras``).
    """
    recorded = manifest.get("cameras") or {}
    out: dict[str, list[str]] = {}
    for split in manifest.get("splits", {}).values():
        for seq in (str(s) for s in split.get("sequences", [])):
            if seq not in out:
                out[seq] = [str(c) for c in recorded[seq]] if seq in recorded else sequence_cameras(root, seq)
    return out


def prepare_real_manifest(root: str | os.PathLike[str], splits: dict[str, list[str]], grid: VoxelGrid) -> dict[str, Any]:
    """Check a real SemanticKITTI tree and describe it (fingerprint, frame counts); raises DataFormatError.

    Every sequence of every split needs calib.txt, poses.txt, image_2 frames and voxel labels; the
    cameras of each sequence are recorded (``image_3`` when it holds the frames of ``image_2``) and
    their folders enter the fingerprint.
    """
    root = Path(root)
    if not root.is_dir():
        raise DataFormatError(f"data.root {root}: folder not found (expected SemanticKITTI's dataset/ holding sequences/)")
    if not (root / "sequences").is_dir():
        raise DataFormatError(f"data.root {root}: no sequences/ folder inside (expected dataset/sequences/SS/...)")
    h = hashlib.sha256()
    out_splits: dict[str, Any] = {}
    cameras: dict[str, list[str]] = {}
    num_files = 0
    for split in _SPLITS:
        frames_total = labelled_total = 0
        for seq in splits.get(split, []):
            folder = sequence_dir(root, seq)
            if not folder.is_dir():
                raise DataFormatError(f"{folder}: sequence {seq} of split {split!r} not found under data.root")
            read_calib(folder / "calib.txt")
            poses = read_poses(folder / "poses.txt")
            frames = list_frames(root, seq)
            labelled = list_labelled_frames(root, seq)
            if not frames:
                raise DataFormatError(f"{folder / 'image_2'}: no frames (split {split!r})")
            if not labelled:
                raise DataFormatError(f"{folder / 'voxels'}: no voxel labels (*.label) for split {split!r}; "
                                      "SemanticKITTI's voxel ground truth is needed (val: sequence 08)")
            if len(poses) < frames[-1] + 1:
                raise DataFormatError(f"{folder / 'poses.txt'}: {len(poses)} poses for {frames[-1] + 1} frames")
            cameras[seq] = sequence_cameras(root, seq)
            for sub in (*cameras[seq], "voxels"):
                for name in sorted(os.listdir(folder / sub)):
                    h.update(f"{seq}/{sub}/{name}\0{(folder / sub / name).stat().st_size}\0".encode())
                    num_files += 1
            for name in ("calib.txt", "poses.txt"):
                h.update(f"{seq}/{name}\0".encode() + (folder / name).read_bytes())
                num_files += 1
            frames_total += len(frames)
            labelled_total += len(labelled)
        out_splits[split] = {"sequences": list(splits.get(split, [])), "frames": frames_total,
                             "labelled_frames": labelled_total, "class_histogram": None}
    if not out_splits["val"]["sequences"]:
        raise DataFormatError("data.splits.val is empty: the val split needs at least one labelled sequence")
    return {"format": "semantickitti", "kind": "real", "version": MANIFEST_VERSION, "root": str(root.resolve()),
            "grid": grid_to_json(grid), "image_size": None, "generator": None, "splits": out_splits,
            "cameras": cameras, "content_hash": "sha256:" + h.hexdigest(), "num_files": num_files}


def manifest_hash(manifest: dict[str, Any]) -> str:
    """sha256 (hex) of a data manifest as canonical JSON (sorted keys)."""
    blob = json.dumps(manifest, sort_keys=True, separators=(",", ":"), default=str).encode()
    return hashlib.sha256(blob).hexdigest()


def data_fingerprint(manifest: dict[str, Any]) -> str:
    """What identifies a dataset: its manifest's ``content_hash`` (hash of the tree's files),
    else ``sha256:`` + :func:`manifest_hash` of the whole manifest."""
    content = manifest.get("content_hash")
    if isinstance(content, str) and content:
        return content
    return "sha256:" + manifest_hash(manifest)
