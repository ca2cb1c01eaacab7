"""Corrupted copies of camera frames: find an input's frames, corrupt them in chunks, write a tree.

``write_corrupted_val`` writes the corrupted copy of both cameras of every frame the val split's
samples read (``OUT/sequences/SS/image_2|image_3/FFFFFF.png`` + ``records.json``, one record per
sequence and camera, sharing the draws the rig shares: ``docs/corruptions.md``); ``discover`` /
``rig_sources`` / ``corrupt_frames`` serve ``reliocc corrupt`` on an image, a folder or a sequence. Frames are read and corrupted
``CHUNK_FRAMES`` at a time, so a long sequence never sits in memory whole; a stale frame-drop frame
whose source lies before its chunk has the source read too, so every frame's output is what a
whole-sequence call would give.
"""

from __future__ import annotations

import shutil
from collections.abc import Callable, Sequence
from dataclasses import asdict, dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

import corruptions
from corruptions.errors import BadImage
from reliocc.atomic import atomic_dir, write_json
from reliocc.data import semantickitti as sk
from reliocc.data.manifest import grid_from_manifest, resolve_tree, splits_for
from reliocc.stereo.settings import StereoSettings
from reliocc.stereo.tree import StereoTree, write_stereo_tree

__all__ = [
    "FrameSource", "discover", "rig_sources", "read_frames", "corrupt_window", "corrupt_frames", "write_corrupted_val",
    "write_condition", "write_single", "val_frames", "write_image",
]

CHUNK_FRAMES = 32
IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
DEPTH_SUFFIXES = (".png", ".npy")


@dataclass(frozen=True, slots=True, kw_only=True)
class FrameSource:
    """The frames of one input (one camera): ``kind`` image | folder | sequence; ``names`` are output
    paths relative to the output folder; ``depth`` maps frames to depth files (may be empty)."""

    kind: str
    path: Path
    sequence: str
    images: dict[int, Path]
    names: dict[int, str]
    depth: dict[int, Path] = field(default_factory=dict)
    intrinsics: np.ndarray | None = None
    camera: str = sk.CAMERAS[0]


def write_image(path: Path, image: np.ndarray) -> None:
    """Write an RGB PNG atomically, creating folders."""
    path.parent.mkdir(parents=True, exist_ok=True)
    sk.write_image(path, image)


def _frame_numbers(paths: Sequence[Path]) -> list[int]:
    """Frame indices from all-digit file stems, else positions in name order."""
    stems = [p.stem for p in paths]
    if all(s.isdigit() for s in stems) and len({int(s) for s in stems}) == len(stems):
        return [int(s) for s in stems]
    return list(range(len(paths)))


def _depth_files(folder: Path, images: dict[int, Path]) -> dict[int, Path]:
    found = {}
    for f, image in images.items():
        for suffix in DEPTH_SUFFIXES:
            candidate = folder / f"{image.stem}{suffix}"
            if candidate.is_file():
                found[f] = candidate
                break
        else:
            raise BadImage(f"{folder}: no depth file {image.stem}.png or {image.stem}.npy for {image.name}")
    return found


def _in_sequence(folder: Path) -> Path | None:
    """The sequence folder when ``folder`` is the ``image_2/`` of a SemanticKITTI sequence."""
    return folder.parent if folder.name == "image_2" else None


def _intrinsics(sequence_folder: Path | None) -> np.ndarray | None:
    calib = sequence_folder / "calib.txt" if sequence_folder is not None else None
    return sk.read_calib(calib).K2 if calib is not None and calib.is_file() else None


def discover(path: Path, *, depth: Path | None, sequence: str | None) -> FrameSource:
    """Find the frames of an image, a folder of images, or a sequence folder (with image_2/).

    An image or folder inside a sequence's ``image_2/`` gets that sequence's id, its ``depth_2/``
    and its ``calib.txt``, so it is corrupted exactly as the whole sequence would be. A dataset
    folder (``manifest.json``) or a tree (``sequences/``) stands for its first val sequence.
    """
    if path.is_dir() and (path / "manifest.json").is_file():
        root, manifest = resolve_tree(path)
        path = sk.sequence_dir(root, splits_for(root, manifest, "val")[0])
    elif path.is_dir() and (path / "sequences").is_dir():
        names = sorted(p.name for p in (path / "sequences").iterdir() if (p / "image_2").is_dir())
        if not names:
            raise BadImage(f"{path / 'sequences'}: no sequence folder with image_2/")
        path = path / "sequences" / names[0]
    if path.is_file():
        frame = int(path.stem) if path.stem.isdigit() else 0
        seq_folder = _in_sequence(path.parent)
        depths: dict[int, Path] = {}
        if depth is not None:
            if not depth.is_file():
                raise BadImage(f"{depth}: depth for one image must be a file (.png uint16 mm or .npy metres)")
            depths = {frame: depth}
        elif seq_folder is not None and (seq_folder / "depth_2" / f"{path.stem}.png").is_file():
            depths = {frame: seq_folder / "depth_2" / f"{path.stem}.png"}
        name = sequence or (seq_folder.name if seq_folder is not None else path.parent.resolve().name) or "0"
        return FrameSource(kind="image", path=path, sequence=name, images={frame: path}, names={frame: path.name},
                           depth=depths, intrinsics=_intrinsics(seq_folder))
    if not path.is_dir():
        raise BadImage(f"{path}: no such image or folder")
    if _in_sequence(path) is not None and (path.parent / "calib.txt").is_file():
        path = path.parent  # sequences/SS/image_2 -> sequences/SS
    if (path / "image_2").is_dir():
        files = sorted((path / "image_2").glob("*.png"))
        images = dict(zip(_frame_numbers(files), files))
        if not images:
            raise BadImage(f"{path / 'image_2'}: no PNG frames")
        depth_dir = depth if depth is not None else path / "depth_2"
        return FrameSource(
            kind="sequence", path=path, sequence=sequence or path.resolve().name, images=images,
            names={f: f"image_2/{p.name}" for f, p in images.items()},
            depth=_depth_files(depth_dir, images) if depth_dir.is_dir() else {},
            intrinsics=_intrinsics(path),
        )
    files = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise BadImage(f"{path}: no images ({', '.join(IMAGE_SUFFIXES)}) and no image_2/ folder")
    images = dict(zip(_frame_numbers(files), files))
    if depth is not None and not depth.is_dir():
        raise BadImage(f"{depth}: depth for a folder of frames must be a folder of depth files")
    return FrameSource(
        kind="folder", path=path, sequence=sequence or path.resolve().name, images=images,
        names={f: f"{p.stem}.png" for f, p in images.items()},
        depth=_depth_files(depth, images) if depth is not None else {},
    )


def rig_sources(sequence_folder: Path, *, sequence: str | None = None) -> dict[str, FrameSource]:
    """Every camera of a sequence folder (``image_2``, and ``image_3`` when it holds the same frames):
    each with its own depth (``depth_2`` / ``depth_3``, when present) and intrinsics (K2 / K3)."""
    root, name = sequence_folder.parent.parent, sequence_folder.name
    calib = sk.read_calib(sequence_folder / "calib.txt") if (sequence_folder / "calib.txt").is_file() else None
    sources = {}
    for camera in sk.sequence_cameras(root, name) or [sk.CAMERAS[0]]:
        frames = sk.list_frames(root, name, camera)
        if not frames:
            raise BadImage(f"{sequence_folder / camera}: no PNG frames")
        images = {f: sk.image_path(root, name, f, camera) for f in frames}
        depth_dir = sk.depth_path(root, name, frames[0], camera).parent
        sources[camera] = FrameSource(
            kind="sequence", path=sequence_folder, sequence=sequence or sequence_folder.resolve().name, images=images,
            names={f: f"{camera}/{p.name}" for f, p in images.items()},
            depth=_depth_files(depth_dir, images) if depth_dir.is_dir() else {},
            intrinsics=None if calib is None else (calib.K2 if camera == sk.CAMERAS[0] else calib.K3),
            camera=camera,
        )
    return sources


def _read_depth(path: Path) -> np.ndarray:
    if path.suffix == ".npy":
        try:
            depth = np.load(path, allow_pickle=False)
        except (OSError, ValueError) as exc:
            raise BadImage(f"{path}: not a readable .npy depth file ({exc.__class__.__name__})") from None
        if depth.ndim != 2 or not np.issubdtype(depth.dtype, np.floating):
            raise BadImage(f"{path}: depth must be (H, W) floating point metres; got {depth.dtype} {depth.shape}")
        return depth.astype(np.float32)
    return sk.read_depth(path)


def read_frames(source: FrameSource, frames: Sequence[int]) -> tuple[np.ndarray, np.ndarray | None]:
    """(T, H, W, 3) uint8 RGB frames and (T, H, W) depth in metres (None without depth files)."""
    images = []
    for f in frames:
        if f not in source.images:
            raise BadImage(f"{source.path}: frame {f} is needed but not there")
        image = sk.read_image(source.images[f])
        if images and image.shape != images[0].shape:
            raise BadImage(f"{source.images[f]}: size {image.shape[1]}x{image.shape[0]} differs from "
                           f"{images[0].shape[1]}x{images[0].shape[0]} of the other frames")
        images.append(image)
    if not source.depth:
        return np.stack(images), None
    depths = []
    for f, image in zip(frames, images):
        depth = _read_depth(source.depth[f])
        if depth.shape != image.shape[:2]:
            raise BadImage(f"{source.depth[f]}: depth is {depth.shape[1]}x{depth.shape[0]}, expected "
                           f"{image.shape[1]}x{image.shape[0]} like {source.images[f].name}")
        depths.append(depth)
    return np.stack(images), np.stack(depths)


def corrupt_window(
    source: FrameSource, frames: Sequence[int], corruption: str, severity_name: str, table: Any, seed: int,
    *, backend: str = "opencv", device: str | None = None,
) -> tuple[np.ndarray, corruptions.Record]:
    """Corrupt some frames of a source (its camera's record): (T, H, W, 3) uint8 outputs and the record."""
    frames = list(frames)
    record = corruptions.sample(corruption, severity_name, table, seed=seed, sequence=source.sequence, frames=frames,
                                camera=source.camera)
    sources = {getattr(p, "source", None) for p in record.frame_params} - {None} - set(frames)
    missing = sorted(sources - set(source.images))  # type: ignore[operator]
    if missing:
        raise BadImage(f"{source.path}: a stale frame_drop frame repeats frame {missing[0]}, which the input "
                       "lacks; give the earlier frames too")
    window = sorted(set(frames) | sources)  # type: ignore[arg-type]
    full = record if not sources else corruptions.sample(
        corruption, severity_name, table, seed=seed, sequence=source.sequence, frames=window, camera=source.camera
    )
    images, depth = read_frames(source, window)
    out = corruptions.apply(images, full, depth=depth, intrinsics=source.intrinsics, backend=backend, device=device)
    position = {f: i for i, f in enumerate(window)}
    return out[[position[f] for f in frames]], record


def corrupt_frames(
    source: FrameSource,
    frames: Sequence[int],
    corruption: str,
    severity_name: str,
    table: Any,
    seed: int,
    *,
    write: Callable[[int, np.ndarray], None],
    backend: str = "opencv",
    device: str | None = None,
) -> corruptions.Record:
    """Corrupt frames chunk by chunk, handing each output to ``write(frame, image)``; the merged record."""
    record = None
    frames = list(frames)
    for start in range(0, len(frames), CHUNK_FRAMES):
        chunk = frames[start : start + CHUNK_FRAMES]
        out, part = corrupt_window(source, chunk, corruption, severity_name, table, seed, backend=backend, device=device)
        for f, image in zip(chunk, out):
            write(f, image)
        record = part if record is None else record.merged(part)
    if record is None:
        raise BadImage(f"{source.path}: no frames to corrupt")
    return record


def write_single(output: Path, image: np.ndarray, document: dict[str, Any]) -> None:
    """One corrupted image and its record ``OUTPUT.json`` (each written atomically)."""
    if output.suffix.lower() != ".png":
        raise BadImage(f"{output}: the output of one image must be a .png file (lossless, so it replays exactly)")
    if output.is_dir():
        raise BadImage(f"{output}: is a folder; one image needs an output file")
    write_image(output, image)
    write_json(output.with_suffix(".json"), document)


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


def write_corrupted_val(data: Path, folder: Path, *, corruption: str, severity_name: str, severity: Any, seed: int,
                        window: int, backend: str = "opencv", device: str | None = None) -> dict[str, list[int]]:
    """Corrupt both cameras of every frame the val split's samples read into ``folder`` (not atomic:
    the caller writes into a temporary folder it renames when complete).

    Args:
        data: a dataset folder (``manifest.json``); every val sequence must have ``image_3``.
        folder: gets ``sequences/SS/image_2|image_3/FFFFFF.png``, ``sequences/SS/calib.txt`` (so the
            copy is a stereo tree of its own) and ``records.json``.
        corruption, severity_name, severity: the condition and its level's table (the corruption's
            severity dataclass; ``clean`` copies the frames byte for byte).
        seed: the corruptions seed; ``window``: previous frames per sample.
        backend, device: ``opencv`` (numpy) or ``kornia`` (torch, on ``device``); same bytes within
            the parity tolerance.

    Returns:
        {sequence: frames written} (each frame in both cameras).

    Raises:
        DataFormatError: a val sequence without ``image_3``, a missing or mis-sized frame, or a calib
            without a rectified P3 (one line naming the file).
    """
    root, wanted_frames = val_frames(data, window)
    records: dict[str, dict[str, corruptions.Record]] = {}
    for sequence, wanted in wanted_frames.items():
        sk.check_stereo_sequence(root, sequence, wanted)
        records[sequence] = {}
        target = folder / "sequences" / sequence
        target.mkdir(parents=True, exist_ok=True)
        shutil.copyfile(sk.sequence_dir(root, sequence) / "calib.txt", target / "calib.txt")  # a stereo tree of its own
        for camera, source in rig_sources(sk.sequence_dir(root, sequence), sequence=sequence).items():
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
    write_json(folder / "records.json", corruptions.records_document(corruption, severity_name, severity, seed, records))
    return wanted_frames


STEREO_SETTINGS_FILE = "stereo.json"
"""The stereo settings a condition's ``stereo_2/`` was computed with, inside its tree."""


def write_condition(data: Path, out: Path, *, corruption: str, severity_name: str, severity: Any, seed: int, window: int,
                    stereo: StereoSettings, backend: str = "opencv", device: str | None = None) -> tuple[dict[str, list[int]], StereoTree]:
    """A condition's tree, atomically: both cameras of the val frames corrupted (``write_corrupted_val``),
    then their stereo depth (``stereo_2/``) and the stereo settings used (``stereo.json``).

    Returns:
        ({sequence: frames}, the stereo depth's tallies against the reference depth).
    """
    root, manifest = resolve_tree(data)
    if out.exists() and not out.is_dir():
        raise BadImage(f"{out}: exists and is not a folder")
    with atomic_dir(out) as tmp:
        frames = write_corrupted_val(data, tmp, corruption=corruption, severity_name=severity_name, severity=severity,
                                     seed=seed, window=window, backend=backend, device=device)
        tree = write_stereo_tree(tmp, root, frames, tmp, stereo, grid=grid_from_manifest(manifest))
        write_json(tmp / STEREO_SETTINGS_FILE, asdict(stereo))
    return frames, tree
