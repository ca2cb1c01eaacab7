"""``reliocc evaluate model``: metrics of one trained model (and offline calibrators on it) under one condition.

    reliocc evaluate model --model baseline --checkpoint models/seed0/baseline.pt --data data/dataset \\
        [--images data/conditions/fog-strong --stereo data/conditions/fog-strong] --condition fog-strong \\
        --out runs/baseline/fog-strong.json [--samples-out runs/baseline/fog-strong.npz] \\
        [--calibrator temps=models/seed0/offline/temps.pt ...]

Each calibrator NAME writes its own ``<out dir>/../NAME/<out name>`` (and samples likewise), so
the frozen network runs once for all of them. Prints the headline metrics as a table.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from pipeline.display import print_metrics_table
from pipeline.options import DataDir, ParamsPath, StereoDir, SetOverrides, load, record_timing, reports_errors, resolve_device
from pipeline.params import ParamsError
from pipeline.params.data import DataParams
from pipeline.params.evaluation import EvaluateParams
from pipeline.params.models import NetworkParams
from reliocc.engine.settings import TrainSettings

app = typer.Typer()


def parse_calibrators(values: list[str] | None) -> dict[str, Path]:
    """``NAME=PATH`` options -> {name: path} (ParamsError on a malformed or repeated one)."""
    out: dict[str, Path] = {}
    for text in values or []:
        name, sep, path = text.partition("=")
        if not sep or not name.strip() or not path.strip():
            raise ParamsError(f"--calibrator {text!r}: expected NAME=PATH")
        if name.strip() in out:
            raise ParamsError(f"--calibrator {name!r} given twice")
        out[name.strip()] = Path(path.strip())
    return out


def sibling(path: Path, name: str) -> Path:
    """``<dir>/../NAME/<file>``: where head ``name``'s file goes beside the raw model's ``path``."""
    return path.parent.parent / name / path.name


@app.command("model")
@reports_errors
def model_command(
    model: Annotated[str, typer.Option("--model", help="Model name (models.online, or empty / prior).")],
    checkpoint: Annotated[Path, typer.Option("--checkpoint", help="Checkpoint written by `reliocc train`.")],
    out: Annotated[Path, typer.Option("--out", help="Metrics JSON, e.g. reports/metrics/NAME/COND.json.")],
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
    data: DataDir = Path("data/dataset"),
    stereo: StereoDir = None,
    images: Annotated[Path | None, typer.Option("--images", help="Corrupted copy of the val images (default: clean).")] = None,
    condition: Annotated[str, typer.Option("--condition", help="Condition name recorded in the JSON.")] = "clean",
    samples_out: Annotated[Path | None, typer.Option("--samples-out", help="npz of a few val samples for figures.")] = None,
    calibrator: Annotated[
        list[str] | None, typer.Option("--calibrator", help="NAME=PATH of an offline calibrator (repeatable).")
    ] = None,
    split: Annotated[str, typer.Option("--split", help="Split to evaluate (val; calib for diagnostics).")] = "val",
    seed: Annotated[int | None, typer.Option("--seed", min=0, help="Seed of MC dropout's test masks (default: the first of train.seeds).")] = None,
) -> None:
    """Evaluate one model under one condition and write its metrics JSON."""
    import torch

    from reliocc.atomic import write_json
    from reliocc.data.dataset import open_split
    from reliocc.engine.evaluation import EvaluationSettings, evaluate_checkpoint
    from reliocc.engine.infer import save_samples_npz
    from reliocc.outputs import check_output

    p = load(params, sets, device=str, data=DataParams, models=NetworkParams, evaluate=EvaluateParams, train=TrainSettings)
    method = p.models.method(model)
    calibrators = parse_calibrators(calibrator)
    for name in (model, *calibrators):
        for target in (out, samples_out):
            if target is not None:
                check_output(target if name == model else sibling(target, name),
                             inputs=[data, stereo, images, checkpoint, *calibrators.values()], folder=False)
    torch.set_num_threads(p.evaluate.threads)
    dataset, fingerprint = open_split(data, split, window=p.data.window, image_size=p.data.image_size,
                                      grid_downsample=p.data.grid_downsample, stereo_root=stereo, image_root=images)
    e = p.evaluate
    settings = EvaluationSettings(batch_size=e.batch_size, workers=e.workers, ece_bins=e.metrics.ece_bins,
                                  prr_bins=e.metrics.prr_bins, save_samples=e.save_samples,
                                  seed=p.train.seeds[0] if seed is None else seed)
    start = time.perf_counter()
    result = evaluate_checkpoint(
        checkpoint, dataset, name=model, architecture=None if method.reference else p.models.architecture,
        method=method, fingerprint=fingerprint, condition=condition,
        settings=settings, device=resolve_device(p.device), calibrators=calibrators,
        with_samples=samples_out is not None, split=split, images=images,
    )
    wall = time.perf_counter() - start
    for name, document in result.documents.items():
        write_json(out if name == model else sibling(out, name), document)
        if samples_out is not None and name in result.samples:
            save_samples_npz(samples_out if name == model else sibling(samples_out, name), result.samples[name])
    record_timing("evaluate", f"{model}-{condition}", wall, scans=result.num_samples)
    print_metrics_table({name: d["metrics"] for name, d in result.documents.items()}, f"condition: {condition}")
    typer.echo(f"{result.num_samples} scans in {wall:.1f} s ({wall / result.num_samples:.3f} s/scan) -> {out}")
