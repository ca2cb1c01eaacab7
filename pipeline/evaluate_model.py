"""``reliocc evaluate model``: one model (and any calibrators on it) under one condition.

    reliocc evaluate model --model baseline --checkpoint models/baseline.pt --data data/dataset \\
        [--images data/corrupted/fog-strong] --condition fog-strong \\
        --out reports/metrics/baseline/fog-strong.json [--samples-out artifacts/samples/baseline/fog-strong.npz] \\
        [--calibrator temps=models/temps.pt ...]

Each calibrator NAME writes its own ``<out dir>/../NAME/<out name>`` (and samples likewise), so
the frozen network runs once for all of them. Prints the headline metrics as a table.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Any

import typer

from pipeline.options import ParamsPath, SetOverrides, load, reports_errors, resolve_device
from pipeline.params import Params, ParamsError
from pipeline.train import online_settings, open_split

TABLE_COLUMNS = (("miou", "mIoU"), ("prr_sem", "PRR_sem"), ("ece_sem", "ECE_sem"), ("iou", "IoU"), ("prr_geo", "PRR_geo"), ("ece_geo", "ECE_geo"))


def parse_calibrators(values: list[str] | None) -> dict[str, Path]:
    """``NAME=PATH`` options -> {name: path} (ParamsError on a malformed or repeated one)."""
    out: dict[str, Path] = {}
    for text in values or []:
        name, sep, path = text.partition("=")
        if not sep or not name.strip() or not path.strip():
            raise ParamsError(f"--calibrator {text!r}: expected NAME=PATH")
        if name in out:
            raise ParamsError(f"--calibrator {name!r} given twice")
        out[name.strip()] = Path(path.strip())
    return out


def sibling(path: Path, name: str) -> Path:
    """``<dir>/../NAME/<file>``: where head ``name``'s file goes beside the raw model's ``path``."""
    return path.parent.parent / name / path.name


def print_table(rows: dict[str, dict[str, Any]], condition: str) -> None:
    """A rich table of the headline metrics (percent) for every head."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=f"condition: {condition}")
    table.add_column("model")
    for _, title in TABLE_COLUMNS:
        table.add_column(title, justify="right")
    for name, metrics in rows.items():
        cells = []
        for key, _ in TABLE_COLUMNS:
            value = metrics.get(key)
            cells.append("n/a" if value is None or value != value else f"{100 * value:.2f}")
        table.add_row(name, *cells)
    Console().print(table)


def run_heads(
    p: Params,
    *,
    model: str,
    checkpoint: Path,
    data: Path,
    images: Path | None,
    condition: str,
    split: str = "val",
    calibrator_paths: dict[str, Path] | None = None,
    with_samples: bool = False,
) -> tuple[dict[str, dict[str, Any]], dict[str, dict[str, Any]], float]:
    """Evaluate ``model`` (and calibrators on it, one forward pass): ({head: per-run document}, samples, wall s)."""
    import torch
    from torch.utils.data import DataLoader

    from reliocc.data.dataset import collate_samples
    from reliocc.engine import run_evaluation
    from reliocc.engine.train import derive_seed
    from reliocc.models import TRIVIAL_MODELS, file_sha256, load_checkpoint

    device = resolve_device(p.device)
    torch.set_num_threads(p.train.threads)
    cal_paths = dict(calibrator_paths or {})
    dataset, grid, fingerprint = open_split(p, data, split, image_root=images)
    expected: dict[str, Any] = {"name": model, "grid": grid, "data_manifest_sha256": fingerprint}
    mc_samples = 1
    if model not in TRIVIAL_MODELS:
        method = online_settings(p, model)
        expected.update(architecture=p.models.architecture.model_dump(), method=method)
        mc_samples = int(method.get("test_samples", 1))
    net, _ = load_checkpoint(checkpoint, **expected)
    model_sha = file_sha256(checkpoint)
    heads: dict[str, Any] = {model: None}
    if cal_paths:
        from reliocc.calibration import load_calibrator

        for name, path in cal_paths.items():
            heads[name] = load_calibrator(path, base_checkpoint_sha256=model_sha)
        mc_samples = 1
    loader = DataLoader(dataset, batch_size=p.evaluate.batch_size, shuffle=False, collate_fn=collate_samples,
                        num_workers=p.train.workers)
    start = time.perf_counter()
    result = run_evaluation(
        net, loader, device, calibrators=heads, mc_samples=mc_samples, metric_kwargs=p.evaluate.metrics.model_dump(),
        save_samples=p.evaluate.save_samples if with_samples else 0,
        uncertainty=getattr(net, "uncertainty", None) is not None, seed=derive_seed(p.seed, 4),
    )
    wall = time.perf_counter() - start
    documents = {}
    for name, metrics in result.metrics.items():
        is_raw = heads[name] is None
        run = {
            "checkpoint_sha256": model_sha if is_raw else file_sha256(cal_paths[name]),
            "num_samples": result.num_samples,
            "wall_time_s": wall,
            "device": str(device),
            "mc_samples": mc_samples,
            "calibrator": None if is_raw else name,
            "base_model": model,
            "base_checkpoint_sha256": model_sha,
            "split": split,
            "images": None if images is None else str(images),
        }
        documents[name] = {"model": name, "condition": condition, "metrics": metrics, "run": run}
    return documents, result.samples, wall


def register(app: typer.Typer) -> None:
    """Add the ``model`` command to the ``evaluate`` group."""

    @app.command("model")
    @reports_errors
    def model_command(
        model: Annotated[str, typer.Option("--model", help="Model name (models.online, or empty / prior).")],
        checkpoint: Annotated[Path, typer.Option("--checkpoint", help="Checkpoint written by `reliocc train`.")],
        out: Annotated[Path, typer.Option("--out", help="Metrics JSON, e.g. reports/metrics/NAME/COND.json.")],
        params: ParamsPath = Path("params.yaml"),
        sets: SetOverrides = None,
        data: Annotated[Path, typer.Option("--data", help="Dataset folder (holds manifest.json).")] = Path("data/dataset"),
        images: Annotated[Path | None, typer.Option("--images", help="Corrupted copy of the val images (default: clean).")] = None,
        condition: Annotated[str, typer.Option("--condition", help="Condition name recorded in the JSON.")] = "clean",
        samples_out: Annotated[Path | None, typer.Option("--samples-out", help="npz of a few val samples for figures.")] = None,
        calibrator: Annotated[
            list[str] | None, typer.Option("--calibrator", help="NAME=PATH of an offline calibrator (repeatable).")
        ] = None,
        split: Annotated[str, typer.Option("--split", help="Split to evaluate (val; calib for diagnostics).")] = "val",
    ) -> None:
        """Evaluate one model under one condition and write its metrics JSON."""
        p = load(params, sets)
        cal_paths = parse_calibrators(calibrator)
        documents, samples, wall = run_heads(
            p, model=model, checkpoint=checkpoint, data=data, images=images, condition=condition, split=split,
            calibrator_paths=cal_paths, with_samples=samples_out is not None,
        )
        from reliocc.atomic import write_json
        from reliocc.engine import save_samples_npz

        for name, document in documents.items():
            write_json(out if name == model else sibling(out, name), document)
            if samples_out and name in samples:
                save_samples_npz(samples_out if name == model else sibling(samples_out, name), samples[name])
        result_metrics = {name: d["metrics"] for name, d in documents.items()}
        num_samples = documents[model]["run"]["num_samples"]
        print_table(result_metrics, condition)
        typer.echo(f"{num_samples} scans in {wall:.1f} s ({wall / num_samples:.3f} s/scan) -> {out}")
