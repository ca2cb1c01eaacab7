"""``reliocc report``: rebuild ``reports/`` (README.md, summary.json, figures/) from the files on disk."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from pipeline.options import ParamsPath, SetOverrides, TIMINGS_DIR, load, reports_errors
from pipeline.params import params_hash
from pipeline.params.evaluation import EvaluateParams, ReportParams

app = typer.Typer()

MetricsDir = Annotated[Path, typer.Option("--metrics", help="Per-run metrics: METRICS/<condition>/<model>.json.")]
TrainLogsDir = Annotated[Path, typer.Option("--train-logs", help="Training logs: TRAIN_LOGS/<model>.csv.")]
CalibrationLogsDir = Annotated[Path, typer.Option("--calibration-logs", help="Fitting curves: DIR/<method>.csv.")]
StereoDiagnostics = Annotated[Path, typer.Option("--stereo", help="Stereo diagnostics: DIR/<condition>.json.")]
SamplesDir = Annotated[Path, typer.Option("--samples", help="Saved val samples: SAMPLES/<condition>/<model>.npz.")]
PreviewPng = Annotated[Path | None, typer.Option("--preview", help="Corruption preview PNG to copy into the report.")]
DataDirOption = Annotated[Path | None, typer.Option("--data", help="Dataset folder (or its manifest.json), for its hash.")]
NotesFile = Annotated[Path | None, typer.Option("--notes", help="Markdown with a human-written reading, included verbatim.")]
TimingsDir = Annotated[Path, typer.Option("--timings", help="Stage timings (untracked), shown when present.")]
OutDir = Annotated[Path, typer.Option("--out", help="Report folder: README.md, summary.json, figures/.")]


@app.command("report")
@reports_errors
def report(
    params: ParamsPath = Path("params.yaml"),
    sets: SetOverrides = None,
    metrics: MetricsDir = Path("reports/metrics"),
    train_logs: TrainLogsDir = Path("reports/train"),
    calibration_logs: CalibrationLogsDir = Path("reports/calibration"),
    stereo: StereoDiagnostics = Path("reports/stereo"),
    samples: SamplesDir = Path("artifacts/samples"),
    preview: PreviewPng = None,
    data: DataDirOption = None,
    notes: NotesFile = None,
    timings: TimingsDir = TIMINGS_DIR,
    out: OutDir = Path("reports"),
) -> None:
    """Rebuild the report from the metrics, training logs and samples on disk (missing files are listed)."""
    from reliocc.report.build import ReportSettings, ReportSources, build_report

    cfg = load(params, sets, evaluate=EvaluateParams, report=ReportParams)
    settings = ReportSettings(
        figure_dpi=cfg.report.figure_dpi,
        accuracy_tolerance=cfg.report.accuracy_tolerance_pp / 100.0,
        reliability_margin=cfg.report.reliability_margin_pp / 100.0,
        map_samples=cfg.report.map_samples,
        map_condition=cfg.report.map_condition,
        online_models=tuple(cfg.evaluate.models),
        offline_methods=tuple(cfg.evaluate.calibrators),
        references=tuple(cfg.evaluate.references),
        conditions=tuple(cfg.evaluate.conditions),
    )
    sources = ReportSources(metrics=metrics, train=train_logs, samples=samples, preview=preview, data=data, notes=notes,
                            timings=timings, calibration=calibration_logs, stereo=stereo)
    result = build_report(sources, settings, out, repo=Path.cwd(), params_hash=params_hash(cfg), params_path=str(params))
    typer.echo(f"report: {result.num_runs} metrics files -> {result.readme}, {result.summary}, {len(result.figures)} figures")
    if result.missing:
        typer.echo(f"report: {len(result.missing)} expected inputs missing (listed in {result.readme})")
