"""Fit offline calibrators on one frozen pass of a network over the calib split, and write them.

``calibrate_to_files`` is what ``reliocc calibrate`` runs: the network runs once over the calib
split (never val); every method asked for is fitted on those outputs with its own named random
stream and written atomically with its provenance (no wall times, so the same inputs give the same
bytes); its fitting curve goes to a ``reports/train``-style CSV (``epoch`` = passes over the calib
voxels, fractional).

With ``resampled`` ({resample k: {method: file}}), every method is also fitted on each bootstrap
resample of the calib *streets* (``bootstrap_rows``: the streets drawn with replacement from the
named stream ``("calibrate", "resample", k)``, shared by every method, so the methods' fits of one
resample see the same voxels), from the same frozen pass: the rows of the drawn streets are taken
again, no network runs. Each resample fit draws its own stream ``("calibrate", <fit_stream>,
"resample", k)``. Their spread is the fit's variance over the calibration data.
"""

from __future__ import annotations

import time
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import torch
from torch.utils.data import DataLoader

from reliocc.calibration.config import FitSettings, OfflineConfigs
from reliocc.calibration.files import save_calibrator
from reliocc.calibration.fitting import fit_calibrator
from reliocc.calibration.registry import CONFIG_SECTIONS, build_calibrator
from reliocc.calibration.scores import calibration_scores
from reliocc.classes import IGNORE
from reliocc.data.dataset import OccupancyDataset, collate_samples
from reliocc.engine.infer import collect_voxel_outputs
from reliocc.engine.logs import write_training_log
from reliocc.engine.train import EpochRecord
from reliocc.errors import CheckpointError, ConfigError
from reliocc.models.checkpoint import file_sha256, load_checkpoint
from reliocc.methods.base import Method
from reliocc.models.config import Architecture
from reliocc.models.outputs import VoxelOutputs
from reliocc.seeds import numpy_rng, torch_generator

CALIB_SPLIT = "calib"
"""The only split calibrators are fitted on: held out of training, never the val split."""


@dataclass(kw_only=True)
class MethodResult:
    """One fitted method: its file's meta (before/after diagnostics, fit report) and fit seconds."""

    meta: dict[str, Any]
    fit_wall_time_s: float


@dataclass(kw_only=True)
class CalibrationResult:
    """The frozen pass (voxel count, diagnostics before calibration, seconds), every method's result and,
    per bootstrap resample k, the streets drawn and every method's result on them."""

    num_voxels: int
    num_scans: int
    before: dict[str, float]
    frozen_pass_s: float
    methods: dict[str, MethodResult] = field(default_factory=dict)
    resamples: dict[int, dict[str, MethodResult]] = field(default_factory=dict)
    resample_streets: dict[int, list[str]] = field(default_factory=dict)


def street_of(sequence: str, frame: int, street_frames: int) -> str:
    """The street a scan belongs to: its sequence, or with ``street_frames`` > 0 the block
    ``<sequence>/<frame // street_frames>`` of a long sequence (the rule of the evaluation's per-scan states)."""
    return f"{sequence}/{int(frame) // street_frames}" if street_frames > 0 else str(sequence)


def street_rows(items: Sequence[tuple[str, int]], counts: Sequence[int], street_frames: int) -> dict[str, torch.Tensor]:
    """Street -> the (long) row indices of its voxels in a pass that stacked ``counts[i]`` rows per scan ``items[i]``
    in order (``collect_voxel_outputs``); streets sorted by name."""
    if len(items) != len(counts):
        raise ConfigError(f"street_rows: {len(items)} scans but {len(counts)} row counts")
    ranges: dict[str, list[torch.Tensor]] = {}
    start = 0
    for (sequence, frame), count in zip(items, counts):
        ranges.setdefault(street_of(sequence, frame, street_frames), []).append(torch.arange(start, start + int(count)))
        start += int(count)
    return {street: torch.cat(parts) for street, parts in sorted(ranges.items())}


def bootstrap_rows(streets: Mapping[str, torch.Tensor], seed: int, resample: int) -> tuple[torch.Tensor, list[str]]:
    """One bootstrap resample of the streets: as many streets as there are, drawn with replacement from the
    stream ``numpy_rng(seed, "calibrate", "resample", resample)``; returns the rows of the drawn streets
    (a street drawn twice counts twice) and their names, in draw order."""
    names = sorted(streets)
    if not names:
        raise ConfigError("bootstrap_rows: no streets to resample")
    drawn = numpy_rng(seed, "calibrate", "resample", resample).integers(0, len(names), size=len(names))
    chosen = [names[int(i)] for i in drawn]
    return torch.cat([streets[name] for name in chosen]), chosen


def scan_voxel_counts(dataset: OccupancyDataset) -> list[int]:
    """Valid (labelled) model-grid voxels of every scan of ``dataset``, in its order: the rows each scan adds to
    ``collect_voxel_outputs``."""
    return [int((dataset.labels(sequence, frame) != IGNORE).sum()) for sequence, frame in dataset.items]


def _scans_per_street(items: Sequence[tuple[str, int]], street_frames: int) -> dict[str, int]:
    counts: dict[str, int] = {}
    for sequence, frame in items:
        street = street_of(sequence, frame, street_frames)
        counts[street] = counts.get(street, 0) + 1
    return counts


def _take(outputs: VoxelOutputs, rows: torch.Tensor) -> VoxelOutputs:
    rows = rows.to(outputs.labels.device)
    return VoxelOutputs(**{k: getattr(outputs, k).index_select(0, rows) for k in ("logits", "features", "labels", "depth")})


def _on(outputs: VoxelOutputs, device: str) -> VoxelOutputs:
    if device == "cpu":
        return outputs
    return VoxelOutputs(**{k: getattr(outputs, k).to(device) for k in ("logits", "features", "labels", "depth")})


def calibrate_to_files(
    checkpoint: Path,
    dataset: OccupancyDataset,
    *,
    base_name: str,
    architecture: Architecture,
    method: Method,
    fingerprint: str,
    methods: Mapping[str, Path],
    configs: OfflineConfigs,
    fit: FitSettings,
    ece_bins: int,
    scans_per_batch: int,
    workers: int,
    fit_threads: int,
    device: str,
    logs: Mapping[str, Path] | None = None,
    resampled: Mapping[int, Mapping[str, Path]] | None = None,
    street_frames: int = 0,
) -> CalibrationResult:
    """Fit every method of ``methods`` ({name: output file}) on ``base_name``'s calib outputs, and of
    ``resampled`` ({resample k: {name: output file}}) on bootstrap resample k of the calib streets
    (``street_frames`` > 0: blocks of that many frames of a sequence are the streets, else sequences).

    Raises:
        CheckpointError: the checkpoint does not fit these settings or this data, or has no head.
    """
    net, _ = load_checkpoint(checkpoint, name=base_name, architecture=architecture, method=method,
                             grid=dataset.model_grid, data_manifest_sha256=fingerprint)
    head = getattr(net, "head", None)
    if not isinstance(head, torch.nn.Module):
        raise CheckpointError(f"{checkpoint}: model {base_name!r} has no completion head to calibrate")
    base_sha = file_sha256(checkpoint)
    loader = DataLoader(dataset, batch_size=scans_per_batch, shuffle=False, collate_fn=collate_samples,
                        num_workers=workers)
    start = time.perf_counter()
    outputs = _on(collect_voxel_outputs(net, loader, device), device)
    result = CalibrationResult(num_voxels=len(outputs), num_scans=len(dataset), before={},
                               frozen_pass_s=time.perf_counter() - start)
    head = head.to(device)
    torch.set_num_threads(fit_threads)  # ~1e3-voxel batches run fastest on one thread
    result.before = calibration_scores(outputs, None, bins=ece_bins)
    common = {"base_model": base_name, "base_checkpoint_sha256": base_sha, "data_manifest_sha256": fingerprint,
              "split": CALIB_SPLIT}
    for name, path in methods.items():
        result.methods[name] = _fit_one(name, path, outputs, head=head, configs=configs, fit=fit, ece_bins=ece_bins,
                                        device=device, stream=(), before=result.before, log=(logs or {}).get(name),
                                        provenance={**common, "num_scans": len(dataset)})
    if resampled:
        counts = scan_voxel_counts(dataset)
        if sum(counts) != len(outputs):
            raise ConfigError(f"calibration: the frozen pass gave {len(outputs)} voxels, the labels count {sum(counts)}")
        streets = street_rows(dataset.items, counts, street_frames)
        drawn_scans = _scans_per_street(dataset.items, street_frames)
    for k, paths in sorted((resampled or {}).items()):
        rows, drawn = bootstrap_rows(streets, fit.seed, k)
        subset = _take(outputs, rows)
        before = calibration_scores(subset, None, bins=ece_bins)
        resample = {"index": k, "streets": drawn, "street_frames": street_frames,
                    "stream": ["calibrate", "resample", k]}
        result.resample_streets[k] = drawn
        result.resamples[k] = {
            name: _fit_one(name, path, subset, head=head, configs=configs, fit=fit, ece_bins=ece_bins, device=device,
                           stream=("resample", k), before=before, log=None,
                           provenance={**common, "num_scans": sum(drawn_scans[s] for s in drawn)}, extra={"resample": resample})
            for name, path in paths.items()
        }
        del subset
    return result


FIT_KEYS = ("seed", "steps", "lr", "weight_decay", "batch_size", "log_every")


def _fit_one(name: str, path: Path, outputs: VoxelOutputs, *, head: torch.nn.Module, configs: OfflineConfigs,
             fit: FitSettings, ece_bins: int, device: str, stream: tuple, before: dict[str, float], log: Path | None,
             provenance: dict[str, Any], extra: dict[str, Any] | None = None) -> MethodResult:
    """Fit method ``name`` on ``outputs`` with the stream ``("calibrate", <its fit_stream>, *stream)``, write it to
    ``path`` with its meta (``provenance``: base model, data, split, scans; its config, fit settings and report,
    before/after diagnostics; ``extra`` last) and its fitting curve to ``log``."""
    config = getattr(configs, CONFIG_SECTIONS[name])
    calibrator = build_calibrator(name, config, int(outputs.logits.shape[1]), int(outputs.features.shape[1]))
    report = fit_calibrator(
        calibrator, outputs, head=head, epochs=fit.steps, max_steps=fit.steps, lr=fit.lr,
        batch_size=fit.batch_size, weight_decay=fit.weight_decay, log_every=fit.log_every,
        generator=torch_generator(fit.seed, "calibrate", calibrator.fit_stream or name, *stream, device=device),
    )
    after = calibration_scores(outputs, calibrator, bins=ece_bins)
    fitted = report.to_dict()
    wall = fitted.pop("wall_time_s")
    curve = fitted.pop("curve")
    meta = {  # this key order is the file's bytes
        "method": name, "config": calibrator.config_dict(), "preserves_argmax": calibrator.preserves_argmax,
        **provenance, "num_voxels": len(outputs), "fit_settings": {k: getattr(fit, k) for k in FIT_KEYS},
        "fit": fitted, "before": before, "after": after, "torch_version": str(torch.__version__), **(extra or {}),
    }
    save_calibrator(path, calibrator, meta)
    if log is not None:
        terms = [k for k in curve[0] if k not in ("step", "epoch", "total")] if curve else []
        records = [EpochRecord(epoch=row["epoch"], loss=row["total"], terms={k: row[k] for k in terms}, lr=fit.lr)
                   for row in curve]
        write_training_log(log, records, terms)
    return MethodResult(meta=meta, fit_wall_time_s=wall)
