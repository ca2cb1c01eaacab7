"""Corrupted SemanticKITTI trees: every condition written in the original layout, with records that replay it.

``write_trees`` corrupts chosen frames of chosen sequences of a tree (``ROOT/sequences/SS``) under
one or more conditions at once, each into its own folder laid out as a SemanticKITTI root::

    OUT/K/sequences/SS/image_2/FFFFFF.png, image_3/FFFFFF.png   both cameras, corrupted (clean: copied)
    OUT/K/sequences/SS/calib.txt, poses.txt, times.txt          copied from ROOT
    OUT/K/sequences/SS/voxels -> ROOT/sequences/SS/voxels      linked, not copied (``labels="link"``)
    OUT/K/records.json                                         every draw, the depth used, a sha256 per image
    OUT/K/manifest.json                                        so that OUT/K is a dataset folder (``labels="link"``)

Each frame's clean images and depth are read once for all conditions; work is spread over
``jobs`` processes by chunks of frames, and the bytes do not depend on ``jobs``, on the order or
on which frames are written (every draw is keyed by its frame). Each ``OUT/K`` appears whole or not
at all (``reliocc.atomic.atomic_dir``). The pipeline's ``condition@K`` stages write their trees
with the same code (``write_condition``: the frames the val samples read, no label link, and the
stereo depth of the corrupted pairs). ``reliocc.conditions.replay`` rebuilds and verifies a tree.
"""

from __future__ import annotations

import concurrent.futures
import contextlib
import hashlib
import multiprocessing
import os
import shutil
from collections.abc import Callable, Mapping, Sequence
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import corruptions
from corruptions.errors import BadImage
from reliocc.atomic import atomic_dir, write_json
from reliocc.conditions.frames import CHUNK_FRAMES, apply_chunk, read_frames, write_image
from reliocc.conditions.sources import FrameSource, sequence_sources
from reliocc.data import semantickitti as sk
from reliocc.data.manifest import MANIFEST_NAME, content_hash, grid_from_manifest, resolve_tree, splits_for, tree_files
from reliocc.errors import DataFormatError
from reliocc.stereo.settings import StereoSettings
from reliocc.stereo.tree import StereoTree, write_stereo_tree

__all__ = ["Condition", "TREE_FORMAT", "RECORDS_FILE", "STEREO_SETTINGS_FILE", "SEQUENCE_FILES", "LABEL_LAYOUTS",
           "val_frames", "records_with_depth", "write_trees", "write_condition"]

TREE_FORMAT = "reliocc-corrupted-tree-1"
RECORDS_FILE = "records.json"
STEREO_SETTINGS_FILE = "stereo.json"
"""The stereo settings a condition's ``stereo_2/`` was computed with, inside its tree."""
SEQUENCE_FILES = ("calib.txt", "poses.txt", "times.txt")
"""Files of a sequence folder copied into every corrupted tree when ROOT has them."""
LABEL_LAYOUTS = ("link", "none")


@dataclass(frozen=True, slots=True, kw_only=True)
class Condition:
    """One condition: its name (``fog-strong``, ``clean``), corruption, severity name and table."""

    name: str
    corruption: str
    severity_name: str
    table: Any

    @property
    def uses_depth(self) -> bool:
        return bool(corruptions.get(self.corruption).uses_depth)


def val_frames(data: Path, window: int) -> tuple[Path, dict[str, list[int]]]:
    """The tree of a dataset folder and, per val sequence, every stored frame its samples read:
    each labelled frame and the ``window`` previous ones, clamped at the sequence's first frame
    (what ``OccupancyDataset.frame_window`` reads)."""
    root, manifest = resolve_tree(data)
    wanted: dict[str, list[int]] = {}
    for seq in splits_for(root, manifest, "val"):
        labelled = sk.list_labelled_frames(root, seq)
        if not labelled:
            raise BadImage(f"{sk.sequence_dir(root, seq)}: val sequence without labelled frames (voxels/*.label)")
        first = sk.list_frames(root, seq)[0]
        wanted[seq] = sorted({max(first, f - k) for f in labelled for k in range(window + 1)})
    return root, wanted


def records_with_depth(document: dict[str, Any], sources: Mapping[str, Mapping[str, FrameSource]], *,
                       relative: bool = False) -> dict[str, Any]:
    """A records document with its ``depth`` section: ``{sequence: {camera: DepthSource.to_json()}}``
    (``relative``: depth folders relative to their sequence folder, so the records hold no machine path)."""
    return {**document, "depth": {
        seq: {camera: source.depth_source.to_json(source.path if relative else None) for camera, source in cameras.items()}
        for seq, cameras in sources.items()}}


def file_sha256(path: Path) -> str:
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


# ----------------------------------------------------------------------------- one chunk of frames (in a worker)


@dataclass(frozen=True, slots=True, kw_only=True)
class _Chunk:
    """What one worker does: ``frames`` of one sequence, every camera, every condition."""

    sequence: str
    frames: tuple[int, ...]
    sources: Mapping[str, FrameSource]
    conditions: tuple[Condition, ...]
    outs: Mapping[str, Path]  # condition -> the temporary tree being written
    seed: int
    backend: str
    device: str | None
    recorded: Mapping[str, Mapping[str, corruptions.Record]] | None  # condition -> camera -> whole-sequence record


def _drawer(chunk: _Chunk, condition: Condition, camera: str) -> Callable[[Sequence[int]], corruptions.Record]:
    """The record of any window of frames: cut from the recorded one (a replay) or drawn (keyed by frame)."""
    if chunk.recorded is not None:
        whole = chunk.recorded[condition.name][camera]
        return lambda window: whole.subset(list(window))
    return lambda window: corruptions.sample(condition.corruption, condition.severity_name, condition.table,
                                             seed=chunk.seed, sequence=chunk.sequence, frames=list(window), camera=camera)


def _run_chunk(chunk: _Chunk) -> dict[str, dict[str, tuple[corruptions.Record, dict[int, str]]]]:
    """Corrupt one chunk under every condition: ``{condition: {camera: (record, {frame: sha256})}}``."""
    done: dict[str, dict[str, tuple[corruptions.Record, dict[int, str]]]] = {c.name: {} for c in chunk.conditions}
    frames = list(chunk.frames)
    for camera, source in chunk.sources.items():
        corrupted = [c for c in chunk.conditions if c.corruption != corruptions.CLEAN]
        images, depth = read_frames(source, frames) if corrupted else (None, None)
        for condition in chunk.conditions:
            draw = _drawer(chunk, condition, camera)
            record = draw(frames)
            targets = {f: chunk.outs[condition.name] / "sequences" / chunk.sequence / source.names[f] for f in frames}
            if condition.corruption == corruptions.CLEAN:  # byte-identical copies
                for f in frames:
                    targets[f].parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(source.images[f], targets[f])
            else:
                out = apply_chunk(source, frames, images, depth if condition.uses_depth else None, record,
                                  window_record=draw, backend=chunk.backend, device=chunk.device)
                for f, image in zip(frames, out):
                    write_image(targets[f], image)
            done[condition.name][camera] = (record, {f: file_sha256(targets[f]) for f in frames})
    return done


def _single_thread() -> None:
    """A worker of ``jobs`` processes uses one thread each (the bytes do not depend on it)."""
    import cv2

    cv2.setNumThreads(1)
    if "torch" in __import__("sys").modules:
        __import__("torch").set_num_threads(1)


# ----------------------------------------------------------------------------- whole trees


def _sequence_files(root: Path, sequence: str, target: Path, labels: str) -> None:
    source = sk.sequence_dir(root, sequence)
    target.mkdir(parents=True, exist_ok=True)
    for name in SEQUENCE_FILES:
        if (source / name).is_file():
            shutil.copyfile(source / name, target / name)
    if labels == "link" and (source / "voxels").is_dir():
        os.symlink((source / "voxels").resolve(), target / "voxels", target_is_directory=True)


def _manifest(root: Path, tree: Path, condition: str, sequences: Sequence[str]) -> dict[str, Any]:
    """A dataset manifest for a corrupted tree: ROOT's grid and the splits that hold the chosen sequences
    (a bare ROOT: the SemanticKITTI grid, every sequence in ``val``), the tree's own content hash."""
    source = root / MANIFEST_NAME
    base = {}
    if source.is_file():
        import json

        base = json.loads(source.read_text())
    splits: dict[str, Any] = {}
    for split, entry in (base.get("splits") or {"val": {"sequences": list(sequences)}}).items():
        kept = [s for s in entry.get("sequences", []) if s in sequences]
        if kept:
            splits[split] = {"sequences": kept}
    if not splits:
        splits = {"val": {"sequences": list(sequences)}}
    grid = base.get("grid") or {"shape": [256, 256, 32], "voxel_size": 0.2, "origin": [0.0, -25.6, -2.0]}
    files = tree_files(tree)
    return {"format": "semantickitti", "kind": "corrupted", "version": base.get("version", 1), "root": ".",
            "condition": condition, "grid": grid, "image_size": base.get("image_size"), "splits": splits,
            "cameras": {s: sk.folder_cameras(tree / "sequences" / s) for s in sequences},
            "clean_content_hash": base.get("content_hash"), "content_hash": content_hash(tree, files),
            "num_files": len(files)}


def write_trees(
    root: Path,
    outs: Mapping[str, Path],
    conditions: Sequence[Condition],
    frames: Mapping[str, Sequence[int]],
    *,
    seed: int,
    backend: str = "opencv",
    device: str | None = None,
    stereo: StereoSettings | None = None,
    cameras: Sequence[str] = sk.CAMERAS,
    jobs: int = 1,
    labels: str = "link",
    force: bool = False,
    recorded: Mapping[str, Mapping[str, Mapping[str, corruptions.Record]]] | None = None,
    finish: Callable[[Condition, Path], None] | None = None,
) -> dict[str, dict[str, Any]]:
    """Write each condition's corrupted tree (module docstring), atomically; returns each ``records.json``.

    Args:
        root: a SemanticKITTI tree (holds ``sequences/``).
        outs: condition name -> its output folder (replaced whole; checked first, ``reliocc.outputs``).
        conditions: what to write; frames: sequence -> frames to write (both cameras each).
        seed, backend, device: the corruptions seed and backend (``opencv`` on the CPU, ``kornia`` on ``device``).
        stereo: matcher settings for depth from the clean pair where ROOT has no rendered depth.
        cameras: ``image_2`` and ``image_3`` (stereo models need both) or ``image_2`` alone.
        jobs: processes (1: this one); the bytes do not depend on it.
        labels: ``link`` (``voxels/`` linked and a manifest: a drop-in root) or ``none`` (the pipeline's trees).
        recorded: condition -> sequence -> camera -> the records to apply instead of drawing (a replay).
        finish: called with each condition and its temporary tree before it is renamed into place.

    Raises:
        DataFormatError: ROOT is no tree, a sequence lacks a camera or its depth, a frame is missing.
    """
    if labels not in LABEL_LAYOUTS:
        raise ValueError(f"labels must be one of {', '.join(LABEL_LAYOUTS)}; got {labels!r}")
    if not (Path(root) / "sequences").is_dir():
        raise DataFormatError(f"{root}: not a SemanticKITTI tree (no sequences/ folder)")
    needs_depth = any(c.uses_depth for c in conditions)
    sources: dict[str, dict[str, FrameSource]] = {}
    for sequence, wanted in frames.items():
        folder = sk.sequence_dir(root, sequence)
        if not folder.is_dir():
            raise DataFormatError(f"{folder}: sequence {sequence} not found")
        for camera in cameras:
            if not (folder / camera).is_dir():
                raise DataFormatError(f"{folder / camera}: folder not found; stereo models and the stereo depth need "
                                      f"both cameras (write {sk.CAMERAS[0]} alone with --cameras 2)")
        if sk.CAMERAS[1] in cameras:
            sk.check_stereo_folder(folder, wanted)
        sources[sequence] = sequence_sources(folder, sequence=sequence, needs_depth=needs_depth, stereo=stereo,
                                             cameras=list(cameras))
        for camera, source in sources[sequence].items():
            missing = [f for f in wanted if f not in source.images]
            if missing:
                raise DataFormatError(f"{folder / camera}: frame {missing[0]:06d}.png is needed but not there")
    with contextlib.ExitStack() as stack:
        tmps = {c.name: stack.enter_context(atomic_dir(outs[c.name], force=force)) for c in conditions}
        for tmp in tmps.values():
            for sequence in frames:
                _sequence_files(Path(root), sequence, tmp / "sequences" / sequence, labels)
        chunks = [
            _Chunk(sequence=sequence, frames=tuple(wanted[i:i + CHUNK_FRAMES]), sources=sources[sequence],
                   conditions=tuple(conditions), outs=tmps, seed=seed, backend=backend, device=device,
                   recorded=None if recorded is None else {k: recorded[k][sequence] for k in recorded})
            for sequence, wanted in frames.items() for i in range(0, len(wanted), CHUNK_FRAMES)
        ]
        results = _map_chunks(chunks, jobs)
        documents = {}
        for condition in conditions:
            records: dict[str, dict[str, corruptions.Record]] = {}
            hashes: dict[str, dict[str, dict[str, str]]] = {}
            for chunk, result in zip(chunks, results):
                for camera, (record, shas) in result[condition.name].items():
                    merged = records.setdefault(chunk.sequence, {})
                    merged[camera] = record if camera not in merged else merged[camera].merged(record)
                    hashes.setdefault(chunk.sequence, {}).setdefault(camera, {}).update(
                        {sk.frame_name(f): sha for f, sha in shas.items()})
            document = corruptions.records_document(condition.corruption, condition.severity_name, condition.table,
                                                    seed, records)
            document = records_with_depth({**document, "backend": backend}, sources, relative=True)
            document["tree"] = {"format": TREE_FORMAT, "labels": labels, "cameras": list(cameras),
                                "root_content_hash": _root_hash(Path(root))}
            document["images"] = hashes
            write_json(tmps[condition.name] / RECORDS_FILE, document)
            if labels == "link":
                write_json(tmps[condition.name] / MANIFEST_NAME, _manifest(Path(root), tmps[condition.name],
                                                                          condition.name, list(frames)))
            if finish is not None:
                finish(condition, tmps[condition.name])
            documents[condition.name] = document
    return documents


def _root_hash(root: Path) -> str | None:
    path = root / MANIFEST_NAME
    if not path.is_file():
        return None
    import json

    return json.loads(path.read_text()).get("content_hash")


def _map_chunks(chunks: list[_Chunk], jobs: int) -> list[Any]:
    if jobs <= 1 or len(chunks) <= 1:
        return [_run_chunk(chunk) for chunk in chunks]
    context = multiprocessing.get_context("spawn")
    with concurrent.futures.ProcessPoolExecutor(max_workers=jobs, mp_context=context, initializer=_single_thread) as pool:
        return list(pool.map(_run_chunk, chunks))


def write_condition(data: Path, out: Path, *, corruption: str, severity_name: str, severity: Any, seed: int, window: int,
                    stereo: StereoSettings, backend: str = "opencv", device: str | None = None,
                    force: bool = False) -> tuple[dict[str, list[int]], StereoTree]:
    """A pipeline condition's tree, atomically: both cameras of every frame the val samples read
    (``write_trees`` with no label link), then the stereo depth of the corrupted pairs (``stereo_2/``)
    and the stereo settings used (``stereo.json``).

    Returns:
        ({sequence: frames}, the stereo depth's tallies against the reference depth).
    """
    root, manifest = resolve_tree(data)
    _, frames = val_frames(data, window)
    name = corruptions.condition_name(corruption, severity_name)
    result: dict[str, StereoTree] = {}

    def stereo_of_pairs(_: Condition, tmp: Path) -> None:
        result["tree"] = write_stereo_tree(tmp, root, frames, tmp, stereo, grid=grid_from_manifest(manifest))
        write_json(tmp / STEREO_SETTINGS_FILE, asdict(stereo))

    write_trees(root, {name: out}, [Condition(name=name, corruption=corruption, severity_name=severity_name, table=severity)],
                frames, seed=seed, backend=backend, device=device, stereo=stereo, labels="none", force=force,
                finish=stereo_of_pairs)
    return frames, result["tree"]
