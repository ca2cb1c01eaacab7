"""Evaluate a checkpoint (and offline calibrators on it) on one split under one condition.

``evaluate_checkpoint`` loads the network, checks it against the settings and the data it is
given, runs it once per batch for every head (the raw network and each calibrator), and returns
one per-run document per head: ``{"model", "condition", "metrics", "run"}`` (the metrics
contract of ``docs/architecture.md``). Documents hold nothing time-dependent: the same inputs
give the same bytes.
"""

from __future__ import annotations

from collections.abc import Mapping
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch.utils.data import DataLoader

from reliocc.calibration.files import load_calibrator
from reliocc.data.dataset import OccupancyDataset, collate_samples
from reliocc.engine.infer import run_evaluation, spread_samples
from reliocc.engine.settings import EvaluationSettings
from reliocc.engine.train import CachedSamples
from reliocc.metrics.scan_states import ScanStates
from reliocc.models.checkpoint import file_sha256, load_checkpoint
from reliocc.methods.base import Method
from reliocc.models.config import Architecture


@dataclass(frozen=True, slots=True, kw_only=True)
class HeadResults:
    """{head name: per-run document}, {head name: sample arrays} and {head name: per-scan states}
    (empty unless ``state_prr_bins``) of one evaluation."""

    documents: dict[str, dict[str, Any]]
    samples: dict[str, dict[str, np.ndarray]]
    num_samples: int
    states: dict[str, ScanStates]


def evaluate_checkpoint(
    checkpoint: Path,
    dataset: OccupancyDataset,
    *,
    name: str,
    architecture: Architecture | None,
    method: Method,
    fingerprint: str,
    condition: str,
    settings: EvaluationSettings,
    device: str,
    calibrators: Mapping[str, Path] | None = None,
    with_samples: bool = False,
    split: str = "val",
    images: Path | None = None,
) -> HeadResults:
    """Evaluate ``checkpoint`` (model ``name``) on ``dataset``, with the offline ``calibrators``
    ({head name: calibrator file}) on top of it sharing its forward pass.

    ``architecture`` and ``method`` are what the checkpoint must have been trained with (None for
    the trivial predictors); MC-dropout models run their ``test_samples`` passes unless
    calibrators are given (calibrators read the deterministic network).

    Raises:
        CheckpointError: the checkpoint or a calibrator does not fit these settings or this data.
    """
    expected: dict[str, Any] = {"name": name, "grid": dataset.model_grid, "data_manifest_sha256": fingerprint}
    mc_samples = 1
    if not method.reference:
        expected.update(architecture=architecture, method=method)
        mc_samples = method.test_passes
    net, _ = load_checkpoint(checkpoint, **expected)
    model_sha = file_sha256(checkpoint)
    heads: dict[str, Any] = {name: None}
    for head, path in (calibrators or {}).items():
        heads[head] = load_calibrator(path, base_checkpoint_sha256=model_sha)
    if calibrators:
        mc_samples = 1
    if isinstance(dataset, CachedSamples):  # the stereo evidence once for every model with the same geometry settings
        dataset.use_evidence(net, collate_samples)
    loader = DataLoader(dataset, batch_size=settings.batch_size, shuffle=False, collate_fn=collate_samples,
                        num_workers=settings.workers)
    result = run_evaluation(
        net, loader, device, calibrators=heads, mc_samples=mc_samples,
        metric_kwargs={"ece_bins": settings.ece_bins, "prr_bins": settings.prr_bins},
        save_samples=spread_samples(dataset.items, settings.save_samples) if with_samples else (),
        uncertainty=getattr(net, "uncertainty", None) is not None, seed=settings.seed,
        state_prr_bins=settings.state_prr_bins, street_frames=settings.street_frames,
    )
    documents = {}
    for head, metrics in result.metrics.items():
        raw = heads[head] is None
        run = {
            "checkpoint_sha256": model_sha if raw else file_sha256(calibrators[head]),  # type: ignore[index]
            "num_samples": result.num_samples,
            "device": torch.device(device).type,
            "mc_samples": mc_samples,
            "calibrator": None if raw else head,
            "base_model": name,
            "base_checkpoint_sha256": model_sha,
            "split": split,
            "images": None if images is None else str(images),
            "data_fingerprint": fingerprint,
        }
        documents[head] = {"model": head, "condition": condition, "metrics": metrics, "run": run}
    return HeadResults(documents=documents, samples=result.samples, num_samples=result.num_samples,
                       states=result.states)
