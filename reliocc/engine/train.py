"""The training loop: AdamW, cosine learning rate, gradient clipping, per-epoch loss records, DDP.

Determinism: the initial weights come from the model seed, the sample order of epoch e from a
generator keyed by (seed, "order", e) and every noise draw (eps, pairings, dropout masks) from a
generator keyed by (seed, "noise", rank), consumed in a fixed order. Same seed, data and thread
count -> identical weights, whatever the number of DataLoader workers (loading draws nothing).

Under ``torch.distributed`` (``torchrun``), the objective is wrapped in DDP; every rank runs the
same number of steps over its shard of the epoch's permutation (wrapped around to fill the last
step, like ``DistributedSampler``), so the effective batch is ``batch_size * world_size``.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass, field
from typing import Any

import numpy as np
import torch
import torch.distributed as dist
from torch import nn
from torch.utils.data import DataLoader, Dataset

from reliocc.engine.settings import TrainSettings
from reliocc.errors import ConfigError, TrainingDiverged
from reliocc.seeds import torch_generator


@dataclass(kw_only=True)
class EpochRecord:
    """One row of the training log: mean loss terms over the epoch's steps (all ranks).

    ``val`` holds the val-split metrics after the epoch when the caller evaluates them
    (``on_epoch`` may fill it); ``wall_time_s`` (seconds since the start at the end of the epoch)
    is for progress and timings only and never goes into the versioned log.
    """

    epoch: int
    loss: float
    terms: dict[str, float] = field(default_factory=dict)
    lr: float = 0.0
    val: dict[str, float] = field(default_factory=dict)
    wall_time_s: float = 0.0

    def row(self) -> dict[str, Any]:
        return {"epoch": self.epoch, "loss": self.loss, **self.terms, "lr": self.lr}


class CachedSamples(Dataset):
    """A dataset wrapper that keeps every loaded sample in memory (decode each scan once) and, after
    ``use_evidence(model, collate)``, the model's stereo evidence with it (computed once per sample
    instead of every epoch and for every model sharing the geometry settings: ``evidence_key``)."""

    def __init__(self, dataset: Dataset) -> None:
        self.dataset = dataset
        self.cache: dict[int, Any] = {}
        self.evidence: tuple[nn.Module, Callable[[Sequence[Any]], Any]] | None = None

    def use_evidence(self, model: nn.Module, collate: Callable[[Sequence[Any]], Any]) -> CachedSamples:
        """Attach ``model.stereo_evidence`` of each sample (models without stereo geometry: nothing)."""
        architecture = getattr(model, "architecture", None)
        if architecture is not None and architecture.geometry:
            self.evidence = (model, collate)
        return self

    def _with_evidence(self, sample: Any) -> Any:
        model, collate = self.evidence  # type: ignore[misc]
        if getattr(sample, "evidence_key", model.evidence_key) == model.evidence_key:  # has it, or cannot hold it
            return sample
        device = next(model.buffers()).device
        channels, weights = model.stereo_evidence(collate([sample]).to(device))
        return dataclasses.replace(sample, evidence=channels[0].cpu(), evidence_key=model.evidence_key,
                                   evidence_weights=None if weights is None else weights[0].cpu())

    def __len__(self) -> int:
        return len(self.dataset)

    def __getitem__(self, index: int) -> Any:
        sample = self.cache.get(index)
        if sample is None:
            sample = self.dataset[index]
        if self.evidence is not None:
            sample = self._with_evidence(sample)
        self.cache[index] = sample
        return sample

    def __getattr__(self, name: str) -> Any:  # the wrapped dataset's attributes (model_grid, items, ...)
        if name in ("dataset", "cache", "evidence"):
            raise AttributeError(name)
        return getattr(self.dataset, name)


class EpochBatches:
    """Batches of dataset indices for one rank: a fresh permutation per epoch from the seed.

    Iterating it yields lists of indices; call ``set_epoch`` before each epoch.
    """

    def __init__(self, size: int, batch_size: int, *, seed: int, rank: int = 0, world: int = 1) -> None:
        if size < 1:
            raise ConfigError("training split is empty: nothing to train on")
        self.size, self.batch_size, self.seed, self.rank, self.world = size, batch_size, seed, rank, world
        self.epoch = 0

    def set_epoch(self, epoch: int) -> None:
        self.epoch = epoch

    def __len__(self) -> int:
        return math.ceil(self.size / (self.batch_size * self.world))

    def __iter__(self) -> Iterator[list[int]]:
        generator = torch_generator(self.seed, "train", "order", self.epoch)
        order = torch.randperm(self.size, generator=generator).tolist()
        step = self.batch_size * self.world
        if self.world > 1:  # every rank needs the same number of steps: wrap around
            order = (order * math.ceil(len(self) * step / self.size))[: len(self) * step]
        for start in range(0, len(order), step):
            chunk = order[start : start + step]
            mine = chunk[self.rank * self.batch_size : (self.rank + 1) * self.batch_size]
            if mine:
                yield mine


def _rank_world() -> tuple[int, int]:
    if dist.is_available() and dist.is_initialized():
        return dist.get_rank(), dist.get_world_size()
    return 0, 1


def cosine_lr(step: int, total: int, final_ratio: float) -> float:
    """Multiplier of the base learning rate at ``step`` of ``total``: cosine from 1 to ``final_ratio``."""
    if total <= 1:
        return 1.0
    progress = min(step / (total - 1), 1.0)
    return final_ratio + (1.0 - final_ratio) * 0.5 * (1.0 + math.cos(math.pi * progress))


def train_model(
    objective: nn.Module,
    dataset: Dataset,
    settings: TrainSettings,
    *,
    seed: int,
    collate: Callable[[Sequence[Any]], Any],
    device: str | torch.device = "cpu",
    progress: bool = False,
    on_epoch: Callable[[EpochRecord], None] | None = None,
) -> list[EpochRecord]:
    """Train ``objective.model`` in place and return the per-epoch records.

    Args:
        objective: module whose ``forward(batch, generator)`` returns (loss, {term: scalar}),
            with the model at ``objective.model`` (``reliocc.losses.Objective``).
        dataset: map-style dataset of samples; ``collate`` turns a list of them into a batch
            with ``.to(device)`` and ``.labels``. With ``settings.cache_samples`` each sample is
            loaded once and kept in memory (per worker process when ``workers`` > 0).
        settings: optimisation settings.
        seed: master seed of the sample order, the noise draws and the loader's workers.
        device: where to train (the caller picks it; CUDA under DDP: ``cuda:<local rank>``).
        progress: show a rich progress bar with the running loss (rank 0 only).
        on_epoch: called with each epoch's record (rank 0 only), e.g. to write the log.

    Raises:
        TrainingDiverged: the loss became non-finite (lower ``train.lr``).
    """
    torch.set_num_threads(settings.threads)
    rank, world = _rank_world()
    device = torch.device(device)
    objective.to(device).train()
    model = objective.model
    wrapped: nn.Module = objective
    if world > 1:
        wrapped = nn.parallel.DistributedDataParallel(objective, device_ids=[device.index] if device.type == "cuda" else None)
    params = [p for p in model.parameters() if p.requires_grad]
    optimiser = torch.optim.AdamW(params, lr=settings.lr, weight_decay=settings.weight_decay)
    if settings.cache_samples:
        dataset = CachedSamples(dataset).use_evidence(model, collate)
    batches = EpochBatches(len(dataset), settings.batch_size, seed=seed, rank=rank, world=world)
    loader = DataLoader(
        dataset,
        batch_sampler=batches,
        collate_fn=collate,
        num_workers=settings.workers,
        persistent_workers=settings.workers > 0,
        # The loader draws its workers' base seed from this generator, not the global RNG.
        generator=torch_generator(seed, "train", "loader"),
    )
    total_steps = settings.epochs * len(batches)
    scheduler = torch.optim.lr_scheduler.LambdaLR(
        optimiser, lambda step: cosine_lr(step, total_steps, settings.final_lr_ratio)
    )
    noise = torch_generator(seed, "train", "noise", rank, device=device)
    term_names: tuple[str, ...] = tuple(getattr(objective, "terms", ()))
    records: list[EpochRecord] = []
    start = time.perf_counter()
    bar = _ProgressBar(settings.epochs, len(batches)) if (progress and rank == 0) else None
    try:
        for epoch in range(settings.epochs):
            batches.set_epoch(epoch)
            sums = torch.zeros(1 + len(term_names), dtype=torch.float64)
            steps = 0
            lr = optimiser.param_groups[0]["lr"]
            for batch in loader:
                batch = batch.to(device)
                lr = optimiser.param_groups[0]["lr"]
                loss, terms = wrapped(batch, noise)
                if not bool(torch.isfinite(loss)):
                    raise TrainingDiverged(f"training diverged: loss {float(loss.detach())} at epoch {epoch + 1}, step {steps + 1}; lower train.lr")
                optimiser.zero_grad(set_to_none=True)
                loss.backward()
                if settings.grad_clip > 0:
                    torch.nn.utils.clip_grad_norm_(params, settings.grad_clip)
                optimiser.step()
                scheduler.step()
                values = torch.stack([loss.detach(), *[terms[n] for n in term_names]]).double().cpu()
                sums += values
                steps += 1
                if bar is not None:
                    bar.advance(epoch, float(sums[0]) / steps)
            if world > 1:
                counts = torch.tensor([float(steps)], dtype=torch.float64)
                reduced = torch.cat([sums, counts]).to(device)
                dist.all_reduce(reduced)
                reduced = reduced.cpu()
                sums, steps = reduced[:-1], float(reduced[-1])
            means = (sums / max(steps, 1)).tolist()
            record = EpochRecord(
                epoch=epoch + 1,
                loss=means[0],
                terms=dict(zip(term_names, means[1:])),
                lr=float(lr),
                wall_time_s=time.perf_counter() - start,
            )
            records.append(record)
            if on_epoch is not None and rank == 0:
                on_epoch(record)
    finally:
        if bar is not None:
            bar.close()
    model.eval()
    return records


class _ProgressBar:
    """A rich progress bar: one task over all steps, the running epoch loss in its description."""

    def __init__(self, epochs: int, steps: int) -> None:
        from rich.progress import BarColumn, MofNCompleteColumn, Progress, TextColumn, TimeElapsedColumn

        self.epochs = epochs
        self.progress = Progress(
            TextColumn("{task.description}"), BarColumn(), MofNCompleteColumn(), TimeElapsedColumn(), transient=False
        )
        self.task = self.progress.add_task("training", total=epochs * steps)
        self.progress.start()

    def advance(self, epoch: int, running_loss: float) -> None:
        self.progress.update(self.task, advance=1, description=f"epoch {epoch + 1}/{self.epochs} loss {running_loss:.4f}")

    def close(self) -> None:
        self.progress.stop()


__all__ = [
    "EpochBatches", "EpochRecord", "TrainSettings", "TrainingDiverged", "cosine_lr", "train_model",
]
