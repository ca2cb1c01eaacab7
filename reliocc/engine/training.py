"""Train one named model on the train split and write its checkpoint and per-epoch log.

``train_to_files`` is what ``reliocc train`` runs: the reference predictors are fitted (``prior``
counts the training labels per voxel), the networks trained with their method's objective.
Under ``torch.distributed`` (torchrun) every rank trains and rank 0 writes the files.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

import torch
import torch.distributed as dist
from torch import nn

from reliocc.classes import NUM_CLASSES
from reliocc.data.dataset import OccupancyDataset, collate_samples
from reliocc.engine.logs import write_training_log
from reliocc.engine.settings import TrainSettings
from reliocc.engine.train import EpochRecord, train_model
from reliocc.losses.objective import Objective
from reliocc.losses.occupancy import class_weights
from reliocc.models.checkpoint import save_checkpoint
from reliocc.methods.base import Method
from reliocc.models.config import Architecture
from reliocc.models.factory import build_model
from reliocc.models.trivial import location_log_prior, voxel_class_counts


@dataclass(kw_only=True)
class TrainingResult:
    """What a run produced: checkpoint digest, epoch records (empty for references), seconds."""

    checkpoint_sha256: str | None
    records: list[EpochRecord] = field(default_factory=list)
    wall_time_s: float = 0.0


def training_label_counts(dataset: OccupancyDataset) -> torch.Tensor:
    """Per-voxel class counts (C, X, Y, Z) of the split's model-grid labels (images are not read)."""
    labels = (torch.from_numpy(dataset.labels(sequence, frame)) for sequence, frame in dataset.items)
    return voxel_class_counts(labels, dataset.model_grid, NUM_CLASSES)


def _rank() -> int:
    return dist.get_rank() if dist.is_available() and dist.is_initialized() else 0


def train_to_files(
    name: str,
    dataset: OccupancyDataset,
    *,
    architecture: Architecture | None,
    method: Method,
    settings: TrainSettings,
    seed: int,
    fingerprint: str,
    checkpoint: Path,
    log: Path | None,
    device: str,
    progress: bool = False,
    after_epoch: Callable[[nn.Module, EpochRecord], None] | None = None,
) -> TrainingResult:
    """Train (or fit, for a reference predictor) model ``name`` and write its files on rank 0.

    Args:
        dataset: the train split.
        architecture, method: the network's settings (a reference predictor: no architecture, its
            ``reliocc.methods.references`` method; it is fitted from the training labels; the LiDAR
            network, ``method.sensor == "lidar"``: no architecture, its sizes are its method's).
        settings: optimisation settings; ``seed`` the master seed (initial weights, order, noise).
        fingerprint: the data's manifest hash, stored in the checkpoint.
        checkpoint: where the checkpoint goes; ``log`` the per-epoch CSV (networks only).
        after_epoch: called on rank 0 after each epoch with the model (eval mode) and the epoch's
            record, before the log is rewritten; it may fill ``record.val`` (per-epoch val metrics).
    """
    start = time.perf_counter()
    counts = training_label_counts(dataset)
    if method.reference:
        net = build_model(name, dataset.model_grid, label_counts=counts)
        digest = save_checkpoint(checkpoint, net, data_manifest_sha256=fingerprint) if _rank() == 0 else None
        return TrainingResult(checkpoint_sha256=digest, wall_time_s=time.perf_counter() - start)
    weights = class_weights(counts.sum(dim=(1, 2, 3)))
    net = build_model(name, dataset.model_grid, architecture=architecture, method=method, seed=seed)
    if net.prior_channels:  # the network holds the location prior (camera: models.architecture; LiDAR: its method)
        net.set_location_prior(location_log_prior(counts))
    objective = Objective(net, weights, settings.occupancy_loss)
    records: list[EpochRecord] = []
    val_metrics: list[str] = []

    def on_epoch(record: EpochRecord) -> None:  # rank 0: rewrite the log after every epoch (watchable, atomic)
        if after_epoch is not None:
            net.eval()
            after_epoch(net, record)
            net.train()
            val_metrics[:] = list(record.val)
        records.append(record)
        if log is not None:
            write_training_log(log, records, objective.terms, val_metrics)

    train_model(objective, dataset, settings, seed=seed, collate=collate_samples, device=device,
                progress=progress, on_epoch=on_epoch)
    digest = None
    if _rank() == 0:
        extra = {"class_weights": weights.tolist(), "seed": seed,
                 "world_size": dist.get_world_size() if dist.is_initialized() else 1}
        digest = save_checkpoint(checkpoint, net, data_manifest_sha256=fingerprint, extra=extra)
    return TrainingResult(checkpoint_sha256=digest, records=records, wall_time_s=time.perf_counter() - start)


VAL_METRICS = ("iou", "miou", "ece_sem")
"""The val metrics logged per epoch (``val_iou``, ...)."""


def epoch_validation(dataset: OccupancyDataset, *, every: int, batch_size: int, device: str) -> Callable[[nn.Module, EpochRecord], None]:
    """An ``after_epoch`` callback: the val split's IoU, mIoU and ECE_sem after every ``every``-th epoch
    into ``record.val`` (samples decoded once and kept; the raw network, MC dropout off)."""
    from torch.utils.data import DataLoader

    from reliocc.engine.infer import run_evaluation
    from reliocc.engine.train import CachedSamples

    cached = CachedSamples(dataset)
    loader = DataLoader(cached, batch_size=batch_size, shuffle=False, collate_fn=collate_samples)

    def validate(model: nn.Module, record: EpochRecord) -> None:
        if every and record.epoch % every == 0:
            cached.use_evidence(model, collate_samples)
            metrics = run_evaluation(model, loader, device, metric_kwargs={"prr_bins": 1000}).metrics
            record.val.update({k: float(next(iter(metrics.values()))[k]) for k in VAL_METRICS})

    return validate


def join_process_group(device: str, world: int, local_rank: int) -> str:
    """Join the torchrun process group (gloo on the CPU, nccl on CUDA); returns this rank's device."""
    if world <= 1:
        return device
    if device.startswith("cuda"):
        torch.cuda.set_device(local_rank)
        device = f"cuda:{local_rank}"
    if not dist.is_initialized():
        dist.init_process_group("nccl" if device.startswith("cuda") else "gloo")
    return device


def leave_process_group() -> None:
    """Wait for every rank, then leave the process group (no-op outside torchrun)."""
    if dist.is_available() and dist.is_initialized():
        dist.barrier()
        dist.destroy_process_group()


__all__ = ["TrainingResult", "join_process_group", "leave_process_group", "train_to_files", "training_label_counts"]
