"""Read a source's frames with their depth and corrupt them, chunk by chunk; write one image and its record.

Frames are read and corrupted ``CHUNK_FRAMES`` at a time, so a long sequence never sits in memory
whole; a stale frame-drop frame whose source lies before its chunk has the source read too, so every
frame's output is what a whole-sequence call would give.
"""

from __future__ import annotations

import dataclasses
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

import numpy as np

import corruptions
from corruptions.errors import BadImage
from reliocc.atomic import write_json
from reliocc.conditions.depth import DepthSource, pair_depth
from reliocc.conditions.sources import FrameSource
from reliocc.data import semantickitti as sk

__all__ = ["CHUNK_FRAMES", "read_frames", "apply_chunk", "corrupt_window", "corrupt_frames", "write_image", "write_single", "record_path",
           "check_single_output"]

CHUNK_FRAMES = 32


def write_image(path: Path, image: np.ndarray) -> None:
    """Write an RGB PNG atomically, creating folders."""
    path.parent.mkdir(parents=True, exist_ok=True)
    sk.write_image(path, image)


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


def _stereo_depth(source: FrameSource, frame: int, image: np.ndarray) -> np.ndarray:
    partner_path = source.depth_source.partner[frame]  # type: ignore[index]
    if not partner_path.is_file():
        raise BadImage(f"{partner_path}: the other camera's frame is needed for the stereo depth of "
                       f"{source.images[frame].name} but is not there")
    partner = sk.read_image(partner_path)
    if partner.shape != image.shape:
        raise BadImage(f"{partner_path}: size {partner.shape[1]}x{partner.shape[0]} differs from "
                       f"{image.shape[1]}x{image.shape[0]} of {source.images[frame].name}")
    return pair_depth(image, partner, source.intrinsics, source.depth_source)


def read_frames(source: FrameSource, frames: Sequence[int]) -> tuple[np.ndarray, np.ndarray | None]:
    """(T, H, W, 3) uint8 RGB frames and (T, H, W) depth in metres along the ray (None when the source
    has no depth: its ``depth_source`` is ``none`` or ``flat_road``)."""
    images = []
    for f in frames:
        if f not in source.images:
            raise BadImage(f"{source.path}: frame {f} is needed but not there")
        image = sk.read_image(source.images[f])
        if images and image.shape != images[0].shape:
            raise BadImage(f"{source.images[f]}: size {image.shape[1]}x{image.shape[0]} differs from "
                           f"{images[0].shape[1]}x{images[0].shape[0]} of the other frames")
        images.append(image)
    kind = source.depth_source.kind
    if kind == "stereo":
        return np.stack(images), np.stack([_stereo_depth(source, f, image) for f, image in zip(frames, images)])
    if kind not in ("given", "rendered"):
        return np.stack(images), None
    depths = []
    for f, image in zip(frames, images):
        depth = _read_depth(source.depth[f])
        if depth.shape != image.shape[:2]:
            raise BadImage(f"{source.depth[f]}: depth is {depth.shape[1]}x{depth.shape[0]}, expected "
                           f"{image.shape[1]}x{image.shape[0]} like {source.images[f].name}")
        depths.append(depth)
    return np.stack(images), np.stack(depths)


def _stale_sources(record: corruptions.Record, frames: Sequence[int]) -> list[int]:
    """Frames outside ``frames`` that a stale frame-drop frame of ``record`` repeats (sorted)."""
    sources = {getattr(p, "source", None) for p in record.frame_params} - {None} - set(frames)
    return sorted(sources)  # type: ignore[arg-type]


def apply_chunk(
    source: FrameSource, frames: Sequence[int], images: np.ndarray, depth: np.ndarray | None, record: corruptions.Record,
    *, window_record: Callable[[Sequence[int]], corruptions.Record], backend: str = "opencv", device: str | None = None,
) -> np.ndarray:
    """Apply ``record`` (of exactly ``frames``) to already read ``images`` / ``depth`` of those frames.

    A stale frame-drop frame whose source lies outside ``frames`` has that source read from ``source``
    and the record of the wider window taken from ``window_record(window)`` (the same draws: records
    are keyed by frame), so the output is what a whole-sequence call would give.

    Returns:
        (T, H, W, 3) uint8, one per frame of ``frames``.
    """
    extra = _stale_sources(record, frames)
    missing = [f for f in extra if f not in source.images]
    if missing:
        raise BadImage(f"{source.path}: a stale frame_drop frame repeats frame {missing[0]}, which the input "
                       "lacks; give the earlier frames too")
    if not extra:
        return corruptions.apply(images, record, depth=depth, intrinsics=source.intrinsics, backend=backend, device=device)
    window = sorted(set(frames) | set(extra))  # only frame drop repeats frames, and it reads no depth
    more = read_frames(dataclasses.replace(source, depth_source=DepthSource(kind="none")), extra)[0]
    if more.shape[1:] != images.shape[1:]:
        raise BadImage(f"{source.images[extra[0]]}: size {more.shape[2]}x{more.shape[1]} differs from "
                       f"{images.shape[2]}x{images.shape[1]} of the other frames")
    by_frame, at = {f: i for i, f in enumerate(frames)}, {f: i for i, f in enumerate(extra)}
    stacked = np.stack([images[by_frame[f]] if f in by_frame else more[at[f]] for f in window])
    out = corruptions.apply(stacked, window_record(window), intrinsics=source.intrinsics, backend=backend, device=device)
    position = {f: i for i, f in enumerate(window)}
    return out[[position[f] for f in frames]]


def corrupt_window(
    source: FrameSource, frames: Sequence[int], corruption: str, severity_name: str, table: Any, seed: int,
    *, backend: str = "opencv", device: str | None = None,
) -> tuple[np.ndarray, corruptions.Record]:
    """Corrupt some frames of a source (its camera's record): (T, H, W, 3) uint8 outputs and the record."""
    frames = list(frames)

    def draw(window: Sequence[int]) -> corruptions.Record:
        return corruptions.sample(corruption, severity_name, table, seed=seed, sequence=source.sequence,
                                  frames=list(window), camera=source.camera)

    record = draw(frames)
    images, depth = read_frames(source, frames)
    return apply_chunk(source, frames, images, depth, record, window_record=draw, backend=backend, device=device), record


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
    write_image(output, image)
    write_json(record_path(output), document)


def record_path(output: Path) -> Path:
    """The record file of a single-image output: ``OUTPUT`` with ``.json`` for ``.png`` (``out.png`` -> ``out.json``)."""
    return Path(output).with_suffix(".json")


def check_single_output(output: Path) -> None:
    """The output of one image must be a ``.png`` file (lossless, so it replays exactly), not a folder.

    Raises:
        BadImage: another suffix, or an existing folder.
    """
    if Path(output).suffix.lower() != ".png":
        raise BadImage(f"{output}: the output of one image must be a .png file (lossless, so it replays exactly)")
    if Path(output).is_dir():
        raise BadImage(f"{output}: is a folder; one image needs an output file")
