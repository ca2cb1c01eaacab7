"""``reliocc report``: rebuild ``reports/`` (README.md, summary.json, figures/) from the files on disk."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from pipeline.options import ParamsPath, SetOverrides, load, reports_errors
from pipeline.params import params_hash

MetricsDir = Annotated[Path, typer.Option("--metrics", help="Per-run metrics: METRICS/<model>/<condition>.json.")]
TrainLogsDir = Annotated[Path, typer.Option("--train-logs", help="Training logs: TRAIN_LOGS/<model>.csv.")]
SamplesDir = Annotated[Path, typer.Option("--samples", help="Saved val samples: SAMPLES/<model>/<condition>.npz.")]
PreviewPng = Annotated[Path | None, typer.Option("--preview", help="Corruption preview PNG to copy into the report.")]
DataDir = Annotated[Path | None, typer.Option("--data", help="Dataset folder (or its manifest.json), for its hash.")]
NotesFile = Annotated[
    Path | None, typer.Option("--notes", help="Markdown with a human-written reading, included verbatim.")
]
OutDir = Annotated[Path, typer.Option("--out", help="Report folder: README.md, summary.json, figures/.")]


def register(app: typer.Typer) -> None:
    """Add the ``report`` command to the root app."""
    app.command("report")(report)


@reports_errors
def report(
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
    metrics: MetricsDir = Path("reports/metrics"),
    train_logs: TrainLogsDir = Path("reports/train"),
    samples: SamplesDir = Path("artifacts/samples"),
    preview: PreviewPng = None,
    data: DataDir = None,
    notes: NotesFile = None,
    out: OutDir = Path("reports"),
) -> None:
    """Rebuild the report from the metrics, training logs and samples on disk (missing files are listed)."""
    from reliocc.report import ReportSettings, ReportSources, build_report

    cfg = load(params, sets)
    settings = ReportSettings(
        figure_dpi=cfg.report.figure_dpi,
        accuracy_tolerance=cfg.report.accuracy_tolerance_pp / 100.0,
        reliability_margin=cfg.report.reliability_margin_pp / 100.0,
        map_samples=cfg.report.map_samples,
        map_condition=cfg.report.map_condition,
        expected_models=(*cfg.evaluate.models, *cfg.evaluate.calibrators),
        expected_references=tuple(cfg.evaluate.references),
        expected_conditions=tuple(cfg.evaluate.conditions),
    )
    sources = ReportSources(
        metrics=metrics, train=train_logs, samples=samples, preview=preview, data=data, notes=notes
    )
    result = build_report(
        sources, settings, out, repo=Path.cwd(), params_hash=params_hash(cfg), params_path=str(params)
    )
    typer.echo(
        f"report: {result.num_runs} metrics files -> {result.readme}, {result.summary}, "
        f"{len(result.figures)} figures"
    )
    if result.missing:
        typer.echo(f"report: {len(result.missing)} expected inputs missing (listed in {result.readme})")
