"""Inference: stream predictions into metric accumulators, collect frozen outputs for calibrators.

``run_evaluation`` runs the network once per batch (or, for MC dropout, its trunk once and the
dropout tail K times) and feeds every head's probabilities into its own ``OccupancyMetrics``:
the raw model and each calibrator given. Memory is independent of the split size: only the
accumulators' tallies and the few saved samples are kept.
"""

from __future__ import annotations

import os
from collections.abc import Iterable, Mapping
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from torch import nn

from reliocc.atomic import atomic_file
from reliocc.classes import IGNORE
from reliocc.errors import ConfigError
from reliocc.metrics.accumulators import OccupancyMetrics
from reliocc.seeds import torch_generator
from reliocc.models.outputs import VoxelOutputs

RAW = "model"
"""Key of the uncalibrated network in ``calibrators`` when the caller does not name it."""


def centre_depth(model: nn.Module, device: torch.device | str) -> torch.Tensor:
    """(N,) distance in metres of every model-grid voxel centre from the velodyne origin."""
    return torch.from_numpy(model.grid.centre_range().reshape(-1)).to(device)


def _flat(volume: torch.Tensor) -> torch.Tensor:
    """(B, C, X, Y, Z) -> (B * X * Y * Z, C)."""
    return volume.movedim(1, -1).reshape(-1, volume.shape[1])


@torch.no_grad()
def collect_voxel_outputs(model: nn.Module, loader: Iterable[Any], device: torch.device | str) -> VoxelOutputs:
    """The frozen network's logits, features, labels and centre depth over all valid voxels.

    Returns:
        VoxelOutputs on the CPU: logits (N, C), features (N, D), labels (N,), depth (N,) metres.
    """
    model.to(device).eval()
    depth = centre_depth(model, device)
    parts: dict[str, list[torch.Tensor]] = {"logits": [], "features": [], "labels": [], "depth": []}
    for batch in loader:
        batch = batch.to(device)
        out = model(batch, with_sigma=False)
        labels = batch.labels.reshape(-1)
        mask = labels != IGNORE
        b = batch.labels.shape[0]
        parts["logits"].append(_flat(out.logits)[mask].float().cpu())
        parts["features"].append(_flat(out.features)[mask].float().cpu())
        parts["labels"].append(labels[mask].long().cpu())
        parts["depth"].append(depth.repeat(b)[mask].float().cpu())
    if not parts["labels"]:
        raise ConfigError("collect_voxel_outputs: the loader yielded no batches")
    return VoxelOutputs(**{k: torch.cat(v) for k, v in parts.items()})


@dataclass(kw_only=True)
class Evaluation:
    """What one evaluation run returns.

    Attributes:
        metrics: {head name: ``OccupancyMetrics.compute()`` dict}.
        samples: {head name: arrays of the first ``save_samples`` samples (the npz contract)}.
        num_samples: scans evaluated.
    """

    metrics: dict[str, dict[str, Any]]
    samples: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    num_samples: int = 0


class _SampleKeeper:
    """Keeps the first ``limit`` scans' labels, predictions, confidence and sigma per head."""

    def __init__(self, limit: int) -> None:
        self.limit = limit
        self.parts: dict[str, dict[str, list[np.ndarray]]] = {}
        self.meta: dict[str, list[Any]] = {"sequence": [], "frame": []}
        self.kept = 0

    def wanted(self, batch_size: int) -> int:
        return max(0, min(batch_size, self.limit - self.kept))

    def add_meta(self, batch: Any, count: int) -> None:
        sequences = list(getattr(batch, "sequence", [""] * count))[:count]
        frames = torch.as_tensor(getattr(batch, "frame", [0] * count)).reshape(-1)[:count].tolist()
        self.meta["sequence"] += [str(s) for s in sequences]
        self.meta["frame"] += [int(f) for f in frames]

    def add(self, name: str, probs: torch.Tensor, labels: torch.Tensor, sigma: torch.Tensor | None, count: int) -> None:
        store = self.parts.setdefault(name, {"labels": [], "pred": [], "confidence": [], "sigma": []})
        confidence, pred = probs[:count].max(dim=1)
        store["labels"].append(labels[:count].cpu().numpy().astype(np.uint8))
        store["pred"].append(pred.cpu().numpy().astype(np.uint8))
        store["confidence"].append(confidence.float().cpu().numpy().astype(np.float16))
        if sigma is not None:
            store["sigma"].append(sigma[:count, 0].float().cpu().numpy().astype(np.float16))

    def arrays(self) -> dict[str, dict[str, np.ndarray]]:
        out = {}
        for name, store in self.parts.items():
            arrays = {k: np.concatenate(v) for k, v in store.items() if v}
            arrays["sequence"] = np.array(self.meta["sequence"], dtype=str)
            arrays["frame"] = np.array(self.meta["frame"], dtype=np.int64)
            out[name] = arrays
        return out


@torch.no_grad()
def run_evaluation(
    model: nn.Module,
    loader: Iterable[Any],
    device: torch.device | str,
    *,
    calibrators: Mapping[str, nn.Module | None] | None = None,
    mc_samples: int = 1,
    metric_kwargs: Mapping[str, Any] | None = None,
    save_samples: int = 0,
    uncertainty: bool = False,
    seed: int = 0,
) -> Evaluation:
    """Evaluate ``model`` (and calibrators on top of it) over ``loader``.

    Args:
        model: an ``OccupancyNet`` or trivial predictor.
        loader: yields batches with ``.to(device)``, ``.labels`` (B, X, Y, Z), ``.sequence``, ``.frame``.
        device: where to run.
        calibrators: {head name: calibrator or None}; None is the raw network. Default ``{"model": None}``.
            A calibrator maps (logits (M, C), features=(M, D), depth=(M,) metres) -> probs (M, C).
        mc_samples: > 1 averages the softmax of that many MC-dropout passes (MC-dropout models only;
            calibrators then cannot be applied).
        metric_kwargs: ``OccupancyMetrics`` arguments (``ece_bins``, ``prr_bins``, ...).
        save_samples: keep this many scans' arrays per head (``Evaluation.samples``).
        uncertainty: also rank PRR by the model's sigma (raw head of models with an uncertainty head).
        seed: master seed of the MC-dropout masks (stream ``evaluate/mc_dropout``, drawn in batch order).
    """
    heads = dict(calibrators) if calibrators else {RAW: None}
    if mc_samples < 1:
        raise ConfigError(f"mc_samples must be >= 1, got {mc_samples}")
    if mc_samples > 1 and any(c is not None for c in heads.values()):
        raise ConfigError("calibrators need the deterministic network: use mc_samples = 1 with --calibrator")
    device = torch.device(device)
    model.to(device).eval()
    for calibrator in heads.values():
        if calibrator is not None:
            calibrator.to(device).eval()
    with_sigma = uncertainty and getattr(model, "uncertainty", None) is not None
    metrics = {name: OccupancyMetrics(model.num_classes, **dict(metric_kwargs or {})) for name in heads}
    keeper = _SampleKeeper(save_samples)
    generator = torch_generator(seed, "evaluate", "mc_dropout", device=device) if mc_samples > 1 else None
    calibrated = {name: c for name, c in heads.items() if c is not None}
    depth = centre_depth(model, device) if calibrated else None
    needs_features = any(getattr(c, "needs_features", True) for c in calibrated.values())
    scans = 0
    for batch in loader:
        batch = batch.to(device)
        labels = batch.labels
        b = labels.shape[0]
        keep = keeper.wanted(b)
        need_sigma = with_sigma or (keep > 0 and getattr(model, "uncertainty", None) is not None)
        out = None
        if mc_samples > 1:
            # The K passes run at valid voxels only: the metrics read nothing else.
            probs = model.mc_probabilities(batch, samples=mc_samples, generator=generator, voxels=labels != IGNORE)
        else:
            out = model(batch, with_sigma=need_sigma)
            probs = torch.softmax(out.logits.float(), dim=1)
        sigma = None if out is None else out.sigma
        if keep:
            keeper.add_meta(batch, keep)
        if calibrated:
            assert out is not None and depth is not None
            valid = (labels != IGNORE).reshape(-1)
            logits = _flat(out.logits)[valid].float()
            features = _flat(out.features)[valid].float() if needs_features else None
            voxel_depth = depth.repeat(b)[valid]
        for name, calibrator in heads.items():
            head_probs = probs
            if calibrator is not None:
                # Calibrated at the valid voxels only (the metrics read nothing else); the other
                # voxels keep the raw softmax, and the saved samples get full calibrated volumes.
                head_probs = probs.clone()
                flat = head_probs.movedim(1, -1).reshape(-1, probs.shape[1])
                flat[valid] = calibrator(logits, features=features, depth=voxel_depth)
                head_probs = flat.reshape(b, *labels.shape[1:], -1).movedim(-1, 1)
                if keep:
                    whole = calibrator(_flat(out.logits[:keep]).float(), features=_flat(out.features[:keep]).float(),
                                       depth=depth.repeat(keep))
                    head_probs[:keep] = whole.reshape(keep, *labels.shape[1:], -1).movedim(-1, 1)
            metrics[name].update(head_probs, labels, sigma if (with_sigma and calibrator is None) else None)
            if keep:
                keeper.add(name, head_probs, labels, sigma if calibrator is None else None, keep)
        keeper.kept += keep
        scans += b
    if scans == 0:
        raise ConfigError("evaluation: the loader yielded no batches")
    return Evaluation(metrics={k: m.compute() for k, m in metrics.items()}, samples=keeper.arrays(), num_samples=scans)


def save_samples_npz(path: str | os.PathLike[str], arrays: Mapping[str, np.ndarray]) -> None:
    """Write one head's sample arrays (``labels, pred, confidence, [sigma], sequence, frame``) atomically."""
    with atomic_file(path) as tmp:
        with open(tmp, "wb") as handle:
            np.savez_compressed(handle, **arrays)
