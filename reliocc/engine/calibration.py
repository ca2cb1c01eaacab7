"""Fit offline calibrators on one frozen pass of a network over the calib split, and write them.

``calibrate_to_files`` is what ``reliocc calibrate`` runs: the network runs once over the calib
split (never val); every method asked for is fitted on those outputs with its own named random
stream and written atomically with its provenance (no wall times, so the same inputs give the same
bytes); its fitting curve goes to a ``reports/train``-style CSV (``epoch`` = passes over the calib
voxels, fractional).
"""

from __future__ import annotations

import time
from collections.abc import Mapping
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
from reliocc.data.dataset import OccupancyDataset, collate_samples
from reliocc.engine.infer import collect_voxel_outputs
from reliocc.engine.logs import write_training_log
from reliocc.engine.train import EpochRecord
from reliocc.errors import CheckpointError
from reliocc.models.checkpoint import file_sha256, load_checkpoint
from reliocc.methods.base import Method
from reliocc.models.config import Architecture
from reliocc.models.outputs import VoxelOutputs
from reliocc.seeds import torch_generator

CALIB_SPLIT = "calib"
"""The only split calibrators are fitted on: held out of training, never the val split."""


@dataclass(kw_only=True)
class MethodResult:
    """One fitted method: its file's meta (before/after diagnostics, fit report) and fit seconds."""

    meta: dict[str, Any]
    fit_wall_time_s: float


@dataclass(kw_only=True)
class CalibrationResult:
    """The frozen pass (voxel count, diagnostics before calibration, seconds) and every method's result."""

    num_voxels: int
    num_scans: int
    before: dict[str, float]
    frozen_pass_s: float
    methods: dict[str, MethodResult] = field(default_factory=dict)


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
) -> CalibrationResult:
    """Fit every method of ``methods`` ({name: output file}) on ``base_name``'s calib outputs.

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
    for name, path in methods.items():
        config = getattr(configs, CONFIG_SECTIONS[name])
        calibrator = build_calibrator(name, config, int(outputs.logits.shape[1]), int(outputs.features.shape[1]))
        report = fit_calibrator(
            calibrator, outputs, head=head, epochs=fit.steps, max_steps=fit.steps, lr=fit.lr,
            batch_size=fit.batch_size, weight_decay=fit.weight_decay, log_every=fit.log_every,
            generator=torch_generator(fit.seed, "calibrate", calibrator.fit_stream or name, device=device),
        )
        after = calibration_scores(outputs, calibrator, bins=ece_bins)
        fitted = report.to_dict()
        wall = fitted.pop("wall_time_s")
        curve = fitted.pop("curve")
        meta = {
            "method": name, "config": calibrator.config_dict(), "preserves_argmax": calibrator.preserves_argmax,
            "base_model": base_name, "base_checkpoint_sha256": base_sha, "data_manifest_sha256": fingerprint,
            "split": CALIB_SPLIT, "num_scans": len(dataset), "num_voxels": len(outputs),
            "fit_settings": {k: getattr(fit, k) for k in ("seed", "steps", "lr", "weight_decay", "batch_size", "log_every")},
            "fit": fitted, "before": result.before, "after": after, "torch_version": str(torch.__version__),
        }
        save_calibrator(path, calibrator, meta)
        if logs and name in logs:
            terms = [k for k in curve[0] if k not in ("step", "epoch", "total")] if curve else []
            records = [EpochRecord(epoch=row["epoch"], loss=row["total"], terms={k: row[k] for k in terms}, lr=fit.lr)
                       for row in curve]
            write_training_log(logs[name], records, terms)
        result.methods[name] = MethodResult(meta=meta, fit_wall_time_s=wall)
    return result
