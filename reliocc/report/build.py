"""Build the whole report from the files on disk: figures, ``summary.json``, ``README.md``.

Outputs appear atomically: the figures folder is replaced as a whole, then the summary, then
the README; an error leaves the previous report in place. Absent inputs are listed, never fatal;
a file that does not parse raises ``DataFormatError`` naming it.
"""

from __future__ import annotations

import re
import shutil
from dataclasses import dataclass, field
from pathlib import Path

from reliocc.atomic import atomic_dir, atomic_file, write_json
from reliocc.errors import DataFormatError
from reliocc.report.calibrator_spread import calibrator_spread, spread_table
from reliocc.report.catalog import BASELINE, CLEAN, PROPOSED, Roles
from reliocc.report.figures.calibration import rejection_figure, reliability_figure
from reliocc.report.figures.maps import error_uncertainty_figure
from reliocc.report.figures.robustness import robustness_figure
from reliocc.report.figures.training import training_figure
from reliocc.report.headline import headline_files
from reliocc.report.inputs import ReportInputs, check_one_run, gather_inputs, read_samples
from reliocc.report.families import FamilySettings
from reliocc.report.intervals import IntervalSettings, Stats
from reliocc.report.lidar_table import lidar_table, lidar_table_markdown
from reliocc.report.provenance import collect_provenance, data_manifest
from reliocc.report.readme import ReadmeContent, render_readme
from reliocc.report.reading import honest_reading
from reliocc.report.seeds import SeedPlan
from reliocc.seeds import seed_folder
from reliocc.report.summary import build_summary, standard_comparisons
from reliocc.report.verdicts import BootstrapJudge
from reliocc.layout import ATTRIBUTION_VARIANTS, variant_name

PNG_SIGNATURE = b"\x89PNG\r\n\x1a\n"
HEADLINE_DIR = "headline"
"""``<out>/headline/<condition>/<head>.json``: the metrics files DVC shows (``reliocc.report.headline``)."""
MAP_MODELS = (BASELINE, PROPOSED)


@dataclass(frozen=True, slots=True, kw_only=True)
class ReportSettings:
    """Values from the ``report`` params section and what was meant to run (``train.seeds``: ``seeds``)."""

    figure_dpi: int
    map_samples: int
    map_condition: str
    intervals: IntervalSettings = field(default_factory=IntervalSettings)
    families: FamilySettings = field(default_factory=FamilySettings)
    seeds: tuple[int, ...] = (0,)  # training seeds of every network and calibrator (train.seeds)
    extra_seeds: tuple[int, ...] = ()  # train.extra_seeds.seeds, on top of ``seeds`` for ``extra_seed_models``
    extra_seed_models: tuple[str, ...] = ()
    attribution_models: tuple[str, ...] = ()  # report.attribution.models: evaluated on the attribution variants
    attribution_conditions: tuple[str, ...] = ()  # the conditions of report.attribution.severity
    online_models: tuple[str, ...] = ()  # trained networks, run under every condition (each has a training log)
    offline_methods: tuple[str, ...] = ()  # calibrators on the frozen network, run under every condition
    references: tuple[str, ...] = ()  # trivial predictors, run on clean only
    external_models: tuple[str, ...] = ()  # evaluate.external: other codebases' models, run under every condition
    conditions: tuple[str, ...] = ()
    lidar_models: tuple[str, ...] = ()  # LiDAR references (evaluate.lidar), clean only: Table 1 beside the baseline

    @property
    def roles(self) -> Roles:
        return Roles(online=self.online_models, offline=self.offline_methods, references=self.references,
                     external=self.external_models)

    @property
    def plan(self) -> SeedPlan:
        return SeedPlan(seeds=tuple(sorted(self.seeds or (0,))), extra=tuple(sorted(self.extra_seeds)),
                        extra_models=self.extra_seed_models)


@dataclass(frozen=True, slots=True, kw_only=True)
class ReportSources:
    """Where the inputs are; ``preview``, ``data`` and ``notes`` are optional."""

    metrics: Path
    train: Path
    samples: Path
    preview: Path | None = None
    data: Path | None = None
    notes: Path | None = None
    timings: Path | None = None  # untracked stage timings (logs/timings), shown in the provenance when present
    calibration: Path | None = None  # the offline calibrators' fitting curves (reports/calibration/<method>.csv)
    stereo: Path | None = None  # stereo diagnostics per condition (reports/stereo/<condition>.json)
    states: Path | None = None  # every val scan's tallies (artifacts/states/<condition>/seed<k>/<model>.npz)
    external: Path | None = None  # external models' metrics and states (reports/external/<condition>/<name>.json, .npz)


@dataclass(frozen=True, slots=True, kw_only=True)
class ReportResult:
    """What was written and what was missing."""

    readme: Path
    summary: Path
    figures: list[Path]
    missing: list[str]
    num_runs: int
    reading: dict = field(default_factory=dict)


def _expected_file(root: Path, condition: str, model: str, seed: int | None, suffix: str) -> str:
    folder = root / condition if seed is None else root / condition / seed_folder(seed)
    return f"`{folder / (model + suffix)}`"


def find_missing(inputs: ReportInputs, sources: ReportSources, settings: ReportSettings) -> list[str]:
    """Human-readable list of the expected inputs that are absent (in a stable order): every seed's metrics and
    states files of every network and calibrator under every condition, the references' clean ones, the first
    seed's training logs and map samples, the stereo diagnostics, the preview."""
    missing = []
    if not sources.metrics.is_dir():
        missing.append(f"metrics folder `{sources.metrics}`")
    if sources.states is not None and not sources.states.is_dir():
        missing.append(f"states folder `{sources.states}` (no intervals)")
    plan, first = settings.plan, (settings.seeds or (0,))[0]
    expected = [(m, settings.conditions, plan.of(m)) for m in (*settings.online_models, *settings.offline_methods)]
    expected += [(m, (CLEAN,), (None,)) for m in settings.references]
    variants = tuple(variant_name(c, v) for c in settings.attribution_conditions for v in ATTRIBUTION_VARIANTS)
    expected += [(m, variants, plan.of(m)) for m in settings.attribution_models]
    for model, conditions, model_seeds in expected:
        for condition in conditions:
            found = inputs.seed_runs.get((model, condition), {})
            states = inputs.state_paths.get((model, condition), {})
            for seed in model_seeds:
                if seed not in found:
                    missing.append(_expected_file(sources.metrics, condition, model, seed, ".json"))
                elif sources.states is not None and sources.states.is_dir() and seed not in states:
                    missing.append(_expected_file(sources.states, condition, model, seed, ".npz"))
        if model in settings.online_models and model not in inputs.train_logs:
            missing.append(f"`{sources.train / seed_folder(first) / (model + '.csv')}`")
    for model in settings.external_models:
        root = sources.external or Path("reports/external")
        for condition in settings.conditions:
            if (model, condition) not in inputs.seed_runs:
                missing.append(_expected_file(root, condition, model, None, ".json"))
            elif not inputs.state_paths.get((model, condition)):
                missing.append(_expected_file(root, condition, model, None, ".npz"))
    for model in MAP_MODELS:
        if model in settings.online_models and (model, settings.map_condition) not in inputs.sample_paths:
            missing.append(_expected_file(sources.samples, settings.map_condition, model, first, ".npz"))
    if sources.stereo is not None and not sources.stereo.is_dir():
        missing.append(f"stereo diagnostics folder `{sources.stereo}`")
    elif sources.stereo is not None:
        missing += [f"`{sources.stereo / (c + '.json')}`" for c in settings.conditions if c not in inputs.stereo]
    if sources.preview is None:
        missing.append("corruption preview (no `--preview` given)")
    elif not sources.preview.is_file():
        missing.append(f"corruption preview `{sources.preview}`")
    if sources.notes is not None and not sources.notes.is_file():
        missing.append(f"human reading `{sources.notes}`")
    if sources.data is not None and not (sources.data / "manifest.json" if sources.data.is_dir() else sources.data).is_file():
        missing.append(f"dataset manifest under `{sources.data}`")
    return missing


NOTES_FOR = re.compile(r"<!--\s*reading of the run on data (sha256:[0-9a-f]+)\s*-->")
"""The line that ties a hand-written reading to the run it reads: ``<!-- reading of the run on data sha256:... -->``."""


def dataset_fingerprint(data: Path | None) -> str | None:
    """The content hash of ``--data`` (a dataset folder or its manifest.json, ``reliocc.data.manifest``), which
    evaluation records as ``run.data_fingerprint``; None when not given or absent."""
    return data_manifest(data).get("content_hash")


def _runs_fingerprint(inputs: ReportInputs) -> str | None:
    values = {r.run.get("data_fingerprint") for records in inputs.seed_runs.values() for r in records.values()}
    values.discard(None)
    return next(iter(values)) if len(values) == 1 else None


def read_notes(path: Path | None, fingerprint: str | None) -> tuple[str | None, str | None]:
    """(the hand-written reading, or None; why it was left out, or None). A reading is included only when
    its ``NOTES_FOR`` line names the data this report's runs were evaluated on: a reading of another
    run (another profile or world) is not shown under these numbers."""
    if path is None or not path.is_file():
        return None, None
    text = path.read_text()
    match = NOTES_FOR.search(text)
    if match is None:
        return None, f"human reading `{path}` left out: it does not say which run it reads (a line `<!-- reading of the run on data sha256:... -->`)"
    if fingerprint is None or match.group(1) != fingerprint:
        return None, (f"human reading `{path}` left out: it reads the run on data {match.group(1)[:19]}..., "
                      f"these metrics are of {'unknown data' if fingerprint is None else fingerprint[:19] + '...'}")
    return NOTES_FOR.sub("", text, count=1).lstrip("\n"), None


def _check_preview(preview: Path | None) -> None:
    if preview is not None and preview.is_file():
        with preview.open("rb") as handle:
            if handle.read(len(PNG_SIGNATURE)) != PNG_SIGNATURE:
                raise DataFormatError(f"{preview}: corruption preview is not a PNG file")


def _copy_preview(preview: Path | None, folder: Path) -> Path | None:
    if preview is None or not preview.is_file():
        return None
    target = folder / "corruption_preview.png"
    shutil.copyfile(preview, target)
    return target


def _draw_figures(inputs: ReportInputs, sources: ReportSources, settings: ReportSettings, folder: Path,
                  stats: Stats) -> dict:
    dpi = settings.figure_dpi
    online = {m: inputs.train_logs[m] for m in settings.online_models if m in inputs.train_logs}
    offline = {m: inputs.train_logs[m] for m in settings.offline_methods if m in inputs.train_logs}
    samples = {
        m: read_samples(inputs.sample_paths[(m, settings.map_condition)])
        for m in MAP_MODELS if (m, settings.map_condition) in inputs.sample_paths
    }
    return {
        "robustness_semantic": robustness_figure(inputs, "sem", folder / "robustness_semantic.png", dpi=dpi, stats=stats),
        "robustness_geometric": robustness_figure(inputs, "geo", folder / "robustness_geometric.png", dpi=dpi,
                                                  stats=stats),
        "reliability": reliability_figure(inputs, folder / "reliability_diagrams.png", dpi=dpi),
        "rejection": rejection_figure(inputs, folder / "rejection_curves.png", dpi=dpi),
        "maps": error_uncertainty_figure(samples, folder / "error_uncertainty_maps.png", dpi=dpi,
                                         max_samples=settings.map_samples),
        "training_online": training_figure(online, folder / "training_online.png", dpi=dpi,
                                           title="Training curves of the online models (per-epoch means)"),
        "training_offline": training_figure(offline, folder / "training_offline.png", dpi=dpi,
                                            title="Fitting curves of the offline calibrators (per-epoch means)"),
        "preview": _copy_preview(sources.preview, folder),
    }


def build_report(
    sources: ReportSources,
    settings: ReportSettings,
    out: Path,
    *,
    repo: Path,
    params_hash: str,
    params_path: str,
) -> ReportResult:
    """Read every input, then write ``out/figures/``, ``out/summary.json`` and ``out/README.md``."""
    train_dirs = [d for d in (sources.train, sources.calibration) if d is not None]
    inputs = gather_inputs(sources.metrics, train_dirs, sources.samples, settings.roles, sources.stereo, sources.states,
                           seeds=settings.seeds, conditions=settings.conditions, plan=settings.plan,
                           external_dir=sources.external,
                           variants=tuple(variant_name(c, v) for c in settings.attribution_conditions
                                          for v in ATTRIBUTION_VARIANTS))
    fingerprint = dataset_fingerprint(sources.data)
    unverified = check_one_run(inputs, fingerprint)
    _check_preview(sources.preview)
    missing = find_missing(inputs, sources, settings)
    missing += [f"data fingerprint of `{p}` (an older metrics file: not checked against the others)" for p in unverified]
    stats = Stats(inputs, settings=settings.intervals)
    notes, note_problem = read_notes(sources.notes, fingerprint or _runs_fingerprint(inputs))
    if note_problem:
        missing.append(note_problem)
    written = (out, sources.metrics, sources.samples, *train_dirs, *(p for p in (sources.stereo, sources.states) if p))
    exclude = sorted({str(p) for p in written} | {"dvc.lock"})
    provenance = collect_provenance(
        inputs, repo=repo, params_hash=params_hash, params_path=params_path, data=sources.data, timings=sources.timings,
        exclude=[r for r in (_relative(p, repo) for p in exclude) if r is not None],
    )
    judge = BootstrapJudge(stats=stats, families=settings.families)
    reading_text, reading_facts = honest_reading(inputs, judge=judge)
    figures_dir = out / "figures"
    with atomic_dir(figures_dir) as tmp:
        drawn = _draw_figures(inputs, sources, settings, tmp, stats)
    figures = {k: (f"figures/{p.name}" if p is not None else None) for k, p in drawn.items()}
    for candidate, reference, metric in standard_comparisons(inputs):
        judge.record(candidate, reference, metric)
    summary = build_summary(inputs, stats=stats, judge=judge, reading=reading_facts, missing=missing,
                            provenance=provenance)
    missing = missing + stats.problems
    summary["missing"] = missing
    summary["calibrator_spread"] = calibrator_spread(sources.metrics, settings.offline_methods, settings.seeds)
    summary["lidar_table"] = lidar_table(sources.metrics, sources.states, lidar=settings.lidar_models, seeds=settings.seeds,
                                         plan=settings.plan,
                                         intervals=settings.intervals)
    write_json(out / "summary.json", summary)
    with atomic_dir(out / HEADLINE_DIR) as tmp:
        for name, values in headline_files(summary).items():
            write_json(tmp / name, values)
    content = ReadmeContent(
        inputs=inputs, figures=figures, reading=reading_text, notes=notes, provenance=provenance,
        missing=missing, judge=judge.describe(), map_condition=settings.map_condition, stats=stats, verdicts=judge,
        sources={k: str(v) for k, v in (("metrics", sources.metrics), ("train", sources.train),
                                         ("calibration", sources.calibration), ("stereo", sources.stereo),
                                         ("samples", sources.samples), ("states", sources.states)) if v is not None},
    )
    readme = out / "README.md"
    with atomic_file(readme) as tmp:
        tmp.write_text(render_readme(content) + _reference_sections(summary))
    _make_readable(figures_dir, out / "summary.json", readme)
    return ReportResult(
        readme=readme, summary=out / "summary.json",
        figures=sorted(figures_dir / Path(p).name for p in figures.values() if p),
        missing=missing, num_runs=len(inputs.runs), reading=reading_facts,
    )


def _reference_sections(summary: dict) -> str:
    """The README's closing sections: camera vs LiDAR (the paper's Table 1) and the calibrators' fit variance, when
    the params ask for them (empty otherwise)."""
    parts = []
    lidar = summary.get("lidar_table") or {}
    if lidar.get("lidar"):
        parts.append("## Camera vs LiDAR (the paper's Table 1)\n\nClean val, percent, 95 % intervals in brackets; "
                     "the LiDAR model reads the scan's voxelised occupancy (`evaluate.lidar`, docs/models.md).\n\n"
                     + lidar_table_markdown(lidar)
                     + (f"\n\nMissing: {', '.join(lidar['missing'])}." if lidar.get("missing") else ""))
    spread = summary.get("calibrator_spread") or {}
    if spread.get("calibrators") and spread.get("resamples"):
        parts.append(f"## How much a calibrator depends on its calib data\n\nEach calibrator fitted once on the calib "
                     f"split (single) and on {spread['resamples']} bootstrap resamples of the calib streets "
                     f"(`calibrate.resamples`), clean val, percent; sd pooled within seeds (docs/calibration.md).\n\n"
                     + spread_table(spread))
    return "".join(f"\n{part}\n" for part in parts)


def _make_readable(folder: Path, *files: Path) -> None:
    """Temporary files and folders are created owner-only; published outputs are world-readable."""
    folder.chmod(0o755)
    for path in files:
        path.chmod(0o644)


def _relative(path: str, repo: Path) -> str | None:
    """``path`` relative to ``repo`` (git pathspecs are relative); None when outside it."""
    try:
        return str(Path(path).resolve().relative_to(repo.resolve()))
    except ValueError:
        return None
