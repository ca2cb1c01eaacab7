"""``reliocc evaluate model`` (and its alias ``reliocc run``): one model under one condition, outside DVC.

    reliocc evaluate model --model reliocc --condition fog-strong [--seed 0] [--out runs/reliocc/fog-strong.json]
    reliocc run --model temps --condition clean                      # the same command
    reliocc evaluate model --model baseline --checkpoint my.pt --calibrator temps=my_temps.pt --out m.json
    reliocc run --list

By default everything comes from where ``dvc repro`` puts it (``reliocc.layout``): the dataset, the
checkpoint of the model and seed (a calibrator's name evaluates it on its frozen calibration base),
and the condition's frames and stereo depth (``data/conditions/<K>``); frames that are missing, or
were made with other corruption or stereo parameters than the params now hold, are made on the fly
in a temporary folder. ``--checkpoint``, ``--calibrator NAME=PATH``, ``--images`` and ``--stereo``
replace any of them. A missing dataset or checkpoint is an error naming the stage that makes it.
The metrics JSON goes to ``--out`` (default ``runs/<model>/seed<S>/<condition>.json``); other heads
(``--calibrator``) go beside it as ``<out>/../../<head>/...``.
"""

from __future__ import annotations

import json
import tempfile
import time
from pathlib import Path
from typing import Annotated, Any

import typer

from pipeline.display import print_metrics_table
from pipeline.options import DataDir, ParamsPath, SetOverrides, StereoDir, load, record_timing, reports_errors, resolve_device
from pipeline.params import ParamsError
from pipeline.params.corruptions import CorruptionsParams
from pipeline.params.data import DataParams
from pipeline.params.evaluation import EvaluateParams
from pipeline.params.models import NetworkParams
from reliocc.engine.settings import TrainSettings
from reliocc.stereo.settings import StereoSettings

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
    """``<dir>/../NAME/<file>``: where head ``name``'s file goes beside the first head's ``path``."""
    return path.parent.parent / name / path.name


def known_models(p: Any) -> dict[str, str]:
    """{model name: kind} for every model one evaluation can run: online, reference, offline."""
    kinds = {name: "online" for name in p.models.online}
    kinds.update({name: "reference" for name in p.evaluate.references})
    kinds.update({name: "offline" for name in p.evaluate.calibrators})
    return kinds


def stale(images: Path, p: Any, condition: str) -> bool:
    """True when ``images`` (a condition's frames with their stereo depth) is missing or was made with other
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


def _print_list(p: Any, layout: Any, seed: int) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console()
    table = Table(title=f"models (training seed {seed})")
    for column in ("model", "kind", "artifact"):
        table.add_column(column)
    for name, kind in known_models(p).items():
        path = layout.calibrator(name, seed) if kind == "offline" else layout.checkpoint(name, None if kind == "reference" else seed)
        table.add_row(name, kind, f"{path} ({'present' if path.is_file() else 'missing'})")
    console.print(table)
    conditions = Table(title="conditions")
    conditions.add_column("condition")
    conditions.add_column("in evaluate.conditions")
    for name in p.corruptions.conditions():
        conditions.add_row(name, "yes" if name in p.evaluate.conditions else "no")
    console.print(conditions)


@app.command("model")
@reports_errors
def model_command(
    model: Annotated[str | None, typer.Option("--model", help="An online model, a reference or a calibrator (see --list).")] = None,
    condition: Annotated[str | None, typer.Option("--condition", help="clean or <corruption>-<severity> (default clean).")] = None,
    corruption: Annotated[str | None, typer.Option("--corruption", help="With --severity, instead of --condition.")] = None,
    severity: Annotated[str | None, typer.Option("--severity", help="With --corruption: weak, strong, or a level you added.")] = None,
    seed: Annotated[int | None, typer.Option("--seed", min=0, help="Training seed of the model (default: the first of train.seeds).")] = None,
    checkpoint: Annotated[Path | None, typer.Option("--checkpoint", help="The network (default: the pipeline's).")] = None,
    calibrator: Annotated[list[str] | None, typer.Option("--calibrator", help="NAME=PATH of an offline calibrator on the network (repeatable).")] = None,
    data: DataDir = Path("data/dataset"),
    images: Annotated[Path | None, typer.Option("--images", help="The condition's frames (default: the pipeline's, or made now).")] = None,
    stereo: StereoDir = None,
    split: Annotated[str, typer.Option("--split", help="Split to evaluate (val; calib for diagnostics).")] = "val",
    out: Annotated[Path | None, typer.Option("--out", help="Metrics JSON (default runs/<model>/seed<S>/<condition>.json).")] = None,
    samples_out: Annotated[Path | None, typer.Option("--samples-out", help="npz of a few val samples for figures.")] = None,
    list_: Annotated[bool, typer.Option("--list", help="Show the models and conditions, then stop.")] = False,
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
) -> None:
    """Evaluate one model (or calibrator) under one condition and write its metrics JSON."""
    import torch

    import corruptions
    from reliocc.conditions.tree import write_condition
    from reliocc.data.dataset import open_split
    from reliocc.engine.evaluation import evaluate_checkpoint
    from reliocc.engine.infer import save_samples_npz
    from reliocc.layout import Layout
    from reliocc.outputs import check_output
    from reliocc.seeds import seed_folder

    p = load(params, sets, device=str, data=DataParams, corruptions=CorruptionsParams, models=NetworkParams,
             evaluate=EvaluateParams, stereo=StereoSettings, train=TrainSettings)
    layout = Layout(dataset=data)
    seed = p.train.seeds[0] if seed is None else seed
    if list_:
        _print_list(p, layout, seed)
        return
    if model is None:
        raise ParamsError("give --model NAME (or --list to see the models)")
    calibrators = parse_calibrators(calibrator)
    kinds = known_models(p)
    if model not in kinds:
        raise ParamsError(f"--model {model!r}: unknown model (known: {', '.join(kinds)})")
    if condition is not None and (corruption is not None or severity is not None):
        raise ParamsError("give --condition, or --corruption with --severity, not both")
    if corruption is not None:
        if corruption == corruptions.CLEAN and severity:
            raise ParamsError("--severity is not used with --corruption clean")
        condition = corruptions.condition_name(corruption, p.corruptions.severity(corruption, severity)[0])
    condition = condition or corruptions.CLEAN
    if condition not in p.corruptions.conditions():
        raise ParamsError(f"condition {condition!r} is not defined in corruptions (known: {', '.join(p.corruptions.conditions())})")
    if not (data / "manifest.json").is_file():
        raise ParamsError(f"{data}: no dataset; run `dvc repro data` (or `reliocc data prepare --out {data}`)")
    kind = kinds[model]
    base = p.evaluate.calibration_base if kind == "offline" else model
    net_seed = None if kind == "reference" else seed
    if checkpoint is None:
        checkpoint = layout.checkpoint(base, net_seed)
        if not checkpoint.is_file():
            raise ParamsError(f"{checkpoint}: missing; run `dvc repro {layout.checkpoint_stage(base, net_seed, seed not in p.train.seeds)}` "
                              f"(or `reliocc train --model {base} --seed {seed}`)")
    if kind == "offline" and model not in calibrators:
        calibrators[model] = layout.calibrator(model, seed)
        if not calibrators[model].is_file():
            raise ParamsError(f"{calibrators[model]}: missing; run `dvc repro {layout.calibrator_stage(seed)}`")
    heads = ([] if kind == "offline" and base not in calibrators else [base]) + list(calibrators)
    out = out or Path("runs") / model / seed_folder(seed) / f"{condition}.json"
    first = model if kind == "offline" else base
    for head in heads:
        for target in (out, samples_out):
            if target is not None:
                check_output(target if head == first else sibling(target, head),
                             inputs=[data, stereo, images, checkpoint, *calibrators.values()], folder=False)
    torch.set_num_threads(p.evaluate.threads)
    method = p.models.method(base)
    start = time.perf_counter()
    with tempfile.TemporaryDirectory(prefix="reliocc-evaluate-") as scratch:
        if images is None and stereo is None:
            images = stereo = layout.condition(condition)
            if stale(images, p, condition):
                images = stereo = Path(scratch) / condition
                typer.echo(f"making the val frames of {condition} (and their stereo depth) in a temporary folder ...")
                name, severity_name, table = p.corruptions.condition(condition)
                write_condition(data, images, corruption=name, severity_name=severity_name, severity=table,
                                seed=p.corruptions.seed, window=p.data.window, stereo=p.stereo, backend=p.corruptions.backend)
        dataset, fingerprint = open_split(data, split, **p.data.sample_args(), image_root=images, stereo_root=stereo)
        result = evaluate_checkpoint(
            checkpoint, dataset, name=base, architecture=None if method.reference else p.models.architecture,
            method=method, fingerprint=fingerprint, condition=condition, settings=p.evaluate.evaluation_settings(seed),
            device=resolve_device(p.device), calibrators=calibrators, with_samples=samples_out is not None, split=split,
            images=images,
        )
    wall = time.perf_counter() - start
    from reliocc.atomic import write_json

    for head in heads:
        write_json(out if head == first else sibling(out, head), result.documents[head])
        if samples_out is not None and head in result.samples:
            save_samples_npz(samples_out if head == first else sibling(samples_out, head), result.samples[head])
    record_timing("evaluate", f"{model}-{condition}", wall, scans=result.num_samples)
    print_metrics_table({h: result.documents[h]["metrics"] for h in heads}, f"condition: {condition}")
    typer.echo(f"{result.num_samples} scans in {wall:.1f} s ({wall / result.num_samples:.3f} s/scan) -> {out}")
