"""``reliocc train --model NAME``: train an online model (or fit a reference predictor) on the train split.

    reliocc train --model reliocc [--seed 0] [--params P --set k=v ...] --data data/dataset \\
        --out models/seed0/reliocc.pt --log reports/train/seed0/reliocc.csv

Under ``torchrun --nproc-per-node N`` (environment ``WORLD_SIZE`` > 1) it trains with DDP: gloo on
the CPU, nccl on CUDA (one GPU per rank, ``cuda:LOCAL_RANK``); rank 0 writes the files. The
reference predictors ``empty`` and ``prior`` are "trained" the same way (``prior`` counts the
training labels per voxel) and then go through ``reliocc evaluate model`` like any network. A LiDAR
model (its method's ``sensor`` is ``lidar``, e.g. ``models.online.lidar``) reads each labelled frame's
scan occupancy (``voxels/FFFFFF.bin``) instead of the cameras; it needs no ``--stereo``.
"""

from __future__ import annotations

import os
from pathlib import Path
from typing import Annotated

import typer

from pipeline.options import DataDir, ParamsPath, StereoDir, SetOverrides, load, progress_enabled, record_timing, reports_errors, resolve_device
from pipeline.params.data import DataParams
from pipeline.params.models import NetworkParams
from reliocc.engine.settings import TrainSettings

app = typer.Typer()


@app.command("train")
@reports_errors
def train(
    model: Annotated[str, typer.Option("--model", help="Online model (models.online) or empty / prior.")],
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
    data: DataDir = Path("data/dataset"),
    stereo: StereoDir = None,
    val_images: Annotated[Path | None, typer.Option("--val-images", help="Val frames for the per-epoch val metrics (default: the dataset's).")] = None,
    val_stereo: Annotated[Path | None, typer.Option("--val-stereo", help="Stereo depth of those val frames (default: --stereo).")] = None,
    seed: Annotated[int | None, typer.Option("--seed", min=0, help="Training seed (default: the first of train.seeds).")] = None,
    out: Annotated[Path | None, typer.Option("--out", help="Checkpoint (default models/seedS/NAME.pt; references models/reference/NAME.pt).")] = None,
    log: Annotated[Path | None, typer.Option("--log", help="Per-epoch CSV (default reports/train/seedS/NAME.csv).")] = None,
) -> None:
    """Train one model on the train split and write its checkpoint and per-epoch log."""
    import torch

    from reliocc.data.dataset import open_split
    from reliocc.engine.training import epoch_validation, join_process_group, leave_process_group, train_to_files
    from reliocc.outputs import check_output
    from reliocc.layout import Layout

    p = load(params, sets, device=str, data=DataParams, models=NetworkParams, train=TrainSettings)
    method = p.models.method(model)
    seed = p.train.seeds[0] if seed is None else seed
    layout = Layout()
    out = out or layout.checkpoint(model, None if method.reference else seed)
    log = None if method.reference else log or layout.train_log(model, seed)
    for target in (out, log):
        if target is not None:
            check_output(target, inputs=[data, stereo, val_images, val_stereo], folder=False)
    world, local_rank = int(os.environ.get("WORLD_SIZE", "1")), int(os.environ.get("LOCAL_RANK", "0"))
    device = join_process_group(resolve_device(p.device), world, local_rank)
    torch.set_num_threads(p.train.threads)
    lidar = method.sensor == "lidar"
    dataset, fingerprint = open_split(data, "train", **p.data.sample_args(), stereo_root=stereo, with_scan=lidar)
    after_epoch = None
    if not method.reference and p.train.val_every:
        val, _ = open_split(data, "val", **p.data.sample_args(), image_root=val_images, stereo_root=val_stereo or stereo,
                            with_scan=lidar)
        after_epoch = epoch_validation(val, every=p.train.val_every, batch_size=p.train.batch_size, device=device)
    result = train_to_files(
        model, dataset, architecture=None if method.reference or lidar else p.models.architecture,
        method=method, settings=p.train, seed=seed,
        fingerprint=fingerprint, checkpoint=out, log=log,
        device=device, progress=progress_enabled(), after_epoch=after_epoch,
    )
    leave_process_group()
    if result.checkpoint_sha256 is None:  # not rank 0
        return
    record_timing("train", f"{model}-{out.parent.name}", result.wall_time_s, scans=len(dataset), world_size=world)
    what = f"{p.train.epochs} epochs, final loss {result.records[-1].loss:.4f}" if result.records else "fitted"
    typer.echo(f"{model}: {what} on {len(dataset)} training scans x {world} rank(s) in {result.wall_time_s:.1f} s "
               f"-> {out} ({result.checkpoint_sha256[:12]})")
