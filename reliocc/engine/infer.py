"""Inference: stream predictions into metric accumulators, collect frozen outputs for calibrators.

``run_evaluation`` runs the network once per batch (or, for MC dropout, its trunk once and the
dropout tail K times) and feeds every head's probabilities into its own ``OccupancyMetrics``:
the raw model and each calibrator given. Memory is independent of the split size: only the
accumulators' tallies and the few saved samples are kept.
"""

from __future__ import annotations

import os
from collections.abc import Collection, Iterable, Mapping, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
from torch import nn

from reliocc.atomic import atomic_file
from reliocc.classes import IGNORE
from reliocc.errors import ConfigError
from reliocc.metrics.accumulators import OccupancyMetrics
from reliocc.metrics.scan_states import ScanStates, coarsen_fine_bins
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


def _voxels_last(volume: torch.Tensor) -> torch.Tensor:
    """(B, C, X, Y, Z) -> a (B, X * Y * Z, C) view (a copy only when the volume cannot be viewed so)."""
    return volume.reshape(volume.shape[0], volume.shape[1], -1).transpose(1, 2)


def _valid_rows(volume: torch.Tensor, valid: torch.Tensor) -> torch.Tensor:
    """``_flat(volume)[valid.reshape(-1)]`` without copying the whole volume first: (M, C) rows of the
    (B, N) mask ``valid``, in the same (scan, voxel) order."""
    return _voxels_last(volume)[valid]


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
        samples: {head name: arrays of the ``save_samples`` scans (the npz contract)}.
        num_samples: scans evaluated.
        states: {head name: per-scan metric states} when asked for (``state_prr_bins``).
    """

    metrics: dict[str, dict[str, Any]]
    samples: dict[str, dict[str, np.ndarray]] = field(default_factory=dict)
    num_samples: int = 0
    states: dict[str, ScanStates] = field(default_factory=dict)


def spread_samples(items: Sequence[tuple[str, int]], limit: int) -> list[tuple[str, int]]:
    """Up to ``limit`` (sequence, frame) items chosen to differ: each sequence's first scan, then each
    one's last, then its middle, then the rest, sequences taken in turn (figures show different streets)."""
    by_sequence: dict[str, list[int]] = {}
    for sequence, frame in items:
        by_sequence.setdefault(str(sequence), []).append(int(frame))
    queues = []
    for sequence, frames in by_sequence.items():
        frames = sorted(frames)
        order = [frames[0], frames[-1], frames[len(frames) // 2], *frames]
        queues.append([(sequence, f) for f in dict.fromkeys(order)])
    chosen: list[tuple[str, int]] = []
    for position in range(max((len(q) for q in queues), default=0)):
        chosen += [q[position] for q in queues if position < len(q)]
    return chosen[:limit]


class _SampleKeeper:
    """Keeps the labels, predictions, confidence and sigma per head of the scans ``wanted`` names
    (``(sequence, frame)``), in loader order."""

    def __init__(self, wanted: Collection[tuple[str, int]]) -> None:
        self.wanted_ids = set(wanted)
        self.parts: dict[str, dict[str, list[np.ndarray]]] = {}
        self.meta: dict[str, list[Any]] = {"sequence": [], "frame": []}

    def wanted(self, batch: Any) -> list[int]:
        """Indices of the batch's scans to keep (recorded as kept)."""
        chosen: list[int] = []
        frames = torch.as_tensor(batch.frame).reshape(-1).tolist()
        for i, sequence in enumerate(batch.sequence):
            if (str(sequence), int(frames[i])) in self.wanted_ids:
                self.meta["sequence"].append(str(sequence))
                self.meta["frame"].append(int(frames[i]))
                chosen.append(i)
        return chosen

    def add(self, name: str, probs: torch.Tensor, labels: torch.Tensor, sigma: torch.Tensor | None) -> None:
        """Arrays of the kept scans only: probs (k, C, X, Y, Z), labels (k, X, Y, Z), sigma (k, 1, X, Y, Z)."""
        store = self.parts.setdefault(name, {"labels": [], "pred": [], "confidence": [], "sigma": []})
        confidence, pred = probs.max(dim=1)
        store["labels"].append(labels.cpu().numpy().astype(np.uint8))
        store["pred"].append(pred.cpu().numpy().astype(np.uint8))
        store["confidence"].append(confidence.float().cpu().numpy().astype(np.float16))
        if sigma is not None:
            store["sigma"].append(sigma[:, 0].float().cpu().numpy().astype(np.float16))

    def arrays(self) -> dict[str, dict[str, np.ndarray]]:
        out = {}
        for name, store in self.parts.items():
            arrays = {k: np.concatenate(v) for k, v in store.items() if v}
            arrays["sequence"] = np.array(self.meta["sequence"], dtype=str)
            arrays["frame"] = np.array(self.meta["frame"], dtype=np.int64)
            out[name] = arrays
        return out


class ScanStateKeeper:
    """Every scan's tallies per head, PRR histograms coarsened to ``prr_bins`` as they arrive (the
    fine ones of a scan are ~1 MB), and the scan ids; ``street_frames`` > 0 splits a sequence into
    streets of that many frames (one long real sequence), else one street per sequence."""

    def __init__(self, prr_bins: int, street_frames: int) -> None:
        self.prr_bins, self.street_frames = prr_bins, street_frames
        self.tallies: dict[str, list[dict[str, np.ndarray]]] = {}
        self.scans: list[str] = []
        self.streets: list[str] = []

    def add_scans(self, batch: Any) -> None:
        for sequence, frame in zip(batch.sequence, torch.as_tensor(batch.frame).reshape(-1).tolist()):
            self.add_scan(sequence, int(frame))

    def add_scan(self, sequence: str, frame: int) -> None:
        """Register the next scan (after its heads were ``add``-ed)."""
        self.scans.append(f"{sequence}/{int(frame):06d}")
        block = f"/{int(frame) // self.street_frames}" if self.street_frames > 0 else ""
        self.streets.append(f"{sequence}{block}")

    def add(self, name: str, scan: OccupancyMetrics) -> None:
        state = {k: v.numpy() for k, v in scan.state_dict().items() if isinstance(v, torch.Tensor)}
        self.tallies.setdefault(name, []).append(coarsen_fine_bins(state, self.prr_bins))

    def states(self) -> dict[str, ScanStates]:
        return {name: ScanStates.from_tallies(t, self.scans, self.streets) for name, t in self.tallies.items()}


@torch.no_grad()
def run_evaluation(
    model: nn.Module,
    loader: Iterable[Any],
    device: torch.device | str,
    *,
    calibrators: Mapping[str, nn.Module | None] | None = None,
    mc_samples: int = 1,
    metric_kwargs: Mapping[str, Any] | None = None,
    save_samples: Collection[tuple[str, int]] = (),
    uncertainty: bool = False,
    seed: int = 0,
    state_prr_bins: int = 0,
    street_frames: int = 0,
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
        save_samples: the (sequence, frame) of the scans whose arrays are kept per head
            (``Evaluation.samples``; ``spread_samples`` picks ones that differ).
        uncertainty: also rank PRR by the model's sigma (raw head of models with an uncertainty head).
        seed: master seed of the MC-dropout masks (stream ``evaluate/mc_dropout``, drawn in batch order).
        state_prr_bins: > 0 also keeps every scan's tallies per head (``Evaluation.states``, PRR
            histograms coarsened to this many bins) for the bootstrap intervals; the totals are their sum.
        street_frames: streets of the states: > 0 splits a sequence into blocks of that many frames.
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
    per_scan = ScanStateKeeper(state_prr_bins, street_frames) if state_prr_bins > 0 else None
    generator = torch_generator(seed, "evaluate", "mc_dropout", device=device) if mc_samples > 1 else None
    calibrated = {name: c for name, c in heads.items() if c is not None}
    depth = centre_depth(model, device)
    voxel_range = depth.view(model.grid.shape)  # the metrics' ECE by range: voxel centre from the velodyne origin
    # What the calibrators read besides the logits (a module without the flags gets everything).
    needs_features = any(getattr(c, "needs_features", True) for c in calibrated.values())
    needs_depth = any(getattr(c, "needs_depth", True) for c in calibrated.values())
    names = list(heads)
    raw_later = {name: any(heads[later] is None for later in names[i + 1:]) for i, name in enumerate(names)}
    scans = 0
    for batch in loader:
        batch = batch.to(device)
        labels = batch.labels
        b = labels.shape[0]
        keep = keeper.wanted(batch)
        need_sigma = with_sigma or (bool(keep) and getattr(model, "uncertainty", None) is not None)
        out = None
        if mc_samples > 1:
            # The K passes run at valid voxels only: the metrics read nothing else.
            probs = model.mc_probabilities(batch, samples=mc_samples, generator=generator, voxels=labels != IGNORE)
        else:
            out = model(batch, with_sigma=need_sigma)
            probs = torch.softmax(out.logits.float(), dim=1)
        sigma = None if out is None else out.sigma
        if calibrated:
            assert out is not None and depth is not None
            valid = (labels != IGNORE).reshape(b, -1)  # (B, N)
            logits = _valid_rows(out.logits, valid).float()
            features = _valid_rows(out.features, valid).float() if needs_features else None
            voxel_depth = depth.expand(b, -1)[valid] if needs_depth else None
        shared: torch.Tensor | None = None
        for name, calibrator in heads.items():
            head_probs = probs
            if calibrator is not None:
                # Calibrated at the valid voxels only (the metrics read nothing else); the other
                # voxels keep the raw softmax, and the saved samples get full calibrated volumes.
                # The calibrated heads take turns in one volume (each overwrites the same valid
                # voxels and kept scans): the raw one itself unless a raw head still has to read it.
                if shared is None:
                    shared = probs.clone(memory_format=torch.contiguous_format) if raw_later[name] else probs.contiguous()
                head_probs = shared
                _voxels_last(head_probs)[valid] = calibrator(logits, features=features, depth=voxel_depth)
                if keep:
                    whole = calibrator(_flat(out.logits[keep]).float(), features=_flat(out.features[keep]).float(),
                                       depth=depth.repeat(len(keep)))
                    head_probs[keep] = whole.reshape(len(keep), *labels.shape[1:], -1).movedim(-1, 1)
            head_sigma = sigma if (with_sigma and calibrator is None) else None
            if per_scan is None:
                metrics[name].update(head_probs, labels, head_sigma, voxel_range=voxel_range)
            else:  # one accumulator per scan; the head's totals are their exact sum
                for i in range(b):
                    scan = OccupancyMetrics(model.num_classes, **dict(metric_kwargs or {}))
                    scan.update(head_probs[i:i + 1], labels[i:i + 1], None if head_sigma is None else head_sigma[i:i + 1],
                                voxel_range=voxel_range)
                    metrics[name].merge(scan)
                    per_scan.add(name, scan)
            if keep:
                keeper.add(name, head_probs[keep], labels[keep],
                           None if (sigma is None or calibrator is not None) else sigma[keep])
        if per_scan is not None:
            per_scan.add_scans(batch)
        scans += b
    if scans == 0:
        raise ConfigError("evaluation: the loader yielded no batches")
    return Evaluation(metrics={k: m.compute() for k, m in metrics.items()}, samples=keeper.arrays(), num_samples=scans,
                      states={} if per_scan is None else per_scan.states())


def save_samples_npz(path: str | os.PathLike[str], arrays: Mapping[str, np.ndarray]) -> None:
    """Write one head's sample arrays (``labels, pred, confidence, [sigma], sequence, frame``) atomically."""
    with atomic_file(path) as tmp:
        with open(tmp, "wb") as handle:
            np.savez_compressed(handle, **arrays)
