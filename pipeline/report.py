"""``reliocc report``: rebuild ``reports/`` (README.md, summary.json, figures/) from the files on disk."""

from __future__ import annotations

import os
import sys
from pathlib import Path
from typing import Annotated

BLAS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
if "numpy" not in sys.modules:  # before numpy loads OpenBLAS (the params import it): the bootstrap's matrix
    for _key in BLAS_THREADS:  # products are small, so more BLAS threads only wait for busy cores (3x slower)
        os.environ.setdefault(_key, "1")

import typer  # noqa: E402

from pipeline.options import ParamsPath, SetOverrides, TIMINGS_DIR, load, reports_errors  # noqa: E402
from pipeline.params import ParamsError, params_hash, read_tree  # noqa: E402
from pipeline.params.evaluation import EvaluateParams, ReportParams, extra_seeds  # noqa: E402

app = typer.Typer()
DEFAULT_SEEDS = (0,)


def training_seeds(params: Path, sets: list[str] | None) -> tuple[int, ...]:
    """``train.seeds`` of the params file (the seeds every network and calibrator is trained with), read from the
    raw tree so that the report imports no training code; ``(0,)`` when the key is absent."""
    seeds = (read_tree(params, sets or []).get("train") or {}).get("seeds", list(DEFAULT_SEEDS))
    if (not isinstance(seeds, list) or not seeds or len(set(map(repr, seeds))) != len(seeds)
            or not all(isinstance(k, int) and not isinstance(k, bool) and k >= 0 for k in seeds)):
        raise ParamsError(f"{params}: train.seeds: expected a list of distinct non-negative integers, got {seeds!r}")
    return tuple(sorted(seeds))


def seed_design(params: Path, sets: list[str] | None) -> tuple[tuple[int, ...], tuple[int, ...], tuple[str, ...]]:
    """(``train.seeds``, ``train.extra_seeds.seeds``, ``train.extra_seeds.models``) of the params file, from the raw
    tree (no training code imported); ParamsError for a bad value."""
    try:
        extra, models = extra_seeds(read_tree(params, sets or []), str(params))
    except ValueError as exc:
        raise ParamsError(str(exc)) from None
    return training_seeds(params, sets), extra, models

MetricsDir = Annotated[Path, typer.Option("--metrics", help="Per-run metrics: METRICS/<condition>/<model>.json.")]
TrainLogsDir = Annotated[Path, typer.Option("--train-logs", help="Training logs: TRAIN_LOGS/<model>.csv.")]
CalibrationLogsDir = Annotated[Path, typer.Option("--calibration-logs", help="Fitting curves: DIR/<method>.csv.")]
StereoDiagnostics = Annotated[Path, typer.Option("--stereo", help="Stereo diagnostics: DIR/<condition>.json.")]
SamplesDir = Annotated[Path, typer.Option("--samples", help="Saved val samples: SAMPLES/<condition>/seed<k>/<model>.npz.")]
StatesDir = Annotated[Path, typer.Option("--states", help="Per-scan metric tallies: DIR/<condition>/seed<k>/<model>.npz.")]
ExternalDir = Annotated[Path, typer.Option("--external", help="External models: DIR/<condition>/<name>.json and .npz.")]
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
    states: StatesDir = Path("artifacts/states"),
    external: ExternalDir = Path("reports/external"),
    preview: PreviewPng = None,
    data: DataDirOption = None,
    notes: NotesFile = None,
    timings: TimingsDir = TIMINGS_DIR,
    out: OutDir = Path("reports"),
) -> None:
    """Rebuild the report from the metrics, training logs and samples on disk (missing files are listed)."""
    from reliocc.report.build import ReportSettings, ReportSources, build_report
    from reliocc.report.families import FamilySettings, Margin
    from reliocc.report.intervals import IntervalSettings

    cfg = load(params, sets, evaluate=EvaluateParams, report=ReportParams)
    seeds, extra, extra_models = seed_design(params, sets)
    families = FamilySettings(secondary=tuple(cfg.report.families.secondary),
                              margins={k: Margin(margin=m.margin, scale=m.scale)
                                       for k, m in sorted(cfg.report.non_inferiority.items())})
    settings = ReportSettings(
        figure_dpi=cfg.report.figure_dpi,
        intervals=IntervalSettings(level=cfg.report.intervals.level),
        families=families,
        seeds=seeds,
        extra_seeds=extra,
        extra_seed_models=extra_models,
        attribution_models=tuple(cfg.report.attribution.models),
        attribution_conditions=tuple(cfg.report.attribution.conditions),
        map_samples=cfg.report.map_samples,
        map_condition=cfg.report.map_condition,
        online_models=tuple(cfg.evaluate.models),
        offline_methods=tuple(cfg.evaluate.calibrators),
        references=tuple(cfg.evaluate.references),
        external_models=tuple(e.name for e in cfg.evaluate.external),
        conditions=tuple(cfg.evaluate.conditions),
        lidar_models=tuple(cfg.evaluate.lidar),
    )
    sources = ReportSources(metrics=metrics, train=train_logs, samples=samples, preview=preview, data=data, notes=notes,
                            timings=timings, calibration=calibration_logs, stereo=stereo, states=states, external=external)
    result = build_report(sources, settings, out, repo=Path.cwd(), params_hash=params_hash(cfg), params_path=str(params))
    typer.echo(f"report: {result.num_runs} metrics files -> {result.readme}, {result.summary}, {len(result.figures)} figures")
    if result.missing:
        typer.echo(f"report: {len(result.missing)} expected inputs missing (listed in {result.readme})")
