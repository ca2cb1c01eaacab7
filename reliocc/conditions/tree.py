"""A condition's tree: both cameras of every frame the val split's samples read, corrupted, with their stereo depth.

``write_condition`` writes ``OUT/sequences/SS/image_2|image_3/FFFFFF.png`` (``clean``: copied byte
for byte), ``OUT/sequences/SS/calib.txt``, ``records.json`` (one record per sequence and camera,
sharing the draws the rig shares, and each camera's depth source: ``docs/corruptions.md``), then
the stereo depth of the corrupted pairs (``stereo_2/``) and the settings it used (``stereo.json``).
"""

from __future__ import annotations

import shutil
from collections.abc import Mapping
from dataclasses import asdict
from pathlib import Path
from typing import Any

import corruptions
from corruptions.errors import BadImage
from reliocc.atomic import atomic_dir, write_json
from reliocc.conditions.frames import corrupt_frames, write_image
from reliocc.conditions.sources import FrameSource, sequence_sources
from reliocc.data import semantickitti as sk
from reliocc.data.manifest import grid_from_manifest, resolve_tree, splits_for
from reliocc.stereo.settings import StereoSettings
from reliocc.stereo.tree import StereoTree, write_stereo_tree

__all__ = ["STEREO_SETTINGS_FILE", "val_frames", "records_with_depth", "write_corrupted_val", "write_condition"]

STEREO_SETTINGS_FILE = "stereo.json"
"""The stereo settings a condition's ``stereo_2/`` was computed with, inside its tree."""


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


def records_with_depth(document: dict[str, Any], sources: Mapping[str, Mapping[str, FrameSource]]) -> dict[str, Any]:
    """A records document with its ``depth`` section: ``{sequence: {camera: DepthSource.to_json()}}``."""
    return {**document, "depth": {seq: {camera: source.depth_source.to_json() for camera, source in cameras.items()}
                                  for seq, cameras in sources.items()}}


def write_corrupted_val(data: Path, folder: Path, *, corruption: str, severity_name: str, severity: Any, seed: int,
                        window: int, stereo: StereoSettings | None = None, backend: str = "opencv",
                        device: str | None = None) -> dict[str, list[int]]:
    """Corrupt both cameras of every frame the val split's samples read into ``folder`` (not atomic:
    the caller writes into a temporary folder it renames when complete).

    Args:
        data: a dataset folder (``manifest.json``); every val sequence must have ``image_3``.
        folder: gets ``sequences/SS/image_2|image_3/FFFFFF.png``, ``sequences/SS/calib.txt`` (so the
            copy is a stereo tree of its own) and ``records.json``.
        corruption, severity_name, severity: the condition and its level's table (the corruption's
            severity dataclass; ``clean`` copies the frames byte for byte).
        seed: the corruptions seed; ``window``: previous frames per sample.
        stereo: matcher settings for the depth of a depth-aware corruption where the tree has no
            rendered ``depth_2/`` / ``depth_3/`` (a real tree): the clean pair's SGBM depth.
        backend, device: ``opencv`` (numpy) or ``kornia`` (torch, on ``device``); same bytes within
            the parity tolerance.

    Returns:
        {sequence: frames written} (each frame in both cameras).

    Raises:
        DataFormatError: a val sequence without ``image_3``, a missing or mis-sized frame, a calib
            without a rectified P3, depth needed but none to be had (one line naming the file).
    """
    root, wanted_frames = val_frames(data, window)
    needs_depth = corruptions.get(corruption).uses_depth
    records: dict[str, dict[str, corruptions.Record]] = {}
    sources: dict[str, dict[str, FrameSource]] = {}
    for sequence, wanted in wanted_frames.items():
        sk.check_stereo_sequence(root, sequence, wanted)
        sources[sequence] = sequence_sources(sk.sequence_dir(root, sequence), sequence=sequence, needs_depth=needs_depth,
                                             stereo=stereo, cameras=sk.CAMERAS)
    for sequence, wanted in wanted_frames.items():
        records[sequence] = {}
        target = folder / "sequences" / sequence
        target.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(sk.sequence_dir(root, sequence) / "calib.txt", target / "calib.txt")  # a stereo tree of its own
        for camera, source in sources[sequence].items():
            if corruption == corruptions.CLEAN:  # byte-identical copies
                for f in wanted:
                    (target / source.names[f]).parent.mkdir(parents=True, exist_ok=True)
                    shutil.copyfile(source.images[f], target / source.names[f])
                records[sequence][camera] = corruptions.sample(corruption, severity_name, severity, seed=seed,
                                                               sequence=sequence, frames=wanted, camera=camera)
            else:
                records[sequence][camera] = corrupt_frames(
                    source, wanted, corruption, severity_name, severity, seed, backend=backend, device=device,
                    write=lambda f, image, source=source: write_image(target / source.names[f], image),
                )
    document = corruptions.records_document(corruption, severity_name, severity, seed, records)
    write_json(folder / "records.json", records_with_depth({**document, "backend": backend}, sources))
    return wanted_frames


def write_condition(data: Path, out: Path, *, corruption: str, severity_name: str, severity: Any, seed: int, window: int,
                    stereo: StereoSettings, backend: str = "opencv", device: str | None = None,
                    force: bool = False) -> tuple[dict[str, list[int]], StereoTree]:
    """A condition's tree, atomically: both cameras of the val frames corrupted (``write_corrupted_val``),
    then their stereo depth (``stereo_2/``) and the stereo settings used (``stereo.json``).

    Returns:
        ({sequence: frames}, the stereo depth's tallies against the reference depth).
    """
    root, manifest = resolve_tree(data)
    with atomic_dir(out, force=force) as tmp:
        frames = write_corrupted_val(data, tmp, corruption=corruption, severity_name=severity_name, severity=severity,
                                     seed=seed, window=window, stereo=stereo, backend=backend, device=device)
        tree = write_stereo_tree(tmp, root, frames, tmp, stereo, grid=grid_from_manifest(manifest))
        write_json(tmp / STEREO_SETTINGS_FILE, asdict(stereo))
    return frames, tree
