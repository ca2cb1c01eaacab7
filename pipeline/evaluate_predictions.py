"""``reliocc evaluate predictions``: our metrics for predictions made elsewhere (MonoScene, VoxFormer, SGN, ...).

    reliocc evaluate predictions PRED_DIR --data DATA_ROOT --split val --out metrics.json

reads, for every labelled frame of the split, either the official SemanticKITTI prediction
``PRED_DIR/sequences/SS/predictions/FFFFFF.label`` (uint16 raw ids at the label grid, as VoxFormer's
and SGN's ``save_pred`` write; with ``FFFFFF.conf.npz`` beside it for PRR and ECE:
``reliocc.metrics.label_predictions``) or ``FFFFFF.npz`` (``logits`` or ``probs``, (C, X, Y, Z),
float16/float32: ``reliocc.metrics.external``), the labels from the SemanticKITTI tree, prints a
table (percent) and writes the per-run JSON atomically. For ``.label`` predictions the JSON also
holds ``semantickitti``: the official ``scores.txt`` numbers, computed as ``evaluate_completion.py``
computes them.
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated, Any

import numpy as np
import typer
from rich.console import Console
from rich.progress import Progress
from rich.table import Table

from pipeline.options import ParamsPath, SetOverrides, load, progress_enabled, reports_errors, resolve_device
from pipeline.params import params_hash
from pipeline.params.data import DataParams
from pipeline.params.evaluation import EvaluateParams
from reliocc.atomic import write_json
from reliocc.classes import NUM_CLASSES
from reliocc.data.downsample import downsample_labels
from reliocc.data.grid import VoxelGrid
from reliocc.data.manifest import MANIFEST_NAME, grid_from_manifest, resolve_tree, splits_for
from reliocc.data.semantickitti import frame_name, list_labelled_frames, read_voxels, sequence_dir
from reliocc.errors import ConfigError, DataFormatError
from reliocc.metrics.accumulators import OccupancyMetrics
from reliocc.metrics.results import headline_rows
from reliocc.metrics.external import evaluate_prediction_files, plan_predictions, prediction_format
from reliocc.metrics.label_predictions import NO_CONFIDENCE_REASON, evaluate_label_files, plan_label_predictions, semantickitti_scores
from reliocc.outputs import check_output

SPLITS = ("train", "calib", "val")

app = typer.Typer()


def _label_tree(data: Path, split: str, params: Any) -> tuple[Path, VoxelGrid, list[str], dict[str, Any]]:
    """(tree root, stored label grid, sequences of the split, manifest or {}) of DATA_ROOT.

    A folder with a reliocc ``manifest.json`` (our ``data/dataset``) gives its grid and splits; a
    bare SemanticKITTI ``dataset/`` folder (holding ``sequences/``) is read at 256 x 256 x 32 with
    the sequences of ``data.splits`` in params.
    """
    if (data / MANIFEST_NAME).is_file():
        root, manifest = resolve_tree(data)
        return root, grid_from_manifest(manifest), splits_for(root, manifest, split), manifest
    if (data / "sequences").is_dir():
        sequences = list(getattr(params.data.splits, split))
        for seq in sequences:
            if not sequence_dir(data, seq).is_dir():
                raise DataFormatError(f"{sequence_dir(data, seq)}: sequence {seq} of split {split!r} (data.splits) not found")
        return data, VoxelGrid(), sequences, {}
    raise DataFormatError(
        f"{data}: neither a reliocc dataset folder ({MANIFEST_NAME}) nor a SemanticKITTI tree (sequences/)"
    )


def _label_reader(root: Path, grid: VoxelGrid, factor: int):
    def read_labels(sequence: str, frame: int) -> np.ndarray:
        labels = read_voxels(sequence_dir(root, sequence) / "voxels" / frame_name(frame), grid)
        return downsample_labels(labels, factor) if factor > 1 else labels

    return read_labels


def _percent(value: float) -> str:
    return "n/a" if value != value else f"{100.0 * value:.2f}"


def print_tables(result: dict[str, Any], console: Console) -> None:
    """The headline metrics and the per-class IoUs, in percent; undefined ones with their reason."""
    table = Table(title=f"metrics ({result['num_voxels']:,} valid voxels, {result['num_scans']} scans), percent")
    table.add_column("metric")
    table.add_column("value", justify="right")
    table.add_column("note")
    notes = {
        "miou": "SemanticKITTI mean over the 19 classes",
        "miou_present": f"mean over the {len(result['present_classes'])} classes present in the ground truth",
    }
    for key, value in headline_rows(result):
        table.add_row(key, _percent(value), result["undefined"].get(key, notes.get(key, "")))
    console.print(table)
    per_class = Table(title="per-class IoU, percent")
    per_class.add_column("class")
    per_class.add_column("IoU", justify="right")
    per_class.add_column("ground-truth voxels", justify="right")
    for name, value in result["per_class_iou"].items():
        per_class.add_row(name, _percent(value), f"{result['class_voxels'][name]:,}")
    console.print(per_class)


def _stream(evaluate: Any, files: list[Any], **kwargs: Any) -> Any:
    """Run ``evaluate(files, ..., progress=...)`` with a progress bar on a terminal."""
    if not progress_enabled():
        return evaluate(files, **kwargs)
    with Progress(transient=True) as bar:
        task = bar.add_task("evaluating", total=len(files))
        return evaluate(files, progress=lambda _: bar.advance(task), **kwargs)


@app.command("predictions")
@reports_errors
def predictions(
    pred_dir: Annotated[Path, typer.Argument(help="Folder holding sequences/SS/predictions/FFFFFF.label (+ .conf.npz) or FFFFFF.npz.")],
    data: Annotated[Path, typer.Option("--data", help="Our dataset folder (data/dataset) or a SemanticKITTI dataset/ folder.")],
    out: Annotated[Path, typer.Option("--out", help="Metrics JSON to write.")],
    split: Annotated[str, typer.Option("--split", help="train, calib or val.")] = "val",
    grid_downsample: Annotated[
        int, typer.Option("--grid-downsample", min=1, help="npz predictions are at the 1:N grid; labels are downsampled to it.")
    ] = 1,
    name: Annotated[str | None, typer.Option("--name", help="Model name written in the JSON (default: PRED_DIR's name).")] = None,
    condition: Annotated[str, typer.Option("--condition", help="Condition name written in the JSON.")] = "clean",
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
) -> None:
    """Evaluate prediction files made elsewhere: IoU, mIoU, ECE and PRR (geometric and semantic)."""
    if split not in SPLITS:
        raise ConfigError(f"--split must be one of {', '.join(SPLITS)}; got {split!r}")
    p = load(params, sets, device=str, data=DataParams, evaluate=EvaluateParams)
    device = resolve_device(p.device)
    root, grid, sequences, manifest = _label_tree(data, split, p)
    check_output(out, inputs=[pred_dir, data, root], folder=False)
    kind = prediction_format(pred_dir, sequences)
    if kind == "label" and grid_downsample != 1:
        raise ConfigError(f"--grid-downsample {grid_downsample}: .label predictions are at the label grid "
                          f"({'x'.join(map(str, grid.shape))}, the official format); the option is for npz predictions")
    target = grid.downsampled(grid_downsample)
    frames = {seq: list_labelled_frames(root, seq) for seq in sequences}
    metrics = OccupancyMetrics(NUM_CLASSES, p.evaluate.metrics.ece_bins, p.evaluate.metrics.prr_bins)
    start = time.perf_counter()
    read_labels = _label_reader(root, grid, grid_downsample)
    official = None
    if kind == "label":
        files: list[Any] = plan_label_predictions(pred_dir, frames, grid_shape=target.shape)
        evaluation = _stream(evaluate_label_files, files, read_labels=read_labels, metrics=metrics,
                             grid_shape=target.shape, device=device)
        result = evaluation.result()
        official = semantickitti_scores(evaluation.confusion)
        with_confidence = evaluation.with_confidence
        inputs = ["label", "conf"] if with_confidence else ["label"]
        uncertainty = any(f.has_uncertainty for f in files)
    else:
        files = plan_predictions(pred_dir, frames, num_classes=NUM_CLASSES, grid_shape=target.shape)
        _stream(evaluate_prediction_files, files, read_labels=read_labels, metrics=metrics, device=device)
        result = metrics.compute()
        with_confidence = True
        inputs = sorted({f.key for f in files})
        uncertainty = any(f.has_uncertainty for f in files)
    record = {
        "model": name or Path(pred_dir).resolve().name,
        "condition": condition,
        "metrics": result,
        "run": {
            "checkpoint_sha256": None,
            "num_samples": len(files),
            "device": str(device),
            "mc_samples": 1,
            "calibrator": None,
            "source": "predictions",
            "format": kind,
            "pred_dir": str(pred_dir),
            "data": str(data),
            "tree": str(root),
            "data_content_hash": manifest.get("content_hash"),
            "split": split,
            "sequences": sequences,
            "grid": list(target.shape),
            "grid_downsample": grid_downsample,
            "inputs": inputs,
            "confidence": with_confidence,
            "uncertainty": uncertainty,
            "metric_params": p.evaluate.metrics.model_dump(),
            "params_hash": params_hash(p.evaluate.metrics),
        },
    }
    if official is not None:
        record["semantickitti"] = official
    write_json(out, record)
    print_tables(result, Console())
    if official is not None:
        typer.echo(f"official scores.txt: iou_completion {official['iou_completion']!r}, iou_mean {official['iou_mean']!r}")
    if not with_confidence:
        typer.echo(f"PRR and ECE not computed: {NO_CONFIDENCE_REASON}")
    typer.echo(f"{len(files)} scans in {time.perf_counter() - start:.1f} s -> {out}")
