"""Predictions in the format the field writes: SemanticKITTI's official ``.label`` (+ a confidence file).

Layout, one file per labelled frame (what VoxFormer's and SGN's ``save_pred`` write for the official
``evaluate_completion.py`` of PRBonn/semantic-kitti-api)::

    PRED_DIR/sequences/SS/predictions/FFFFFF.label      uint16 little-endian RAW SemanticKITTI ids,
                                                         one per voxel of the label grid, flat C order
                                                         over (x, y, z), z fastest (4 MiB at 256x256x32)
    PRED_DIR/sequences/SS/predictions/FFFFFF.conf.npz   optional: ``confidence`` = probability of the
                                                         class in the .label, ``p_empty`` = probability
                                                         of empty; float16/float32, shape (X, Y, Z) or
                                                         (X*Y*Z,); optionally ``uncertainty`` sigma > 0

IoU and mIoU follow the official rule: raw ids go through ``learning_map`` (raw 0 stays empty; other
ids mapped to 0 become 255), voxels whose ground truth is 255 or ``.invalid`` are left out, and a 20 x
20 confusion matrix gives ``iou_completion = sum(conf[1:, 1:]) / (sum(conf) - conf[0, 0])`` and
``iou_mean`` = the mean of the 19 class IoUs. ``semantickitti_scores`` reproduces the official
``scores.txt`` arithmetic exactly (its ``+ 1e-15`` in the class unions included).

Stricter than the official script, with one line naming the file: every voxel of a ``.label`` must
hold an id that ``learning_map`` sends to a class (0, 10, 11, 13, ...); learning-space ids (0..19)
written as raw ids are refused (the official script crashes with an IndexError on those among the
evaluated voxels and ignores the others), as are ids it would treat as ``ignored`` (1, 52, 99).

With a confidence file the accumulator gets the distribution whose top-1 is the ``.label``'s class
with probability ``confidence``, whose empty class has ``p_empty``, and whose remaining mass is spread
evenly over the other classes; every metric of ``OccupancyMetrics`` (which reads only the top-1, its
probability and ``p_empty``) is then that of the model's own probabilities. Without one, IoU and mIoU
only: ``without_confidence`` marks PRR and ECE undefined.
"""

from __future__ import annotations

import os
import re
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch

from reliocc.atomic import atomic_file
from reliocc.classes import CLASS_NAMES, EMPTY, IGNORE, LEARNING_MAP, NUM_CLASSES, RAW_ID, UNLABELED_RAW
from reliocc.errors import ConfigError, DataFormatError, MetricInputError
from reliocc.metrics.accumulators import OccupancyMetrics
from reliocc.metrics.external import read_npz_headers

__all__ = [
    "LABEL_SUFFIX", "CONFIDENCE_SUFFIX", "CONFIDENCE_KEY", "P_EMPTY_KEY", "UNCERTAINTY_KEY", "PREDICTABLE_RAW_IDS",
    "LabelPredictionFile", "LabelPrediction", "label_prediction_path", "confidence_path", "raw_to_classes",
    "plan_label_predictions", "read_label_prediction", "prediction_probabilities", "confusion_of",
    "semantickitti_scores", "without_confidence", "evaluate_label_files", "LabelEvaluation", "RAW_OF_CLASS",
    "write_label_prediction",
]

LABEL_SUFFIX = ".label"
CONFIDENCE_SUFFIX = ".conf.npz"
CONFIDENCE_KEY = "confidence"
P_EMPTY_KEY = "p_empty"
UNCERTAINTY_KEY = "uncertainty"
ALLOWED_DTYPES = (np.dtype(np.float16), np.dtype(np.float32))
CONFIDENCE_TOLERANCE = 5e-4
"""Slack of the consistency checks of a confidence file: float16 storage rounds each of confidence and
p_empty by up to 2^-12 (2.4e-4), so their sum can exceed 1 by 4.9e-4. Below the accumulator's
probability-sum tolerance (1e-3), so every accepted file is accepted there too."""

PREDICTABLE_RAW_IDS: tuple[int, ...] = tuple(
    sorted(raw for raw, train in LEARNING_MAP.items() if train != EMPTY or raw == UNLABELED_RAW)
)
"""Raw ids a prediction may hold: 0 (empty) and every id ``learning_map`` sends to one of the 19 classes."""
_CLASS_OF_RAW = np.full(1 << 16, IGNORE, dtype=np.uint8)
for _raw in PREDICTABLE_RAW_IDS:
    _CLASS_OF_RAW[_raw] = LEARNING_MAP[_raw]
RAW_OF_CLASS = np.array([RAW_ID[name] for name in CLASS_NAMES], dtype=np.uint16)
"""Training id -> raw id written in a .label: semantic-kitti.yaml's ``learning_map_inv``."""
_IGNORED_RAW = tuple(sorted(raw for raw, train in LEARNING_MAP.items() if train == EMPTY and raw != UNLABELED_RAW))
_LEARNING_ONLY = tuple(sorted(set(range(NUM_CLASSES)) - set(PREDICTABLE_RAW_IDS)))
_LABEL_FILE = re.compile(r"^(\d{6})\.label$")
_CONF_FILE = re.compile(r"^(\d{6})\.conf\.npz$")
_MAX_LISTED = 10
NO_CONFIDENCE_REASON = (
    "needs a confidence file FFFFFF.conf.npz (confidence, p_empty) beside each .label: "
    "PRR and ECE need probabilities, the .label holds only the argmax"
)


@dataclass(frozen=True, slots=True, kw_only=True)
class LabelPredictionFile:
    """One checked ``.label`` prediction: which frame it scores, and its confidence file (or None)."""

    sequence: str
    frame: int
    path: Path
    confidence_path: Path | None
    has_uncertainty: bool


@dataclass(frozen=True, slots=True, kw_only=True)
class LabelPrediction:
    """One frame's prediction read back.

    Attributes:
        classes: (X, Y, Z) uint8 training ids 0..19 (``learning_map`` of the raw ids).
        confidence: (X, Y, Z) float32 probability of ``classes``, or None without a confidence file.
        p_empty: (X, Y, Z) float32 probability of empty, or None.
        uncertainty: (X, Y, Z) float32 sigma > 0, or None.
    """

    classes: np.ndarray
    confidence: np.ndarray | None = None
    p_empty: np.ndarray | None = None
    uncertainty: np.ndarray | None = None


def label_prediction_path(pred_dir: str | os.PathLike[str], sequence: str, frame: int) -> Path:
    """``PRED_DIR/sequences/SS/predictions/FFFFFF.label``."""
    return Path(pred_dir) / "sequences" / sequence / "predictions" / f"{frame:06d}{LABEL_SUFFIX}"


def confidence_path(pred_dir: str | os.PathLike[str], sequence: str, frame: int) -> Path:
    """``PRED_DIR/sequences/SS/predictions/FFFFFF.conf.npz``."""
    return Path(pred_dir) / "sequences" / sequence / "predictions" / f"{frame:06d}{CONFIDENCE_SUFFIX}"


def _shape_text(shape: tuple[int, ...]) -> str:
    return "x".join(map(str, shape))


def _listing(kind: str, items: list[str]) -> str:
    shown = ", ".join(items[:_MAX_LISTED])
    more = f" and {len(items) - _MAX_LISTED} more" if len(items) > _MAX_LISTED else ""
    return f"{len(items)} {kind}: {shown}{more}"


def _size_problem(path: Path, size: int, grid_shape: tuple[int, int, int]) -> str | None:
    """Why a .label of ``size`` bytes is not the grid's (None when it is), with a hint at what it holds."""
    n = int(np.prod(grid_shape))
    if size == 2 * n:
        return None
    hints = []
    for factor in (2, 4, 8):
        coarse = tuple(d // factor for d in grid_shape)
        fine = tuple(d * factor for d in grid_shape)
        if all(d % factor == 0 for d in grid_shape) and size == 2 * int(np.prod(coarse)):
            hints.append(f"that is the 1:{factor} grid {_shape_text(coarse)}: predictions must be at the label grid")
        elif size == 2 * int(np.prod(fine)):
            hints.append(f"that is the {_shape_text(fine)} grid, {factor}x finer: predictions must be at the label grid")
    per_voxel = {1: "1 byte per voxel (uint8?)", 4: "4 bytes per voxel (int32/float32?)", 8: "8 bytes per voxel (int64?)"}
    for width, text in per_voxel.items():
        if size == width * n:
            hints.append(f"{text}; the official format is uint16")
    hint = f" ({'; '.join(hints)})" if hints else ""
    return f"{path}: {size} bytes, expected {2 * n} (uint16 per voxel of the {_shape_text(grid_shape)} grid){hint}"


def _check_confidence_headers(path: Path, grid_shape: tuple[int, int, int]) -> tuple[bool, list[str]]:
    """(has_uncertainty, problems) of a confidence file, from its array headers only."""
    try:
        headers = read_npz_headers(path)
    except DataFormatError as exc:
        return False, [str(exc)]
    problems = []
    shapes = (tuple(grid_shape), (int(np.prod(grid_shape)),))
    for key in (CONFIDENCE_KEY, P_EMPTY_KEY):
        if key not in headers:
            problems.append(f"{path}: no '{key}' array (arrays: {sorted(headers)}); expected '{CONFIDENCE_KEY}' "
                            f"and '{P_EMPTY_KEY}'")
    has_uncertainty = UNCERTAINTY_KEY in headers
    for key in (CONFIDENCE_KEY, P_EMPTY_KEY, UNCERTAINTY_KEY):
        if key not in headers:
            continue
        shape, dtype = headers[key]
        if shape not in shapes:
            problems.append(f"{path}: '{key}' has shape {shape}; expected {shapes[0]} or {shapes[1]}, "
                            f"the shape of its .label ({_shape_text(grid_shape)} voxels)")
        if dtype not in ALLOWED_DTYPES:
            problems.append(f"{path}: '{key}' has dtype {dtype}; expected float16 or float32")
    return has_uncertainty, problems


def _numbered(folder: Path, pattern: re.Pattern[str]) -> set[int]:
    if not folder.is_dir():
        return set()
    return {int(m.group(1)) for m in map(pattern.match, os.listdir(folder)) if m}


def plan_label_predictions(
    pred_dir: str | os.PathLike[str],
    frames: Mapping[str, Iterable[int]],
    *,
    grid_shape: tuple[int, int, int],
) -> list[LabelPredictionFile]:
    """Check that ``pred_dir`` holds one ``.label`` of the right size per labelled frame, and confidence
    files beside all of them or none (shapes and dtypes from their headers).

    Args:
        frames: sequence -> labelled frame numbers (those with ``voxels/FFFFFF.label``) of the split.
        grid_shape: (X, Y, Z) of the label grid.
    Returns:
        the files, sorted by sequence then frame.
    Raises:
        DataFormatError: one message listing every missing or extra file (a .label or a confidence file
            without its scan in the ground truth), wrong size, bad confidence file, or a confidence file
            missing beside some .labels only.
    """
    pred_dir = Path(pred_dir)
    if not (pred_dir / "sequences").is_dir():
        raise DataFormatError(f"{pred_dir}: no 'sequences' folder; expected {pred_dir}/sequences/SS/predictions/FFFFFF.label")
    missing: list[str] = []
    extra: list[str] = []
    problems: list[str] = []
    planned: list[LabelPredictionFile] = []
    for sequence in sorted(frames):
        wanted = sorted({int(f) for f in frames[sequence]})
        folder = pred_dir / "sequences" / sequence / "predictions"
        labels, confs = _numbered(folder, _LABEL_FILE), _numbered(folder, _CONF_FILE)
        extra += [str(label_prediction_path(pred_dir, sequence, f)) for f in sorted(labels - set(wanted))]
        extra += [str(confidence_path(pred_dir, sequence, f)) for f in sorted(confs - set(wanted))]
        for frame in wanted:
            path = label_prediction_path(pred_dir, sequence, frame)
            if frame not in labels:
                missing.append(str(path))
                continue
            bad = _size_problem(path, path.stat().st_size, grid_shape)
            if bad:
                problems.append(bad)
            conf = confidence_path(pred_dir, sequence, frame) if frame in confs else None
            has_uncertainty = False
            if conf is not None:
                has_uncertainty, bad_conf = _check_confidence_headers(conf, grid_shape)
                problems += bad_conf
            planned.append(LabelPredictionFile(sequence=sequence, frame=frame, path=path, confidence_path=conf,
                                               has_uncertainty=has_uncertainty))
    with_conf = [p for p in planned if p.confidence_path is not None]
    if with_conf and len(with_conf) != len(planned):
        without = [str(confidence_path(pred_dir, p.sequence, p.frame)) for p in planned if p.confidence_path is None]
        problems.append(f"confidence files beside {len(with_conf)} of {len(planned)} .label files; give them for all "
                        f"or none ({_listing('missing', without)})")
    with_sigma = [p for p in with_conf if p.has_uncertainty]
    if with_sigma and len(with_sigma) != len(with_conf):
        problems.append(f"'{UNCERTAINTY_KEY}' is in {len(with_sigma)} of {len(with_conf)} confidence files; "
                        "give it in all or none")
    parts = []
    if missing:
        parts.append(_listing("missing prediction files", missing))
    if extra:
        parts.append(_listing("extra prediction files (frames without labels in the ground truth)", extra))
    if problems:
        parts.append(_listing("bad files", problems))
    if parts:
        raise DataFormatError(f"{pred_dir}: " + "; ".join(parts))
    if not planned:
        raise DataFormatError(f"{pred_dir}: the split has no labelled frames to evaluate")
    return planned


# ----------------------------------------------------------------------------- reading one frame


def raw_to_classes(raw: np.ndarray, *, source: str = "predictions") -> np.ndarray:
    """Raw SemanticKITTI ids -> training ids 0..19 (uint8, same shape) by ``learning_map``.

    Raises:
        DataFormatError: an id that is not a class's raw id (``PREDICTABLE_RAW_IDS``), naming ``source``,
            the ids, and whether they look like learning-space ids (0..19) or ignored classes.
    """
    raw = np.asarray(raw, dtype=np.uint16)
    classes = _CLASS_OF_RAW[raw]
    bad = classes == IGNORE
    if not bad.any():
        return classes
    ids, counts = np.unique(raw[bad], return_counts=True)
    shown = ", ".join(f"{i} ({c} voxels)" for i, c in zip(ids[:5].tolist(), counts[:5].tolist()))
    if int(raw.max()) < NUM_CLASSES and set(ids.tolist()) <= set(_LEARNING_ONLY):
        why = ("these are learning-space ids 0..19, not raw ids: write learning_map_inv[id] (car 10, road 40, ...) as "
               "VoxFormer's save_pred does; the official script crashes on them (IndexError) or ignores them")
    elif set(ids.tolist()) <= set(_IGNORED_RAW):
        why = (f"raw ids {list(_IGNORED_RAW)} are ignored classes, never a prediction; the official script crashes on "
               "them (IndexError) where they are evaluated")
    else:
        why = "expected raw ids that learning_map sends to a class: " + ", ".join(map(str, PREDICTABLE_RAW_IDS))
    raise DataFormatError(f"{source}: {int(bad.sum())} voxels hold ids that are not predictable raw ids: {shown}; {why}")


def _load_confidence_array(archive: Any, key: str, path: Path, grid_shape: tuple[int, int, int]) -> np.ndarray:
    values = np.asarray(archive[key]).astype(np.float32, copy=False).reshape(grid_shape)
    finite = np.isfinite(values)
    if not finite.all():
        where = np.unravel_index(int(np.flatnonzero(~finite)[0]), grid_shape)
        raise DataFormatError(f"{path}: '{key}' holds {int((~finite).sum())} NaN/inf values (first at voxel "
                              f"{tuple(int(i) for i in where)}); expected probabilities in [0, 1]")
    if key == UNCERTAINTY_KEY:
        bad = values <= 0
        expected = "sigma > 0"
    else:
        bad = (values < 0) | (values > 1)
        expected = "probabilities in [0, 1]"
    if bad.any():
        where = np.unravel_index(int(np.flatnonzero(bad)[0]), grid_shape)
        raise DataFormatError(f"{path}: '{key}' holds {int(bad.sum())} values outside the range (first "
                              f"{float(values[where]):.6g} at voxel {tuple(int(i) for i in where)}); expected {expected}")
    return values


def _check_consistency(path: Path, classes: np.ndarray, confidence: np.ndarray, p_empty: np.ndarray) -> None:
    """The .label's class must be the top-1 of a distribution with these two probabilities."""
    empty = classes == EMPTY
    checks = (
        (empty & (confidence != p_empty),
         "voxels labelled empty whose confidence differs from p_empty (for them both are the probability of empty)"),
        (~empty & (p_empty > confidence),
         "voxels labelled occupied whose p_empty exceeds their confidence (then the top-1 class is empty)"),
        (~empty & (confidence + p_empty > 1 + CONFIDENCE_TOLERANCE),
         "voxels labelled occupied whose confidence + p_empty exceeds 1"),
        (~empty & ((NUM_CLASSES - 1) * confidence + p_empty < 1 - CONFIDENCE_TOLERANCE),
         f"voxels labelled occupied whose confidence is too low for a top-1 class ({NUM_CLASSES - 1} confidence + "
         "p_empty < 1: the other classes would hold more)"),
        (empty & (NUM_CLASSES * confidence < 1 - CONFIDENCE_TOLERANCE),
         f"voxels labelled empty whose confidence is below 1/{NUM_CLASSES} (the other classes would hold more)"),
    )
    for bad, what in checks:
        if bad.any():
            where = tuple(int(i) for i in np.unravel_index(int(np.flatnonzero(bad)[0]), classes.shape))
            raise DataFormatError(
                f"{path}: {int(bad.sum())} {what}; first at voxel {where}: class {CLASS_NAMES[classes[where]]}, "
                f"confidence {float(confidence[where]):.6g}, p_empty {float(p_empty[where]):.6g}"
            )


def read_label_prediction(item: LabelPredictionFile, grid_shape: tuple[int, int, int]) -> LabelPrediction:
    """Read and check one planned prediction: ids, and the confidence file's values against them.

    Raises:
        DataFormatError: a wrong size, an id that is not a predictable raw id, NaN or out-of-range
            confidences, or confidences inconsistent with the .label (one line naming the file).
    """
    n = int(np.prod(grid_shape))
    data = item.path.read_bytes()
    problem = _size_problem(item.path, len(data), grid_shape)
    if problem:
        raise DataFormatError(problem)
    raw = np.frombuffer(data, dtype="<u2").reshape(grid_shape)
    classes = raw_to_classes(raw, source=str(item.path))
    if item.confidence_path is None:
        return LabelPrediction(classes=classes)
    path = item.confidence_path
    try:
        with np.load(path, allow_pickle=False) as archive:
            confidence = _load_confidence_array(archive, CONFIDENCE_KEY, path, grid_shape)
            p_empty = _load_confidence_array(archive, P_EMPTY_KEY, path, grid_shape)
            sigma = _load_confidence_array(archive, UNCERTAINTY_KEY, path, grid_shape) if item.has_uncertainty else None
    except (OSError, ValueError) as exc:
        if isinstance(exc, DataFormatError):
            raise
        raise DataFormatError(f"{path}: cannot read ({exc.__class__.__name__}: {exc})".splitlines()[0]) from None
    if confidence.size != n:  # headers were checked; a file changed since
        raise DataFormatError(f"{path}: '{CONFIDENCE_KEY}' holds {confidence.size} values, expected {n}")
    _check_consistency(path, classes, confidence, p_empty)
    return LabelPrediction(classes=classes, confidence=confidence, p_empty=p_empty, uncertainty=sigma)


def prediction_probabilities(prediction: LabelPrediction, num_classes: int = NUM_CLASSES) -> np.ndarray:
    """The (C, X, Y, Z) distribution the accumulator reads for one frame.

    Without confidences: one-hot float16 (only the argmax, so only IoU and mIoU mean anything). With them,
    float32: ``confidence`` at the .label's class, ``p_empty`` at class 0, the rest spread evenly over the
    other classes and kept strictly below ``confidence``, so the accumulator's top-1 is the .label's class
    with probability ``confidence`` and its occupancy confidence is ``1 - p_empty``. A tie p_empty ==
    confidence on an occupied voxel (float16 rounding) takes p_empty one float32 step lower, so that the
    first-maximum rule keeps the .label's class.
    """
    classes = prediction.classes
    shape = (num_classes, *classes.shape)
    flat = classes.reshape(-1).astype(np.intp)
    index = np.arange(flat.size)
    if prediction.confidence is None:
        probs = np.zeros((num_classes, flat.size), dtype=np.float16)
        probs[flat, index] = 1.0
        return probs.reshape(shape)
    confidence = prediction.confidence.reshape(-1).astype(np.float32, copy=False)
    p_empty = prediction.p_empty.reshape(-1).astype(np.float32, copy=True)
    occupied = flat != EMPTY
    below = np.nextafter(confidence, np.float32(0.0))
    tie = occupied & (p_empty >= confidence)
    p_empty[tie] = below[tie]
    rest = np.where(occupied, np.float32(1.0) - confidence - p_empty, np.float32(1.0) - confidence)
    fill = np.maximum(rest, np.float32(0.0)) / np.where(occupied, np.float32(num_classes - 2), np.float32(num_classes - 1))
    fill = np.minimum(fill, below).astype(np.float32)
    probs = np.broadcast_to(fill, (num_classes, flat.size)).copy()
    probs[EMPTY] = np.where(occupied, p_empty, confidence)
    probs[flat, index] = confidence
    return probs.reshape(shape)


def write_label_prediction(
    pred_dir: str | os.PathLike[str],
    sequence: str,
    frame: int,
    probs: np.ndarray | torch.Tensor,
    *,
    dtype: type = np.float16,
    uncertainty: np.ndarray | torch.Tensor | None = None,
) -> tuple[Path, Path]:
    """Write one frame's ``FFFFFF.label`` (argmax as raw ids) and ``FFFFFF.conf.npz`` (its probability and
    p_empty) from (C, X, Y, Z) probabilities, each atomically; returns both paths.

    Args:
        probs: (20, X, Y, Z) class probabilities in our voxel order (x, y, z), e.g. a softmax.
        dtype: of the confidence arrays, float16 (half the disk) or float32 (exact).
        uncertainty: optional (X, Y, Z) sigma > 0 stored as ``uncertainty``, float32 (PRR ranked by it).
    """
    p = probs.detach().float().cpu().numpy() if isinstance(probs, torch.Tensor) else np.asarray(probs, np.float32)
    if p.ndim != 4 or p.shape[0] != NUM_CLASSES:
        raise ConfigError(f"probs must be ({NUM_CLASSES}, X, Y, Z); got {p.shape}")
    if np.dtype(dtype) not in ALLOWED_DTYPES:
        raise ConfigError(f"dtype must be float16 or float32; got {np.dtype(dtype)}")
    classes = p.argmax(0)
    arrays = {CONFIDENCE_KEY: p.max(0).astype(dtype), P_EMPTY_KEY: p[EMPTY].astype(dtype)}
    if uncertainty is not None:
        sigma = uncertainty.detach().float().cpu().numpy() if isinstance(uncertainty, torch.Tensor) else uncertainty
        arrays[UNCERTAINTY_KEY] = np.asarray(sigma, np.float32).reshape(classes.shape)  # float32: a float16 sigma can round to 0
    label, conf = label_prediction_path(pred_dir, sequence, frame), confidence_path(pred_dir, sequence, frame)
    with atomic_file(label) as tmp:
        RAW_OF_CLASS[classes].astype("<u2").tofile(tmp)
    with atomic_file(conf) as tmp, open(tmp, "wb") as handle:
        np.savez_compressed(handle, **arrays)
    return label, conf


# ----------------------------------------------------------------------------- the official scores


def confusion_of(classes: np.ndarray, labels: np.ndarray, num_classes: int = NUM_CLASSES) -> np.ndarray:
    """(C, C) int64 voxel counts [ground truth, prediction] over the voxels whose label is not 255.

    Args:
        classes: (X, Y, Z) predicted training ids 0..C-1.
        labels: (X, Y, Z) ground-truth training ids, 255 = left out (ignored class or ``.invalid``).
    """
    valid = labels != IGNORE
    key = labels[valid].astype(np.int64) * num_classes + classes[valid].astype(np.int64)
    return np.bincount(key, minlength=num_classes * num_classes).reshape(num_classes, num_classes)


def semantickitti_scores(confusion: np.ndarray) -> dict[str, float]:
    """The numbers of the official ``scores.txt`` from a (20, 20) confusion matrix, computed as
    ``evaluate_completion.py`` computes them (float64; class IoU = tp / (tp + fp + fn + 1e-15)).

    Returns:
        ``iou_completion``, ``iou_mean`` and ``iou_<class name>`` for the 19 classes, as fractions.
    """
    conf = np.asarray(confusion, dtype=np.int64)
    tp = np.diag(conf)
    fp = conf.sum(axis=0) - tp  # [gt, pred]: predicted as c but not c
    fn = conf.sum(axis=1) - tp
    jaccard = tp / (tp + fp + fn + 1e-15)
    scores = {
        "iou_completion": float(np.sum(conf[1:, 1:]) / (np.sum(conf) - conf[0, 0])),
        "iou_mean": float(jaccard[1:].mean()),
    }
    for c in range(1, conf.shape[0]):
        scores[f"iou_{CLASS_NAMES[c]}"] = float(jaccard[c])
    return scores


def without_confidence(result: dict[str, Any], reason: str = NO_CONFIDENCE_REASON) -> dict[str, Any]:
    """``compute()``'s result with every ECE and PRR number set to NaN (reason in ``undefined``) and the
    reliability and rejection curves emptied: what an argmax-only prediction supports."""
    out = dict(result)
    undefined = dict(out.get("undefined", {}))
    for key in list(out):
        if key.startswith(("ece_", "prr_")) and isinstance(out[key], float):
            out[key] = float("nan")
            undefined[key] = reason
    if isinstance(out.get("relis_comparable"), dict):
        relis = dict(out["relis_comparable"])
        for key in list(relis):
            if key.startswith("prr_"):
                relis[key] = float("nan")
                undefined[f"relis_comparable.{key}"] = reason
        out["relis_comparable"] = relis
    out["reliability"] = {}
    out["rejection"] = {}
    out["undefined"] = undefined
    return out


# ----------------------------------------------------------------------------- a split


@dataclass(slots=True)
class LabelEvaluation:
    """What ``evaluate_label_files`` accumulated: the metrics and the official-rule confusion matrix."""

    metrics: OccupancyMetrics
    confusion: np.ndarray
    with_confidence: bool

    def result(self) -> dict[str, Any]:
        """``metrics.compute()``, without ECE and PRR when there were no confidence files."""
        result = self.metrics.compute()
        return result if self.with_confidence else without_confidence(result)


def evaluate_label_files(
    files: Iterable[LabelPredictionFile],
    read_labels: Callable[[str, int], np.ndarray],
    metrics: OccupancyMetrics,
    *,
    grid_shape: tuple[int, int, int],
    device: torch.device | str = "cpu",
    progress: Callable[[LabelPredictionFile], None] | None = None,
) -> LabelEvaluation:
    """Stream every planned file into ``metrics`` (20 classes; one scan per update) and the official confusion matrix.

    Args:
        read_labels: (sequence, frame) -> (X, Y, Z) uint8 ground-truth training ids, 255 = ignored or invalid.
    Raises:
        DataFormatError / MetricInputError: a file's content is invalid (the message names the file);
            nothing is returned then.
    """
    files = list(files)
    confusion = np.zeros((NUM_CLASSES, NUM_CLASSES), dtype=np.int64)
    for item in files:
        labels = np.ascontiguousarray(read_labels(item.sequence, item.frame))
        prediction = read_label_prediction(item, grid_shape)
        confusion += confusion_of(prediction.classes, labels)
        probs = torch.from_numpy(prediction_probabilities(prediction)).unsqueeze(0).to(device)
        sigma = None if prediction.uncertainty is None else torch.from_numpy(prediction.uncertainty).unsqueeze(0).to(device)
        try:
            metrics.update(probs, torch.from_numpy(labels).unsqueeze(0).to(device), sigma)
        except MetricInputError as exc:
            raise MetricInputError(f"{item.path}: {exc}") from None
        if progress is not None:
            progress(item)
    with_confidence = bool(files) and files[0].confidence_path is not None
    return LabelEvaluation(metrics=metrics, confusion=confusion, with_confidence=with_confidence)
