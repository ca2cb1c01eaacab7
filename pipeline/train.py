"""``reliocc train --model NAME``: train an online model (or fit a trivial one) on the train split.

    reliocc train --model reliocc [--params P --set k=v ...] --data data/dataset \\
        --out models/reliocc.pt --log reports/train/reliocc.csv

Under ``torchrun --nproc-per-node N`` (environment ``WORLD_SIZE`` > 1) it trains with DDP:
gloo on the CPU, nccl on CUDA (one GPU per rank, ``cuda:LOCAL_RANK``); rank 0 writes the files.
The trivial predictors ``empty`` and ``prior`` are "trained" the same way: ``prior`` counts the
training labels per voxel; both then go through ``reliocc evaluate model`` like any network.
"""

from __future__ import annotations

import os
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from pipeline.options import ParamsPath, SetOverrides, load, progress_enabled, reports_errors, resolve_device
from pipeline.params import Params, ParamsError, params_hash


def online_settings(p: Params, name: str) -> dict[str, Any]:
    """``params.models.online[name]`` as a plain dict (ParamsError naming the known models)."""
    if name not in p.models.online:
        known = ", ".join([*p.models.online, "empty", "prior"])
        raise ParamsError(f"models.online: no model {name!r} (known: {known})")
    return p.models.online[name].model_dump()


def open_split(p: Params, data: Path, split: str, *, image_root: Path | None = None, with_depth: bool = False):
    """(dataset, model grid, data fingerprint) of one split of the dataset folder ``data``."""
    from reliocc.data.dataset import dataset_for_split
    from reliocc.data.manifest import resolve_tree
    from reliocc.models import data_fingerprint

    _, manifest = resolve_tree(data)
    dataset = dataset_for_split(
        data, split, window=p.data.window, image_size=tuple(p.data.image_size),
        grid_downsample=p.data.grid_downsample, image_root=image_root, with_depth=with_depth,
    )
    return dataset, dataset.model_grid, data_fingerprint(manifest)


def split_labels(dataset):
    """Model-grid label volumes of every sample of ``dataset`` (images are not read)."""
    import torch

    return (torch.from_numpy(dataset.labels(sequence, frame)) for sequence, frame in dataset.items)


def _distributed(device: str) -> tuple[int, int, str]:
    """Join the torchrun process group when WORLD_SIZE > 1: (rank, world size, this rank's device)."""
    import torch
    import torch.distributed as dist

    world = int(os.environ.get("WORLD_SIZE", "1"))
    if world <= 1:
        return 0, 1, device
    local_rank = int(os.environ.get("LOCAL_RANK", "0"))
    if device.startswith("cuda"):
        torch.cuda.set_device(local_rank)
        device = f"cuda:{local_rank}"
    if not dist.is_initialized():
        dist.init_process_group("nccl" if device.startswith("cuda") else "gloo")
    return dist.get_rank(), world, device


def register(app: typer.Typer) -> None:
    """Add the ``train`` command to the root app."""

    @app.command("train")
    @reports_errors
    def train(
        model: Annotated[str, typer.Option("--model", help="Online model (models.online) or empty / prior.")],
        params: ParamsPath = Path("params.yaml"),
        sets: SetOverrides = None,
        data: Annotated[Path, typer.Option("--data", help="Dataset folder (holds manifest.json).")] = Path("data/dataset"),
        out: Annotated[Path | None, typer.Option("--out", help="Checkpoint (default models/NAME.pt).")] = None,
        log: Annotated[Path | None, typer.Option("--log", help="Per-epoch CSV (default reports/train/NAME.csv).")] = None,
    ) -> None:
        """Train one model on the train split and write its checkpoint and per-epoch log."""
        import torch

        from reliocc.data.dataset import collate_samples
        from reliocc.engine import TrainSettings, train_model, write_training_log
        from reliocc.losses import Objective, class_weights
        from reliocc.models import TRIVIAL_MODELS, PriorPredictor, build_model, location_log_prior, save_checkpoint, voxel_class_counts

        p = load(params, sets)
        out = out or Path("models") / f"{model}.pt"
        log = log or Path("reports/train") / f"{model}.csv"
        method = None if model in TRIVIAL_MODELS else online_settings(p, model)
        rank, world, device = _distributed(resolve_device(p.device))
        torch.set_num_threads(p.train.threads)
        dataset, grid, fingerprint = open_split(p, data, "train")
        start = time.perf_counter()
        voxel_counts = voxel_class_counts(split_labels(dataset), grid, 20)  # one pass over the labels
        if model in TRIVIAL_MODELS:
            net = PriorPredictor(grid, 20, location_log_prior(voxel_counts)) if model == "prior" else build_model(model, {}, grid)
            if rank == 0:
                digest = save_checkpoint(out, net, data_manifest_sha256=fingerprint, extra={"params_hash": params_hash(p)})
                typer.echo(f"{model}: fitted on {len(dataset)} training scans in {time.perf_counter() - start:.1f} s -> {out} ({digest[:12]})")
            return
        counts = voxel_counts.sum(dim=(1, 2, 3))
        weights = class_weights(counts)
        net = build_model(model, p.models.architecture.model_dump(), grid, method=method, seed=p.seed)
        if p.models.architecture.location_prior:
            net.set_location_prior(location_log_prior(voxel_counts))
        objective = Objective(net, weights, p.train.occupancy_loss.model_dump())
        settings = TrainSettings(**p.train.model_dump(exclude={"occupancy_loss"}), seed=p.seed)
        meta = {
            "model": model,
            "method": method,
            "architecture": p.models.architecture.model_dump(),
            "train": p.train.model_dump(),
            "seed": p.seed,
            "world_size": world,
            "device": device,
            "num_samples": len(dataset),
            "class_counts": counts.tolist(),
            "class_weights": weights.tolist(),
            "data_manifest_sha256": fingerprint,
            "params_hash": params_hash(p),
        }
        records: list = []

        def on_epoch(record) -> None:  # rank 0: rewrite the log after every epoch (watchable, atomic)
            records.append(record)
            write_training_log(log, records, objective.terms, meta=meta)

        train_model(objective, dataset, settings, collate=collate_samples, device=device,
                    progress=progress_enabled(), on_epoch=on_epoch)
        if rank == 0:
            extra = {"class_weights": weights.tolist(), "train": p.train.model_dump(), "seed": p.seed, "world_size": world}
            digest = save_checkpoint(out, net, data_manifest_sha256=fingerprint, extra=extra)
            wall = time.perf_counter() - start
            write_training_log(log, records, objective.terms, meta={**meta, "checkpoint_sha256": digest, "wall_time_s": wall})
            typer.echo(
                f"{model}: {settings.epochs} epochs on {len(dataset)} scans x {world} rank(s) in {wall:.1f} s, "
                f"final loss {records[-1].loss:.4f} -> {out} ({digest[:12]}), log {log}"
            )
        if world > 1:
            import torch.distributed as dist

            dist.barrier()
            dist.destroy_process_group()
