"""What an input to ``reliocc corrupt`` holds: its frames per camera, their names, depth and intrinsics.

An input is one image, a folder of images, or a SemanticKITTI sequence folder (``image_2/``, with
``image_3/``, ``calib.txt`` and ``depth_2/`` / ``depth_3/`` used when present); a dataset folder
(``manifest.json``) or a tree (``sequences/``) stands for its first val (or first) sequence. The
folder given is the folder read, wherever it lies; its name is the sequence id of the random key
unless ``sequence`` says otherwise. Each camera's depth source is resolved here, before any work
(:mod:`reliocc.conditions.depth`), so a depth-aware corruption without depth is refused at once.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from corruptions.errors import BadImage
from reliocc.conditions.depth import DepthSource
from reliocc.data import semantickitti as sk
from reliocc.data.manifest import resolve_tree, splits_for
from reliocc.errors import DataFormatError
from reliocc.stereo.settings import StereoSettings, reaching

__all__ = ["FrameSource", "discover", "sequence_sources", "IMAGE_SUFFIXES", "DEPTH_SUFFIXES"]

IMAGE_SUFFIXES = (".png", ".jpg", ".jpeg", ".bmp", ".tif", ".tiff")
DEPTH_SUFFIXES = (".png", ".npy")
HOW_TO_GIVE_DEPTH = ("give --depth DIR (depth_2/FFFFFF.png in mm or .npy in metres, depth_3/ for camera 3) or "
                     "--flat-road-depth for the depth-free model")


@dataclass(frozen=True, slots=True, kw_only=True)
class FrameSource:
    """The frames of one input and one camera: ``kind`` image | folder | sequence; ``names`` are output
    paths relative to the output folder; ``depth`` maps frames to depth files (given or rendered
    sources), ``depth_source`` says where depth comes from; ``intrinsics`` (3, 3) pixels or None."""

    kind: str
    path: Path
    sequence: str
    images: dict[int, Path]
    names: dict[int, str]
    depth: dict[int, Path] = field(default_factory=dict)
    depth_source: DepthSource = field(default_factory=lambda: DepthSource(kind="none"))
    intrinsics: np.ndarray | None = None
    camera: str = sk.CAMERAS[0]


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


def _calib(sequence_folder: Path) -> sk.Calib | None:
    path = sequence_folder / "calib.txt"
    return sk.read_calib(path) if path.is_file() else None


def _partner(camera: str) -> str:
    return sk.CAMERAS[1] if camera == sk.CAMERAS[0] else sk.CAMERAS[0]


def _stereo_source(folder: Path, camera: str, images: dict[int, Path], calib: sk.Calib | None,
                   stereo: StereoSettings | None) -> DepthSource | None:
    """The clean pair's depth for ``camera``, or None when the folder has no rectified pair (or no settings)."""
    other = folder / _partner(camera)
    if stereo is None or calib is None or not other.is_dir():
        return None
    try:
        baseline = calib.stereo_baseline_m
    except DataFormatError:
        return None
    partner = {f: other / path.name for f, path in images.items()}
    focal = (calib.K2 if camera == sk.CAMERAS[0] else calib.K3)[0, 0]
    return DepthSource(kind="stereo", partner=partner, right=camera != sk.CAMERAS[0], baseline_m=baseline,
                       settings=reaching(stereo, focal, baseline))


def _sequence_depth(folder: Path, camera: str, images: dict[int, Path], *, depth: Path | None, needs_depth: bool,
                    flat_road: bool, stereo: StereoSettings | None, calib: sk.Calib | None) -> tuple[dict[int, Path], DepthSource]:
    """(depth files, source) of one camera of a sequence folder (module docstring of ``depth`` for the order)."""
    if not needs_depth:
        return {}, DepthSource(kind="none")
    if depth is not None:
        nested = depth / sk.depth_folder(camera)
        if nested.is_dir():
            return _depth_files(nested, images), DepthSource(kind="given", folder=nested)
        if camera == sk.CAMERAS[0]:
            return _depth_files(depth, images), DepthSource(kind="given", folder=depth)
    rendered = folder / sk.depth_folder(camera)
    if rendered.is_dir():
        return _depth_files(rendered, images), DepthSource(kind="rendered", folder=rendered)
    pair = _stereo_source(folder, camera, images, calib, stereo)
    if pair is not None:
        return {}, pair
    if flat_road:
        return {}, DepthSource(kind="flat_road")
    raise DataFormatError(f"{folder}: no depth for {camera} (no {sk.depth_folder(camera)}/, and no rectified pair "
                          f"{_partner(camera)}/ + calib.txt P2/P3 to compute it from); {HOW_TO_GIVE_DEPTH}")


def sequence_sources(folder: Path, *, sequence: str | None = None, depth: Path | None = None, needs_depth: bool = False,
                     flat_road: bool = False, stereo: StereoSettings | None = None,
                     cameras: Sequence[str] | None = None) -> dict[str, FrameSource]:
    """Every camera of the sequence folder ``folder`` (``image_2``, and ``image_3`` when it holds the same
    frames; or ``cameras``), each with its depth source and intrinsics (K2 / K3 of ``calib.txt``).

    Args:
        folder: the sequence folder itself (``.../sequences/08`` or any folder laid out like one).
        sequence: the id in the random key (default: the folder's name).
        depth: ``--depth``: a folder with ``depth_2/`` [``depth_3/``], or camera 2's depth files.
        needs_depth: whether the corruption reads depth; without it no depth is looked for.
        flat_road: accept the depth-free model where no depth can be had.
        stereo: matcher settings for depth from the clean pair (None: no stereo depth).
        cameras: the cameras to return (default: every camera the folder has).

    Raises:
        BadImage: a camera folder without PNG frames, a depth file missing for a frame.
        DataFormatError: depth needed but none to be had (the line says how to give it), a bad calib.txt.
    """
    folder = Path(folder)
    name = sequence or folder.resolve().name
    calib = _calib(folder)
    found = sk.folder_cameras(folder) or [sk.CAMERAS[0]]
    chosen = list(cameras) if cameras is not None else found
    sources = {}
    for camera in chosen:
        if camera not in found:
            raise DataFormatError(f"{folder / camera}: no frames of camera {camera} matching image_2/")
        frames = sk.folder_frames(folder, camera)
        if not frames:
            raise BadImage(f"{folder / camera}: no PNG frames")
        images = {f: folder / camera / f"{sk.frame_name(f)}.png" for f in frames}
        files, source = _sequence_depth(folder, camera, images, depth=depth, needs_depth=needs_depth,
                                        flat_road=flat_road, stereo=stereo, calib=calib)
        sources[camera] = FrameSource(
            kind="sequence", path=folder, sequence=name, images=images,
            names={f: f"{camera}/{p.name}" for f, p in images.items()}, depth=files, depth_source=source,
            intrinsics=None if calib is None else (calib.K2 if camera == sk.CAMERAS[0] else calib.K3), camera=camera,
        )
    return sources


def _dataset_sequence(path: Path) -> Path:
    """A dataset folder (manifest) or a tree (``sequences/``) -> its first val / first sequence folder."""
    if path.is_dir() and (path / "manifest.json").is_file():
        root, manifest = resolve_tree(path)
        return sk.sequence_dir(root, splits_for(root, manifest, "val")[0])
    if path.is_dir() and (path / "sequences").is_dir():
        names = sorted(p.name for p in (path / "sequences").iterdir() if (p / "image_2").is_dir())
        if not names:
            raise BadImage(f"{path / 'sequences'}: no sequence folder with image_2/")
        return path / "sequences" / names[0]
    return path


def _image_source(path: Path, *, depth: Path | None, sequence: str | None, needs_depth: bool, flat_road: bool,
                  stereo: StereoSettings | None) -> FrameSource:
    frame = int(path.stem) if path.stem.isdigit() else 0
    seq_folder = path.parent.parent if path.parent.name == sk.CAMERAS[0] and (path.parent.parent / "calib.txt").is_file() else None
    images = {frame: path}
    files: dict[int, Path] = {}
    source = DepthSource(kind="none")
    if needs_depth and depth is not None:
        if not depth.is_file():
            raise BadImage(f"{depth}: depth for one image must be a file (.png uint16 mm or .npy metres)")
        files, source = {frame: depth}, DepthSource(kind="given", folder=depth.parent)
    elif needs_depth and seq_folder is not None:
        files, source = _sequence_depth(seq_folder, sk.CAMERAS[0], images, depth=None, needs_depth=True,
                                        flat_road=flat_road, stereo=stereo, calib=_calib(seq_folder))
    elif needs_depth and flat_road:
        source = DepthSource(kind="flat_road")
    elif needs_depth:
        raise DataFormatError(f"{path}: the corruption needs depth and this image has none; "
                              "give --depth FILE (.png uint16 mm or .npy metres) or --flat-road-depth for the depth-free model")
    name = sequence or (seq_folder.name if seq_folder is not None else path.parent.resolve().name) or "0"
    return FrameSource(kind="image", path=path, sequence=name, images=images, names={frame: path.name}, depth=files,
                       depth_source=source, intrinsics=_calib(seq_folder).K2 if seq_folder is not None else None)


def discover(path: Path, *, depth: Path | None = None, sequence: str | None = None, needs_depth: bool = False,
             flat_road: bool = False, stereo: StereoSettings | None = None) -> FrameSource:
    """Find the frames (camera 2) of an image, a folder of images, or a sequence folder (with ``image_2/``).

    An image or folder inside a sequence's ``image_2/`` gets that sequence's id, depth and calib, so it
    is corrupted exactly as the whole sequence would be. Arguments as :func:`sequence_sources`;
    ``depth`` for one image is a file, for a folder of images a folder of files named like the images.

    Raises:
        BadImage: no such input, no images, a missing depth file.
        DataFormatError: depth needed but none to be had.
    """
    path = _dataset_sequence(Path(path))
    if path.is_file():
        return _image_source(path, depth=depth, sequence=sequence, needs_depth=needs_depth, flat_road=flat_road,
                             stereo=stereo)
    if not path.is_dir():
        raise BadImage(f"{path}: no such image or folder")
    if path.name == sk.CAMERAS[0] and (path.parent / "calib.txt").is_file():
        path = path.parent  # sequences/SS/image_2 -> sequences/SS
    if (path / sk.CAMERAS[0]).is_dir():
        return sequence_sources(path, sequence=sequence, depth=depth, needs_depth=needs_depth, flat_road=flat_road,
                                stereo=stereo, cameras=[sk.CAMERAS[0]])[sk.CAMERAS[0]]
    files = sorted(p for p in path.iterdir() if p.is_file() and p.suffix.lower() in IMAGE_SUFFIXES)
    if not files:
        raise BadImage(f"{path}: no images ({', '.join(IMAGE_SUFFIXES)}) and no image_2/ folder")
    images = dict(zip(_frame_numbers(files), files))
    if depth is not None and not depth.is_dir():
        raise BadImage(f"{depth}: depth for a folder of frames must be a folder of depth files")
    files_found: dict[int, Path] = {}
    source = DepthSource(kind="none")
    if needs_depth and depth is not None:
        files_found, source = _depth_files(depth, images), DepthSource(kind="given", folder=depth)
    elif needs_depth and flat_road:
        source = DepthSource(kind="flat_road")
    elif needs_depth:
        raise DataFormatError(f"{path}: the corruption needs depth and these frames have none; "
                              "give --depth DIR (FFFFFF.png uint16 mm or .npy metres, named like the frames) or "
                              "--flat-road-depth for the depth-free model")
    return FrameSource(kind="folder", path=path, sequence=sequence or path.resolve().name, images=images,
                       names={f: f"{p.stem}.png" for f, p in images.items()}, depth=files_found, depth_source=source)
