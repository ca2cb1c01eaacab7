"""Predictions made elsewhere (MonoScene, VoxFormer, SGN, ...): find, check and evaluate them.

Two formats (``prediction_format`` tells which a folder holds): the official SemanticKITTI
``FFFFFF.label`` (+ ``FFFFFF.conf.npz``), read by ``reliocc.metrics.label_predictions``, and the
npz of full scores below.

Layout of the npz format: one file per labelled frame, ``PRED_DIR/sequences/SS/predictions/FFFFFF.npz``, holding
exactly one of ``logits`` or ``probs`` of shape (C, X, Y, Z), float16 or float32, and optionally
``uncertainty`` (X, Y, Z) float16/float32 sigma > 0 (then PRR is also ranked by it; give it in every
file or in none). Other arrays in the file are ignored. Files are read with ``allow_pickle=False``.

Every file is checked from its array headers before any data is read, and all problems (missing
and extra files, keys, shapes, dtypes) are reported in one error.
"""

from __future__ import annotations

import os
import re
import zipfile
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import torch

from reliocc.errors import DataFormatError, MetricInputError
from reliocc.metrics.accumulators import OccupancyMetrics

PREDICTION_KEYS = ("logits", "probs")
UNCERTAINTY_KEY = "uncertainty"
ALLOWED_DTYPES = (np.dtype(np.float16), np.dtype(np.float32))
_FRAME_FILE = re.compile(r"^(\d{6})\.npz$")
_LABEL_FILE = re.compile(r"^(\d{6})\.label$")
_MAX_LISTED = 10


@dataclass(frozen=True, slots=True, kw_only=True)
class PredictionFile:
    """One checked prediction file: where it is, which frame it scores and which array it holds."""

    sequence: str
    frame: int
    path: Path
    key: str  # "logits" or "probs"
    has_uncertainty: bool


def prediction_path(pred_dir: str | os.PathLike[str], sequence: str, frame: int) -> Path:
    """``PRED_DIR/sequences/SS/predictions/FFFFFF.npz``."""
    return Path(pred_dir) / "sequences" / sequence / "predictions" / f"{frame:06d}.npz"


def prediction_format(pred_dir: str | os.PathLike[str], sequences: Iterable[str]) -> str:
    """``"label"`` when the split's ``predictions/`` folders hold ``FFFFFF.label`` files (the official
    format), ``"npz"`` when they hold ``FFFFFF.npz`` (``FFFFFF.conf.npz`` files do not count).

    Raises:
        DataFormatError: both kinds, or neither (naming the layouts expected).
    """
    pred_dir, sequences = Path(pred_dir), list(sequences)
    if not (pred_dir / "sequences").is_dir():
        raise DataFormatError(f"{pred_dir}: no 'sequences' folder; expected {pred_dir}/sequences/SS/predictions/"
                              "FFFFFF.label (+ FFFFFF.conf.npz) or FFFFFF.npz")
    found = {"npz": 0, "label": 0}
    for sequence in sequences:
        folder = pred_dir / "sequences" / sequence / "predictions"
        if folder.is_dir():
            for entry in os.listdir(folder):
                found["npz"] += bool(_FRAME_FILE.match(entry))
                found["label"] += bool(_LABEL_FILE.match(entry))
    if found["npz"] and found["label"]:
        raise DataFormatError(f"{pred_dir}: holds {found['label']} FFFFFF.label and {found['npz']} FFFFFF.npz "
                              "prediction files; expected one format")
    if not (found["npz"] or found["label"]):
        raise DataFormatError(f"{pred_dir}: no prediction files for sequences {', '.join(sequences) or '(none)'}; "
                              "expected sequences/SS/predictions/FFFFFF.label (+ FFFFFF.conf.npz) or FFFFFF.npz")
    return "label" if found["label"] else "npz"


def read_npz_headers(path: Path) -> dict[str, tuple[tuple[int, ...], np.dtype]]:
    """Array name -> (shape, dtype) of an ``.npz`` file, from the headers only (no data read)."""
    headers: dict[str, tuple[tuple[int, ...], np.dtype]] = {}
    try:
        with zipfile.ZipFile(path) as archive:
            for member in archive.namelist():
                if not member.endswith(".npy"):
                    continue
                with archive.open(member) as handle:
                    version = np.lib.format.read_magic(handle)
                    if version == (1, 0):
                        shape, _, dtype = np.lib.format.read_array_header_1_0(handle)
                    else:
                        shape, _, dtype = np.lib.format.read_array_header_2_0(handle)
                headers[member[: -len(".npy")]] = (tuple(int(n) for n in shape), np.dtype(dtype))
    except (OSError, zipfile.BadZipFile, ValueError) as exc:
        raise DataFormatError(f"{path}: not a readable .npz file ({exc.__class__.__name__}: {exc})".splitlines()[0]) from None
    return headers


def _check_file(
    path: Path, num_classes: int, grid_shape: tuple[int, int, int]
) -> tuple[str | None, bool, list[str]]:
    """(key, has_uncertainty, problems) of one prediction file."""
    try:
        headers = read_npz_headers(path)
    except DataFormatError as exc:
        return None, False, [str(exc)]
    found = [k for k in PREDICTION_KEYS if k in headers]
    if len(found) != 1:
        what = "both" if found else "neither"
        return None, False, [f"{path}: holds {what} of 'logits' and 'probs' (arrays: {sorted(headers)}); expected exactly one"]
    key = found[0]
    problems = []
    shape, dtype = headers[key]
    expected = (num_classes, *grid_shape)
    if shape != expected:
        hint = ""
        if len(shape) == 4 and shape[0] == num_classes and all(s and e % s == 0 for s, e in zip(shape[1:], grid_shape)):
            ratios = {e // s for s, e in zip(shape[1:], grid_shape)}
            if len(ratios) == 1 and ratios != {1}:
                factor = ratios.pop()
                hint = f" (that grid at 1:{factor}: is the grid downsample factor {factor}?)"
        problems.append(f"{path}: '{key}' has shape {shape}; expected {expected}{hint}")
    if dtype not in ALLOWED_DTYPES:
        problems.append(f"{path}: '{key}' has dtype {dtype}; expected float16 or float32")
    has_uncertainty = UNCERTAINTY_KEY in headers
    if has_uncertainty:
        u_shape, u_dtype = headers[UNCERTAINTY_KEY]
        if u_shape != grid_shape:
            problems.append(f"{path}: '{UNCERTAINTY_KEY}' has shape {u_shape}; expected {grid_shape}")
        if u_dtype not in ALLOWED_DTYPES:
            problems.append(f"{path}: '{UNCERTAINTY_KEY}' has dtype {u_dtype}; expected float16 or float32")
    return key, has_uncertainty, problems


def _listing(kind: str, items: list[str]) -> str:
    shown = ", ".join(items[:_MAX_LISTED])
    more = f" and {len(items) - _MAX_LISTED} more" if len(items) > _MAX_LISTED else ""
    return f"{len(items)} {kind}: {shown}{more}"


def plan_predictions(
    pred_dir: str | os.PathLike[str],
    frames: Mapping[str, Iterable[int]],
    *,
    num_classes: int,
    grid_shape: tuple[int, int, int],
) -> list[PredictionFile]:
    """Check that ``pred_dir`` holds exactly one valid file per labelled frame.

    Args:
        frames: sequence -> labelled frame numbers of the evaluated split.
        grid_shape: (X, Y, Z) the predictions must have.
    Returns:
        the files, sorted by sequence then frame.
    Raises:
        DataFormatError: one message listing every missing or extra file and every bad key, shape or dtype.
    """
    pred_dir = Path(pred_dir)
    if not (pred_dir / "sequences").is_dir():
        raise DataFormatError(f"{pred_dir}: no 'sequences' folder; expected {pred_dir}/sequences/SS/predictions/FFFFFF.npz")
    missing: list[str] = []
    extra: list[str] = []
    problems: list[str] = []
    planned: list[PredictionFile] = []
    for sequence in sorted(frames):
        wanted = sorted(set(int(f) for f in frames[sequence]))
        folder = pred_dir / "sequences" / sequence / "predictions"
        present = set()
        if folder.is_dir():
            for entry in os.listdir(folder):
                match = _FRAME_FILE.match(entry)
                if match:
                    present.add(int(match.group(1)))
        extra += [str(prediction_path(pred_dir, sequence, f)) for f in sorted(present - set(wanted))]
        for frame in wanted:
            path = prediction_path(pred_dir, sequence, frame)
            if frame not in present:
                missing.append(str(path))
                continue
            key, has_uncertainty, bad = _check_file(path, num_classes, grid_shape)
            problems += bad
            if key is not None:
                planned.append(
                    PredictionFile(sequence=sequence, frame=frame, path=path, key=key, has_uncertainty=has_uncertainty)
                )
    with_sigma = [p for p in planned if p.has_uncertainty]
    if with_sigma and len(with_sigma) != len(planned):
        without = [str(p.path) for p in planned if not p.has_uncertainty]
        problems.append(
            f"'{UNCERTAINTY_KEY}' is in {len(with_sigma)} of {len(planned)} files; give it in all or none "
            f"({_listing('without it', without)})"
        )
    parts = []
    if missing:
        parts.append(_listing("missing prediction files", missing))
    if extra:
        parts.append(_listing("extra prediction files (frames without labels)", extra))
    if problems:
        parts.append(_listing("bad files", problems))
    if parts:
        raise DataFormatError(f"{pred_dir}: " + "; ".join(parts))
    if not planned:
        raise DataFormatError(f"{pred_dir}: the split has no labelled frames to evaluate")
    return planned


def evaluate_prediction_files(
    files: Iterable[PredictionFile],
    read_labels: Callable[[str, int], np.ndarray],
    metrics: OccupancyMetrics,
    *,
    device: torch.device | str = "cpu",
    progress: Callable[[PredictionFile], None] | None = None,
) -> OccupancyMetrics:
    """Stream every file into ``metrics`` (one scan at a time) and return it.

    Args:
        read_labels: (sequence, frame) -> (X, Y, Z) integer labels at the predictions' grid, 255 = ignore.
    Raises:
        MetricInputError: a file's values are invalid (the message names the file).
    """
    for item in files:
        labels = torch.from_numpy(np.ascontiguousarray(read_labels(item.sequence, item.frame))).unsqueeze(0)
        with np.load(item.path, allow_pickle=False) as archive:
            scores = archive[item.key]
            sigma = archive[UNCERTAINTY_KEY] if item.has_uncertainty else None
        values = torch.from_numpy(scores).unsqueeze(0).to(device)
        if item.key == "probs":
            check_probability_file(item.path, values)
        uncertainty = None if sigma is None else torch.from_numpy(sigma).unsqueeze(0).to(device)
        try:
            if item.key == "logits":
                metrics.update_logits(values, labels.to(device), uncertainty)
            else:
                metrics.update(values, labels.to(device), uncertainty)
        except MetricInputError as exc:
            raise MetricInputError(f"{item.path}: {exc}") from None
        if progress is not None:
            progress(item)
    return metrics


def check_probability_file(path: Path, probs: torch.Tensor) -> None:
    """A ``probs`` array must sum to 1 over its classes at every voxel of the file (the tolerance of the
    metrics); the one-line error counts the voxels of the whole file and names the key for logits.

    Args:
        probs: (1, C, X, Y, Z) the file's array.
    """
    from reliocc.metrics.definitions import PROBABILITY_SUM_TOLERANCE

    sums = probs.float().sum(dim=1)
    off = ~((sums - 1).abs() <= PROBABILITY_SUM_TOLERANCE)  # NaN counts as off
    count = int(off.sum())
    if count:
        raise MetricInputError(
            f"{path}: 'probs' sums to 1 over the classes at {sums.numel() - count} of {sums.numel()} voxels (off by "
            f"more than {PROBABILITY_SUM_TOLERANCE:g} at {count}, e.g. {float(sums[off][0]):.4g}); if the array holds "
            "scores before the softmax, store it under the key 'logits'")
