"""``reliocc run``: evaluate one model under one condition outside DVC, re-using the pipeline's artifacts.

    reliocc run --model reliocc --corruption fog --severity strong [--out runs/reliocc/fog-strong.json]
    reliocc run --model temps --corruption clean
    reliocc run --list

It reads what ``dvc repro`` wrote (``data/dataset``, ``models/seed<S>/<name>.pt``,
``models/seed<S>/offline/<name>.pt``, ``models/reference/<name>.pt``, ``data/conditions/<condition>``;
``--seed S``, default the first of ``train.seeds``). A missing dataset or checkpoint is an error that names the
command producing it; a condition's frames that are missing, or were made with other corruption or
stereo parameters than the params now hold, are made on the fly in a temporary folder.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Annotated, Any

import typer

from pipeline.display import print_metrics_table
from pipeline.options import DataDir, ParamsPath, SetOverrides, load, reports_errors, resolve_device
from pipeline.params import ParamsError
from pipeline.params.corruptions import CorruptionsParams
from pipeline.params.data import DataParams
from pipeline.params.evaluation import EvaluateParams
from pipeline.params.models import NetworkParams
from reliocc.engine.settings import TrainSettings
from reliocc.stereo.settings import StereoSettings

app = typer.Typer()


def known_models(p: Any) -> dict[str, str]:
    """{model name: kind} for every model a run can evaluate: online, reference, offline."""
    kinds = {name: "online" for name in p.models.online}
    kinds.update({name: "reference" for name in p.evaluate.references})
    kinds.update({name: "offline" for name in p.evaluate.calibrators})
    return kinds


def _stale(images: Path, p: Any, condition: str) -> bool:
    """True when ``images`` (a corrupted copy with its stereo depth) is missing or was made with other
    corruption or stereo parameters than ``p`` holds."""
    from dataclasses import asdict

    from corruptions.base import to_jsonable
    from reliocc.conditions.tree import STEREO_SETTINGS_FILE

    try:
        document = json.loads((images / "records.json").read_text())
        stereo = json.loads((images / STEREO_SETTINGS_FILE).read_text())
    except (OSError, json.JSONDecodeError):
        return True
    if document.get("condition") != condition or document.get("seed") != p.corruptions.seed or stereo != asdict(p.stereo):
        return True
    return document.get("severity_table") != to_jsonable(p.corruptions.condition(condition)[2])


def checkpoint_folder(models_dir: Path, kind: str, seed: int) -> Path:
    """Where a model of ``kind`` (online, offline, reference) of training seed ``seed`` is kept."""
    from reliocc.seeds import seed_folder

    if kind == "reference":
        return models_dir / "reference"
    return models_dir / seed_folder(seed) / ("offline" if kind == "offline" else "")


def _print_list(p: Any, models_dir: Path, seed: int) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    table = Table(title="models")
    for column in ("model", "kind", "artifact"):
        table.add_column(column)
    for name, kind in known_models(p).items():
        path = checkpoint_folder(models_dir, kind, seed) / f"{name}.pt"
        table.add_row(name, kind, f"{path} ({'present' if path.is_file() else 'missing'})")
    console.print(table)
    conditions = Table(title="conditions")
    conditions.add_column("condition")
    conditions.add_column("in evaluate.conditions")
    for name in p.corruptions.conditions():
        conditions.add_row(name, "yes" if name in p.evaluate.conditions else "no")
    console.print(conditions)


@app.command("run")
@reports_errors
def run(
    model: Annotated[str | None, typer.Option("--model", help="Model to evaluate (see --list).")] = None,
    corruption: Annotated[str, typer.Option("--corruption", help="clean, frame_drop, sunlight, fog or rain.")] = "clean",
    severity: Annotated[str | None, typer.Option("--severity", help="weak, strong, or a level you added.")] = None,
    list_: Annotated[bool, typer.Option("--list", help="Show the available models and conditions.")] = False,
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
    data: DataDir = Path("data/dataset"),
    models_dir: Annotated[Path, typer.Option("--models-dir", help="Checkpoints written by the pipeline.")] = Path("models"),
    conditions_dir: Annotated[Path, typer.Option("--conditions-dir", help="Each condition's val frames and stereo depth.")] = Path(
        "data/conditions"),
    out: Annotated[Path | None, typer.Option("--out", help="Metrics JSON (default runs/<model>/<condition>.json).")] = None,
    seed: Annotated[int | None, typer.Option("--seed", min=0, help="Training seed of the model (default: the first of train.seeds).")] = None,
) -> None:
    """Evaluate one model under one condition and print its metric table."""
    import corruptions
    from reliocc.atomic import write_json
    from reliocc.conditions.tree import write_condition
    from reliocc.data.dataset import open_split
    from reliocc.engine.evaluation import EvaluationSettings, evaluate_checkpoint
    from reliocc.outputs import check_output

    p = load(params, sets, device=str, data=DataParams, corruptions=CorruptionsParams, models=NetworkParams,
             evaluate=EvaluateParams, stereo=StereoSettings, train=TrainSettings)
    seed = p.train.seeds[0] if seed is None else seed
    if list_:
        _print_list(p, models_dir, seed)
        return
    if model is None:
        raise ParamsError("give --model NAME (or --list to see the models)")
    kinds = known_models(p)
    if model not in kinds:
        raise ParamsError(f"--model {model!r}: unknown model (known: {', '.join(kinds)})")
    if corruption == corruptions.CLEAN and severity:
        raise ParamsError("--severity is not used with --corruption clean")
    condition = corruptions.condition_name(corruption, p.corruptions.severity(corruption, severity)[0])
    if condition not in p.corruptions.conditions():
        raise ParamsError(f"condition {condition!r} is not defined in corruptions (known: {', '.join(p.corruptions.conditions())})")
    if not (data / "manifest.json").is_file():
        raise ParamsError(f"{data}: no dataset; run `dvc repro data` (or `reliocc data prepare --out {data}`)")
    kind = kinds[model]
    base = p.evaluate.calibration_base if kind == "offline" else model
    checkpoint = checkpoint_folder(models_dir, "reference" if kind == "reference" else "online", seed) / f"{base}.pt"
    if not checkpoint.is_file():
        stage = f"reference@{base}" if kind == "reference" else f"train@{base}-{seed}"
        raise ParamsError(f"{checkpoint}: missing; run `dvc repro {stage}` (or `reliocc train --model {base} --seed {seed}`)")
    calibrators = {model: checkpoint_folder(models_dir, "offline", seed) / f"{model}.pt"} if kind == "offline" else {}
    if kind == "offline" and not calibrators[model].is_file():
        raise ParamsError(f"{calibrators[model]}: missing; run `dvc repro calibrate@{seed}`")
    out = out or Path("runs") / model / f"{condition}.json"
    check_output(out, inputs=[data, models_dir, conditions_dir], folder=False)
    e = p.evaluate
    settings = EvaluationSettings(batch_size=e.batch_size, workers=e.workers, ece_bins=e.metrics.ece_bins,
                                  prr_bins=e.metrics.prr_bins, save_samples=0, seed=seed)
    with tempfile.TemporaryDirectory(prefix="reliocc-run-") as scratch:
        images = stereo = conditions_dir / condition
        if _stale(images, p, condition):
            images = stereo = Path(scratch) / condition
            typer.echo(f"making the val frames of {condition} (and their stereo depth) in a temporary folder ...")
            name, severity_name, table = p.corruptions.condition(condition)
            write_condition(data, images, corruption=name, severity_name=severity_name, severity=table,
                            seed=p.corruptions.seed, window=p.data.window, stereo=p.stereo, backend=p.corruptions.backend)
        dataset, fingerprint = open_split(data, "val", window=p.data.window, image_size=p.data.image_size,
                                          grid_downsample=p.data.grid_downsample, image_root=images, stereo_root=stereo)
        result = evaluate_checkpoint(
            checkpoint, dataset, name=base, architecture=None if kind == "reference" else p.models.architecture,
            method=p.models.method(base), fingerprint=fingerprint, condition=condition,
            settings=settings, device=resolve_device(p.device), calibrators=calibrators, images=images,
        )
    document = result.documents[model]
    write_json(out, document)
    print_metrics_table({model: document["metrics"]}, f"condition: {condition}")
    typer.echo(f"-> {out}")
