"""``reliocc evaluate external``: an external model of ``evaluate.external`` under one condition (the ``external@`` stage).

    reliocc evaluate external --model foreign --condition fog-strong

A ``command`` model is run on the condition's frames (``data/conditions/<K>``, a SemanticKITTI root of
both cameras with ``calib.txt`` and ``poses.txt``), writing its official-format predictions into
``artifacts/predictions/<name>/<K>`` (atomically: the folder appears only when the command succeeded);
a ``model`` (``module:factory``) runs in this process on the same frames. The predictions are scored
exactly as the built-in models (the val labels at the model grid, the same metrics and per-scan
states), into ``reports/external/<K>/<name>.json`` and ``.npz`` (``reliocc.layout``).
"""

from __future__ import annotations

import time
from pathlib import Path
from typing import Annotated

import typer

from pipeline.display import print_metrics_table
from pipeline.options import ParamsPath, SetOverrides, load, record_timing, reports_errors, resolve_device
from pipeline.params import ParamsError
from pipeline.params.data import DataParams
from pipeline.params.evaluation import EvaluateParams

app = typer.Typer()


@app.command("external")
@reports_errors
def external_command(
    model: Annotated[str, typer.Option("--model", help="A name of evaluate.external.")],
    condition: Annotated[str, typer.Option("--condition", help="A condition of evaluate.conditions.")],
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
) -> None:
    """Run (or call) one external model under one condition and score its predictions like the built-in models."""
    import torch
    from torch.utils.data import DataLoader

    from reliocc.atomic import atomic_dir, write_json
    from reliocc.data.dataset import collate_samples, open_split
    from reliocc.data.manifest import resolve_tree, splits_for
    from reliocc.engine.external import command_line, evaluate_prediction_tree, evaluate_predictor, run_command
    from reliocc.layout import Layout
    from reliocc.metrics.scan_states import write_states
    from reliocc.outputs import check_output

    p = load(params, sets, device=str, data=DataParams, evaluate=EvaluateParams)
    e, layout = p.evaluate, Layout()
    entry = e.external_model(model)
    if condition not in e.conditions:
        raise ParamsError(f"--condition {condition!r} is not in evaluate.conditions ({', '.join(e.conditions)})")
    frames = layout.condition(condition)
    if not frames.is_dir():
        raise ParamsError(f"{frames}: missing; run `dvc repro {layout.condition_stage(condition)}` first")
    metrics_out, states_out = layout.external_result(model, condition), layout.external_result(model, condition, ".npz")
    for target in (metrics_out, states_out):
        check_output(target, inputs=[layout.dataset, frames], folder=False)
    torch.set_num_threads(e.threads)
    dataset, fingerprint = open_split(layout.dataset, "val", **p.data.sample_args(), image_root=frames, stereo_root=frames)
    grid = dataset.model_grid
    settings = e.evaluation_settings(0, states=True, samples=False)
    start = time.perf_counter()
    predictions = layout.external_predictions(model, condition)
    check_output(predictions, inputs=[layout.dataset, frames], folder=True)
    if entry.command is not None:
        root, manifest = resolve_tree(layout.dataset)
        sequences = splits_for(root, manifest, "val")
        with atomic_dir(predictions) as tmp:
            run_command(command_line(entry.command, dataset=frames.resolve(), predictions=tmp.resolve(), condition=condition,
                                     sequences=sequences, grid=grid.shape), cwd=Path.cwd())
        labelled: dict[str, list[int]] = {}
        for sequence, frame in dataset.items:
            labelled.setdefault(sequence, []).append(frame)
        result = evaluate_prediction_tree(predictions, labelled, dataset.labels, name=model, condition=condition,
                                          grid=grid, settings=settings, data_fingerprint=fingerprint)
    else:
        with atomic_dir(predictions) as tmp:  # an in-process model writes no files: the folder says so
            write_json(tmp / "predictor.json", {"model": entry.model, "condition": condition})
        loader = DataLoader(dataset, batch_size=e.batch_size, shuffle=False, collate_fn=collate_samples,
                            num_workers=e.workers)
        result = evaluate_predictor(entry.model, loader, name=model, condition=condition, grid=grid,
                                    settings=settings, data_fingerprint=fingerprint, device=resolve_device(p.device))
    if result.states is not None:
        write_states(states_out, result.states)
    write_json(metrics_out, result.document)  # last: a document means its states are there
    wall = time.perf_counter() - start
    record_timing("external", f"{model}-{condition}", wall, scans=result.document["run"]["num_samples"])
    print_metrics_table({model: result.document["metrics"]}, f"condition: {condition} (external)")
    typer.echo(f"{model}: {result.document['run']['num_samples']} scans of {condition} in {wall:.1f} s -> {metrics_out}")
