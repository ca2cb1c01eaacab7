"""``reliocc run``: evaluate one model under one condition outside DVC, re-using the pipeline's artifacts.

    reliocc run --model reliocc --corruption fog --severity strong [--out runs/reliocc/fog-strong.json]
    reliocc run --model temps --corruption clean
    reliocc run --list

It reads what ``dvc repro`` wrote (``data/dataset``, ``models/<name>.pt``, ``models/offline/<name>.pt``,
``data/corrupted/<condition>``). A missing dataset or checkpoint is an error that names the
command producing it; corrupted frames that are missing, or were made with other corruption
parameters than the params now hold, are made on the fly in a temporary folder.
"""

from __future__ import annotations

import json
import tempfile
from pathlib import Path
from typing import Annotated, Any

import typer

from pipeline.options import ParamsPath, SetOverrides, load, reports_errors
from pipeline.params import Params, ParamsError
from pipeline.params.evaluation import CLEAN


def condition_of(corruption: str, severity: str | None) -> str:
    """``fog`` + ``strong`` -> ``fog-strong``; ``clean`` -> ``clean``."""
    if corruption == CLEAN:
        if severity not in (None, ""):
            raise ParamsError("--severity is not used with --corruption clean")
        return CLEAN
    if not severity:
        raise ParamsError(f"--corruption {corruption} needs --severity (e.g. weak or strong)")
    return f"{corruption}-{severity}"


def known_models(p: Params) -> dict[str, str]:
    """{model name: kind} for every model a run can evaluate."""
    kinds = {name: "online" for name in p.models.online}
    kinds.update({name: "reference" for name in p.evaluate.references})
    kinds.update({name: "offline" for name in p.evaluate.calibrators})
    return kinds


def known_conditions(p: Params) -> list[str]:
    """``clean`` plus every ``<corruption>-<severity>`` the corruptions section defines."""
    return p.corruptions.conditions()


def _stale(images: Path, p: Params, condition: str) -> bool:
    """True when ``images`` (a corrupted copy) is missing or was made with other parameters than ``p`` holds."""
    from corruptions.base import to_jsonable

    try:
        document = json.loads((images / "records.json").read_text())
    except (OSError, json.JSONDecodeError):
        return True
    if document.get("condition") != condition or document.get("seed") != p.corruptions.seed:
        return True
    if condition == CLEAN:
        return False
    corruption, _, severity = condition.rpartition("-")
    return document.get("severity_table") != to_jsonable(p.corruptions.severity(corruption, severity))


def _print_list(p: Params, models_dir: Path) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    table = Table(title="models")
    table.add_column("model")
    table.add_column("kind")
    table.add_column("artifact")
    for name, kind in known_models(p).items():
        path = models_dir / "offline" / f"{name}.pt" if kind == "offline" else models_dir / f"{name}.pt"
        table.add_row(name, kind, f"{path} ({'present' if path.is_file() else 'missing'})")
    console.print(table)
    conditions = Table(title="conditions")
    conditions.add_column("condition")
    conditions.add_column("in evaluate.conditions")
    for name in known_conditions(p):
        conditions.add_row(name, "yes" if name in p.evaluate.conditions else "no")
    console.print(conditions)


def register(app: typer.Typer) -> None:
    """Add the ``run`` command to the root app."""

    @app.command("run")
    @reports_errors
    def run(
        model: Annotated[str | None, typer.Option("--model", help="Model to evaluate (see --list).")] = None,
        corruption: Annotated[str, typer.Option("--corruption", help="clean, frame_drop, sunlight, fog or rain.")] = CLEAN,
        severity: Annotated[str | None, typer.Option("--severity", help="weak, strong, or a level you added.")] = None,
        list_: Annotated[bool, typer.Option("--list", help="Show the available models and conditions.")] = False,
        params: ParamsPath = Path("params.yaml"),
        sets: SetOverrides = None,
        data: Annotated[Path, typer.Option("--data", help="Dataset folder written by `dvc repro data`.")] = Path("data/dataset"),
        models_dir: Annotated[Path, typer.Option("--models-dir", help="Checkpoints written by the pipeline.")] = Path("models"),
        corrupted_dir: Annotated[Path, typer.Option("--corrupted-dir", help="Corrupted val copies.")] = Path("data/corrupted"),
        out: Annotated[Path | None, typer.Option("--out", help="Metrics JSON (default runs/<model>/<condition>.json).")] = None,
    ) -> None:
        """Evaluate one model under one condition and print its metric table."""
        p = load(params, sets)
        if list_:
            _print_list(p, models_dir)
            return
        if model is None:
            raise ParamsError("give --model NAME (or --list to see the models)")
        kinds = known_models(p)
        if model not in kinds:
            raise ParamsError(f"--model {model!r}: unknown model (known: {', '.join(kinds)})")
        condition = condition_of(corruption, severity)
        if condition not in known_conditions(p):
            raise ParamsError(f"condition {condition!r} is not defined in corruptions (known: {', '.join(known_conditions(p))})")
        if not (data / "manifest.json").is_file():
            raise ParamsError(f"{data}: no dataset; run `dvc repro data` (or `reliocc data prepare --out {data}`)")
        kind = kinds[model]
        base = model if kind != "offline" else "baseline"
        checkpoint = models_dir / f"{base}.pt"
        stage = "reference" if kind == "reference" else "train"
        if not checkpoint.is_file():
            raise ParamsError(f"{checkpoint}: missing; run `dvc repro {stage}@{base}` (or `reliocc train --model {base}`)")
        calibrator = models_dir / "offline" / f"{model}.pt"
        if kind == "offline" and not calibrator.is_file():
            raise ParamsError(f"{calibrator}: missing; run `dvc repro calibrate@{model}`")
        out = out or Path("runs") / model / f"{condition}.json"
        images = corrupted_dir / condition
        with tempfile.TemporaryDirectory(prefix="reliocc-run-") as scratch:
            if _stale(images, p, condition):
                from pipeline.corrupt import corrupt_dataset

                images = Path(scratch) / condition
                typer.echo(f"corrupting the val frames for {condition} into a temporary folder ...")
                corrupt_dataset(p, condition=condition, data=data, out=images)
            document = _evaluate(p, model=model, kind=kind, checkpoint=checkpoint, calibrator=calibrator, data=data,
                                 images=images, condition=condition)
        from pipeline.evaluate_model import print_table
        from reliocc.atomic import write_json

        write_json(out, document)
        print_table({model: document["metrics"]}, condition)
        typer.echo(f"-> {out}")


def _evaluate(p: Params, *, model: str, kind: str, checkpoint: Path, calibrator: Path, data: Path, images: Path,
              condition: str) -> dict[str, Any]:
    """The per-run document of one (model, condition): offline methods run on the frozen baseline."""
    from pipeline.evaluate_model import run_heads

    base = "baseline" if kind == "offline" else model
    calibrators = {model: calibrator} if kind == "offline" else None
    documents, _, _ = run_heads(p, model=base, checkpoint=checkpoint, data=data, images=images, condition=condition,
                                calibrator_paths=calibrators)
    return documents[model]
