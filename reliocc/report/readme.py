"""``reports/README.md``: the tables, figures, reading and provenance as one offline-readable page."""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass, field

from reliocc.report.attribution import attribution_table
from reliocc.report.catalog import (
    BASELINE,
    CLEAN,
    FAILURE_COLUMNS,
    MCE_METRICS,
    METHOD_TABLES,
    METRICS,
    NOT_COMPARABLE_MARK,
    OTHER_NETWORK_MARK,
    PAPER_COLUMNS,
    PROPOSED,
    SECOND_VIEW_COLUMNS,
    TableSpec,
    condition_order,
    display_name,
)
from reliocc.report.families import PRIMARY, SECONDARY
from reliocc.report.inputs import ReportInputs
from reliocc.report.intervals import Stats
from reliocc.report.robustness_claim import robustness_block, robustness_section
from reliocc.report.robustness_tables import (
    baseline_corruptions,
    corruption_summary_table,
    mrr_table,
    robustness_tables,
    stereo_condition_table,
)
from reliocc.report.verdicts import Judge
from reliocc.report.tables import (
    calibration_detail_table,
    empty_share,
    failure_table,
    field_table,
    format_percent,
    marked_rows,
    method_table,
    per_class_table,
    second_view_table,
    seed_range_table,
)

TITLE = "# Benchmark report: accuracy and reliability of camera-based semantic occupancy"


@dataclass(frozen=True, slots=True, kw_only=True)
class ReadmeContent:
    """What the page shows besides the tables it builds itself from ``inputs``."""

    inputs: ReportInputs
    figures: Mapping[str, str | None]  # figure key -> path relative to the README, None if not drawn
    reading: str
    notes: str | None
    provenance: dict
    missing: list[str]
    judge: str  # how the verdicts are decided, one sentence (``Judge.describe``)
    map_condition: str
    stats: Stats  # the intervals of every number (``reliocc.report.intervals``)
    verdicts: Judge  # the judge behind every verdict: the robustness claim, attribution and families sections
    sources: Mapping[str, str] = field(default_factory=dict)


def _figure(content: ReadmeContent, key: str, alt: str) -> str:
    path = content.figures.get(key)
    return f"![{alt}]({path})" if path else f"_No figure: the inputs for {alt.lower()} are missing._"


def _section(title: str, *parts: str | None) -> str:
    return "\n\n".join([f"## {title}", *(p for p in parts if p)])


def _occupied_note(content: ReadmeContent) -> str:
    share = empty_share(content.inputs)
    if math.isfinite(share):
        shown = f"{format_percent(share)} % of the valid voxels of clean val are empty in the ground truth, so "
    else:
        shown = "Empty voxels are most of the valid ones, so "
    return (shown + "PRR_sem and ECE_sem mostly rank and calibrate empty voxels; PRR_sem,occ and ECE_sem,occ "
            "count the ground-truth-occupied voxels only.")


def _one_seed_note(content: ReadmeContent, rows: tuple[str, ...]) -> str | None:
    """Which rows of a table have one training seed while others have several (their intervals hold no seed
    variation)."""
    plan = content.inputs.plan
    present = [m for m in rows if any(mm == m for mm, _ in content.inputs.runs)]
    single = [m for m in present if len(plan.of(m)) < 2]
    if not single or len(single) == len(present):
        return None
    multi = [m for m in present if m not in single]
    return (f"Training seeds: {plan.describe(present)}. The intervals of {', '.join(f'`{m}`' for m in multi)} include the "
            f"variation between seeds; those of the one-seed rows do not.")


def _names(models) -> str:
    return "; ".join(display_name(m).removeprefix("+ ") for m in models)


def marks_note(content: ReadmeContent, models, metrics, condition: str = CLEAN) -> str | None:
    """What the error-set marks of a table mean, for the models that carry them (``reliocc.report.comparability``)."""
    marked = marked_rows(content.stats, models, metrics, condition)
    parts = []
    for model in marked.get(NOT_COMPARABLE_MARK, []):
        status = content.stats.argmax.status(model, condition)
        parts.append(f"{NOT_COMPARABLE_MARK} {status.reason} (measured: {status.evidence or 'not measurable'}); never "
                     "bold, ranked or compared.")
    others = marked.get(OTHER_NETWORK_MARK, [])
    if others:
        parts.append(f"{OTHER_NETWORK_MARK} {_names(others)}: another network than the baseline, its argmax differs "
                     "(measured: its confusion is not the baseline's), so its PRR, AUROC, FPR95 and E-AURC rank its "
                     "own errors: compared as the paper does, but over different error sets (AURC, the selective risk "
                     "with accuracy included, compares them on one scale: the failure-detection table).")
    return " ".join(parts) or None


def _method_sections(content: ReadmeContent) -> list[str]:
    sections = []
    for spec in METHOD_TABLES:
        table = method_table(spec, content.inputs, stats=content.stats)
        body = table.render() if table else "_No metrics files for these methods on `clean`._"
        rows = [m for m in spec.rows if (m, CLEAN) in content.inputs.runs]
        note = " ".join(n for n in (
            _occupied_note(content) if "prr_sem_occupied" in spec.metrics and table else None,
            _one_seed_note(content, spec.rows) if table else None,
            marks_note(content, rows, spec.metrics) if table else None) if n) or None
        seeds = seed_range_table(spec, content.inputs, stats=content.stats)
        spread = (f"<details><summary>Range over the training seeds (min \u2013 max)</summary>\n\n{seeds.render()}"
                  "\n\n</details>") if seeds else None
        field = field_table(spec, content.inputs, stats=content.stats)
        companion = None
        if field is not None:
            companion = (f"**Field metrics of the same rows** (the proper scores beside ECE): per view, NLL (nats) and "
                         "the Brier score, which reward a calibrated and sharp distribution over every class (ECE looks "
                         "at the top-1 confidence only, and a predictor that knows nothing can score well on it), and "
                         "the adaptive ECE (15 equal-mass bins).\n\n" + field.render())
        sections.append(_section(spec.title, spec.caption, note, body, spread, companion))
    return sections


def _external_section(content: ReadmeContent) -> str | None:
    """The models of other codebases (``evaluate.external``) beside the baseline and ReliOcc, one table per
    condition in the paper's six columns; None when the params name none."""
    external = content.inputs.roles.external
    if not external:
        return None
    spec = TableSpec(key="external", title="", caption="", rows=(BASELINE, PROPOSED, *external), metrics=PAPER_COLUMNS)
    parts = []
    for condition in condition_order({c for m, c in content.inputs.runs if m in external}):
        table = method_table(spec, content.inputs, condition=condition, stats=content.stats)
        if table is not None:
            parts += [f"### `{condition}`", table.render()]
    intro = (f"{', '.join(f'`{m}`' for m in external)}: predictions of another codebase (`evaluate.external`, "
             "`reports/external/<condition>/<name>.json`), scored by the same metrics code on the same val frames "
             "and voxels as ours. Their intervals hold no training-seed variation (one prediction per condition).")
    return _section("External models beside ours", intro,
                    *(parts or ["_No external model's metrics file was found._"]))


def _fold(summary: str, table) -> str | None:
    return f"<details><summary>{summary}</summary>\n\n{table.render()}\n\n</details>" if table is not None else None


def _failure_section(content: ReadmeContent) -> str | None:
    table = failure_table(content.inputs, stats=content.stats)
    if table is None:
        return None
    models = [m for m in content.inputs.roles.order(content.inputs.models) if (m, CLEAN) in content.inputs.runs]
    return _section(
        "Failure detection and selective risk",
        "Clean val, per view: AUROC of telling the wrong voxels from the right ones by confidence, FPR95 (the share of "
        "wrong voxels accepted when 95 % of the right ones are), AURC (the area under the risk-coverage curve: the "
        "error rate among the kept voxels, averaged over every coverage; accuracy included) and E-AURC (AURC minus "
        "the oracle's at the same error rate). The semantic view over the ground-truth-occupied voxels first, then "
        "the geometric one.",
        marks_note(content, models, FAILURE_COLUMNS),
        table.render(),
        _fold("The semantic view over all valid voxels", failure_table(content.inputs, stats=content.stats,
                                                                       all_voxels=True)),
    )


def _calibration_detail_section(content: ReadmeContent) -> str | None:
    table = calibration_detail_table(content.inputs, stats=content.stats)
    if table is None:
        return None
    return _section(
        "Calibration by range and by class",
        "Clean val: ECE (15 equal-width bins) of the voxels 0-20 m, 20-35 m and beyond 35 m from the velodyne origin, "
        "of the ground-truth-occupied semantic view and the geometric one; then the class-wise ECE (Kull et al. "
        "2019: every class's probability against its label, mean over the classes present), over the "
        "ground-truth-occupied voxels and over all valid ones.",
        table.render(),
        _fold("ECE_sem by range over all valid voxels", calibration_detail_table(content.inputs, stats=content.stats,
                                                                                 all_voxels=True)),
    )


def _corruption_summary_part(content: ReadmeContent) -> list[str]:
    table = corruption_summary_table(content.inputs, stats=content.stats)
    if table is None:
        return []
    corrupted = baseline_corruptions(content.inputs)
    labels = " and ".join(METRICS[k].label for k in MCE_METRICS)
    return [
        "### Corruption summary: mCE and mRR",
        f"RoboBEV's definitions on {labels} (the accuracy metrics; Robo3D uses mIoU): CE_i = \u03a3_l (1 \u2212 "
        "metric)_{i,l} of the model / that of the baseline over the severities l of corruption i, mCE = the mean "
        "of CE_i over the corruption types (the baseline's is 100 % by definition; lower is better); RR_i = "
        "\u03a3_l metric_{i,l} / (L \u00b7 metric_clean), mRR = their mean (higher is better). Over "
        f"{', '.join(f'`{c}`' for c in corrupted)}; the trivial references read no image, so their clean run stands "
        "for every condition (their mRR is 100 %). Intervals: the street jackknife of the same ratios (the same "
        "street left out of every run). `summary.json`: `corruption_summary`, with every CE_i and RR_i.",
        table.render(),
    ]


def _stereo_part(content: ReadmeContent) -> list[str]:
    table = stereo_condition_table(content.inputs, stats=content.stats)
    if table is None:
        return []
    parts = [
        "### Per condition: stereo depth beside accuracy and reliability",
        "Stereo of the condition's val frames (both cameras corrupted) against the rendered depth: share of the "
        "reference pixels within 5 % (covered or not), share with an estimate (coverage), median relative error "
        "of the covered pixels (`reports/stereo/<condition>.json`); then the models' metrics under that "
        "condition. The prior reads no image: its clean values hold for every condition.",
        table.render(),
    ]
    training = content.inputs.stereo.get("train+calib")
    if training is not None:
        total = training["total"]
        parts.append(
            f"Training and calibration frames (`train+calib`, not a condition): "
            f"{format_percent(total.get('within_5pct', float('nan')))} % within 5 %, coverage "
            f"{format_percent(total.get('coverage', float('nan')))} %, median relative error "
            f"{format_percent(total.get('median_relative_error', float('nan')))} %."
        )
    return parts


def _robustness_section(content: ReadmeContent) -> str:
    parts = [
        "Every model evaluated under the corruptions. The figures show the change from clean (corrupted \u2212 "
        f"clean, pp) with its paired {100 * content.stats.settings.level:.0f} % interval as an error bar, and the "
        "prior's level relative to each model's clean value dashed; the tables a value per "
        "condition, then the mean resilience rate mRR (RoboBEV: per corruption type the mean over its severities of "
        "metric(corrupted) / metric(clean), then the mean over the types; it may exceed 100 %; for ECE, lower is "
        "better, so a rate above 100 % means calibration got worse).",
        _figure(content, "robustness_semantic", "Semantic robustness: change of mIoU, PRR_sem, ECE_sem from clean"),
        _figure(content, "robustness_geometric", "Geometric robustness: change of IoU, PRR_geo, ECE_geo from clean"),
        *_stereo_part(content),
    ]
    attribution = attribution_table(content.verdicts, [m for m in (BASELINE, PROPOSED) if m in content.inputs.models])
    parts += ["### What a drop is due to: images or stereo depth (attribution runs)",
              "For each strong corruption, two more evaluations: its corrupted images with the clean stereo depth "
              "(`<condition>@clean-stereo`: the images' part) and the clean images with its stereo depth "
              "(`<condition>@clean-images`: the depth's part), each against clean, paired; the interaction is the "
              "total minus both parts (how far they fail to add up). A part is a cause where its drop is resolved; "
              "the stereo diagnostics above only describe the depth. All six columns in `summary.json` "
              "(`attribution`).",
              attribution or "_No attribution runs (`<condition>@clean-stereo`, `<condition>@clean-images`) found: "
                             "the causes of the drops are not tested._"]
    summary = mrr_table(content.inputs, PAPER_COLUMNS, stats=content.stats)
    if summary is None:
        return _section("Robustness under corruption", *parts, "_No model has both clean and corrupted runs._")
    parts += _corruption_summary_part(content)
    models = [m for m in content.inputs.roles.order(content.inputs.models)]
    parts += ["### Mean resilience rate", summary.render(),
              *(n for n in [marks_note(content, models, PAPER_COLUMNS)] if n)]
    for metric in PAPER_COLUMNS:
        tables = robustness_tables(content.inputs, metric, stats=content.stats)
        if tables is None:
            continue
        values, rates = tables
        spec = METRICS[metric]
        parts += [
            f"### {spec.label} (%) {spec.arrow}",
            values.render(),
            f"<details><summary>Resilience rate of {spec.label} per condition</summary>\n\n{rates.render()}\n\n</details>",
        ]
    return _section("Robustness under corruption", *parts)


def _families_section(content: ReadmeContent) -> str:
    """The declared families: what each holds, how many tests resolve before and after Holm, and the primary tests."""
    families = content.verdicts.families_of_tests()
    settings = content.verdicts.families
    parts = [
        f"Declared in `params.yaml` (`report.families`, `report.non_inferiority`) before the numbers: **primary**: on "
        f"clean, ReliOcc against the baseline, PRR_sem, ECE_sem, PRR_geo, ECE_geo (two-sided) and mIoU, IoU "
        f"(non-inferiority at {'; '.join(f'{METRICS[k].label} {m.text()}' for k, m in sorted(settings.margins.items()))}); "
        f"**secondary**: at every corrupted condition, {' and '.join(settings.secondary) or 'nothing'} "
        "(claim: the same six tests there; robustness: ReliOcc's drop minus the baseline's in the six columns, per "
        "condition and averaged); **exploratory**: every other comparison, not adjusted. Holm's step-down "
        f"adjustment at {100 * families.alpha:.0f} % within primary and within secondary (`reliocc.report.families`).",
    ]
    rows = ["| Family | tests | resolved | resolved after Holm |", "|:---|---:|---:|---:|"]
    for name in (PRIMARY, SECONDARY):
        block = families.as_dict()[name]
        rows.append(f"| {name} | {block['tests']} | {block['resolved']} | {block['resolved_after_adjustment']} |")
    parts.append("\n".join(rows))
    primary = families.members(PRIMARY)
    if primary:
        table = ["| Test | ReliOcc \u2212 baseline (pp; relative margin: %) | against | p | Holm p | verdict | after Holm |",
                 "|:---|---:|---:|---:|---:|:---|:---|"]
        for test in primary:
            d = test.difference
            margin = settings.margins.get(d.metric) if d.kind == "non-inferiority" else None
            against = "0" if margin is None else (f"{100 * d.null:+.2f} pp" if margin.scale == "absolute"
                                                  else f"{100 * d.null:+.1f} %")
            table.append(f"| {METRICS[d.metric].label} ({d.kind}) | {d.text()} | {against} | {_p(d.p)} | "
                         f"{_p(test.adjusted_p)} | {d.verdict} | {test.adjusted_verdict} |")
        parts.append("\n".join(table))
    return _section("Families of tests and multiplicity", *parts)


def _p(value: float) -> str:
    return f"{value:.4f}" if math.isfinite(value) else "\u2013"


def _manifest_cell(data: dict) -> str:
    if not data.get("path"):
        return "not given (`--data`)"
    if data.get("sha256") is None:
        return f"not found at `{data['path']}`"
    content = f", content hash `{data['content_hash']}`" if data.get("content_hash") else ""
    return f"`{data['path']}` sha256 `{data['sha256']}`{content}"


def _wall_cell(wall: dict) -> str:
    kinds = wall.get("per_kind_s") or {}
    if not kinds:
        return "not recorded (no `logs/timings/` from the stages)"
    parts = ", ".join(f"{kind} {seconds:.0f} s" for kind, seconds in kinds.items())
    return f"{wall.get('total_s', 0.0):.0f} s of stage time in total: {parts} (stages' own timings, `logs/timings/`)"


def _provenance_section(prov: dict) -> str:
    git = prov.get("git", {})
    dirty = {True: "dirty (tracked files changed outside the pipeline's outputs)", False: "clean", None: "unknown"}
    wall = prov.get("wall_time", {})
    data = prov.get("data_manifest", {})
    packages = ", ".join(f"{k} {v or 'not installed'}" for k, v in prov.get("packages", {}).items())
    rows = [
        ("git revision", f"`{git.get('revision') or 'unknown (not a git checkout)'}`, {dirty[git.get('dirty')]}"),
        ("params", f"`{prov.get('params', {}).get('path')}`, hash `{prov.get('params', {}).get('hash')}`"),
        ("data manifest", _manifest_cell(data)),
        ("devices of the runs", ", ".join(prov.get("devices", [])) or "unknown"),
        ("wall time", _wall_cell(wall)),
        ("python", f"{prov.get('python')} on {prov.get('platform')}"),
        ("packages", packages),
    ]
    table = "| | |\n|:---|:---|\n" + "\n".join(f"| {k} | {v} |" for k, v in rows)
    return _section("Provenance", table)


def _definitions(content: ReadmeContent) -> str:
    return _section(
        "How to read the numbers",
        "- All metrics are pooled over every valid voxel (label != 255) of the val split. mIoU averages the "
        "19 SemanticKITTI classes (a class never predicted nor present scores 0); mIoU_present averages the "
        "classes present in the ground truth. IoU is the class-agnostic occupancy IoU.\n"
        "- PRR (prediction rejection ratio, Malinin et al.): how much of the oracle's gain over random "
        "rejection the model's confidence ranking achieves; ECE: 15 equal-width confidence bins. `_sem`: "
        "top-1 class over all valid voxels (most of them empty, so empty voxels dominate it); `_geo`: occupied vs "
        "empty (p_occ = 1 - p_empty); `_sem,occ`: top-1 class over ground-truth-occupied voxels only.\n"
        "- Proper scores: NLL = mean of -log max(p_label, 1e-15) in nats; Brier = mean of \u03a3_c (p_c - y_c)^2 "
        "(over the classes; over empty/occupied for `_geo`), in [0, 2], printed as it is (three decimals). aECE: "
        "15 equal-mass bins. cwECE (class-wise): every class's probability binned against 1[label = c], mean over the "
        "classes present. ECE by range: the voxels 0-20, 20-35 and > 35 m from the velodyne origin.\n"
        "- Failure detection: AUROC of right versus wrong voxels by confidence; FPR95 the wrong voxels accepted at "
        "95 % of the right ones; AURC the area under the risk-coverage curve, E-AURC its excess over the oracle's. "
        "PRR, AUROC, FPR95 and E-AURC rank a model's own errors: \u2020 marks a calibrator whose argmax differs from "
        "its base's (measured on the per-scan confusion: never compared), \u2021 another network than the baseline "
        "(compared over its own errors). PRR_relis: the PRR as naver/relis computes it (oracle area \u03b5\u00b2/200), "
        "for comparison with relis-based numbers only.\n"
        "- Stereo diagnostics per condition: `within 5 %` is the share of reference-depth pixels whose stereo "
        "depth is within 5 % of it, `coverage` the share with any stereo estimate, `median rel. error` over "
        "the covered pixels.\n"
        "- Resilience rate RR = metric(corrupted) / metric(clean); mRR (RoboBEV) the mean over the corruption types "
        "of the mean over their severities; mCE (RoboBEV) the mean over the types of \u03a3 (1 - metric) of the model / "
        "that of the baseline. Their intervals are street-jackknife t intervals of the paired ratio (the same street "
        "left out under every condition: the val frames are the same under every condition).\n"
        f"- Intervals (`reliocc.report.intervals`, `docs/statistics.md`): {100 * content.stats.settings.level:.0f} % "
        "street-jackknife t intervals from every val scan's metric tallies (`artifacts/states`): each val street "
        "left out in turn, t with G - 1 df; differences are paired (the same street left out of both sides). "
        "With several training seeds a number is their mean and its interval adds the variance between seeds "
        "(Banerjee's rule, t with k - 1 df). Their coverage at this design is simulated by "
        "`benchmarks/bench_coverage.py`.\n"
        f"- Top views: a column is wrong when any valid voxel in it is; its uncertainty is the maximum over "
        f"the column of 1 - confidence (or of sigma). Condition of the maps: `{content.map_condition}`.\n"
        f"- The honest reading's verdicts (`reliocc.report.verdicts`): {content.judge}.",
    )


def _interval_note(content: ReadmeContent) -> str:
    stats = content.stats
    settings = stats.settings
    basis = stats.basis()
    text = (f"`x \u00b1 h`: the value and its {100 * settings.level:.0f} % street-jackknife t interval (each val "
            f"street left out in turn; {basis}); exact ends in `summary.json`; a value without `\u00b1 h` has no "
            "per-scan states. **Bold**: the best of the compared rows, only where its paired interval against every "
            "other row excludes 0 (the resolved best; exploratory, not adjusted for multiplicity); no bold where the "
            "best is not resolved.")
    models = [m for m in content.inputs.roles.order(content.inputs.models) if m not in content.inputs.roles.references]
    if any(len(content.inputs.plan.of(m)) > 1 for m in models):
        text += (f" Training seeds: {content.inputs.plan.describe(models)}; x is the mean over a model's seeds, "
                 "`(sd s)` the sample standard deviation over them (min \u2013 max folded out under each table), and "
                 "its interval includes the variation between seeds.")
    return text


def render_readme(content: ReadmeContent) -> str:
    """The whole page as markdown."""
    inputs = content.inputs
    models, conditions = inputs.roles.order(inputs.models), condition_order(inputs.conditions)
    sources = ", ".join(f"`{v}`" for v in content.sources.values())
    header = "\n\n".join([
        TITLE,
        f"Generated by `reliocc report` from {sources or 'the per-run files'}; rebuild it, do not edit it. "
        "Values in percent with two decimals (NLL in nats and the Brier score as they are, three decimals); \u2191 "
        "higher is better, \u2193 lower is better; \u2013: no file, or the metric is undefined for that run.",
        _interval_note(content),
        f"{len(inputs.runs)} metrics files: {len(models)} models ({', '.join(f'`{m}`' for m in models) or 'none'}) "
        f"under {len(conditions)} conditions ({', '.join(f'`{c}`' for c in conditions) or 'none'}).",
        "**Missing inputs:** " + "; ".join(content.missing) if content.missing else "All expected inputs were found.",
    ])
    reading = _section(
        "Honest reading",
        "_Generated from the numbers below by `reliocc.report.reading`._",
        content.reading,
        f"### Human reading\n\n{content.notes.strip()}" if content.notes else None,
    )
    seeds = inputs.seeds
    first_seed = f" Training seed {seeds[0]}, the first of {len(seeds)}." if len(seeds) > 1 else ""
    second = second_view_table(inputs, stats=content.stats)
    per_class = per_class_table(inputs, stats=content.stats)
    figures = [
        _section("Reliability diagrams", "Under each diagram the voxels per confidence bin (log scale).",
                 _figure(content, "reliability", "Reliability diagrams, clean")),
        _section("Rejection curves", "The compared models overlaid per view, each with its random and oracle "
                 "rejection.", _figure(content, "rejection", "Rejection curves, clean")),
        _section("Error and uncertainty maps", f"Saved val frames of `{content.map_condition}` that differ most "
                 f"(different streets first), with a legend of the classes shown.{first_seed}",
                 _figure(content, "maps", "Error maps beside uncertainty maps")),
        _section("Training curves", "Per-epoch loss terms, then the clean-val metrics logged after the epochs "
                 f"that ran validation (none when `val_every` is 0).{first_seed}",
                 _figure(content, "training_online", "Training curves of the online models"),
                 _figure(content, "training_offline", "Fitting curves of the offline calibrators")
                 if content.figures.get("training_offline") else None),
        _section("Corruption preview", "Each condition on the same frames as stored (`reliocc corrupt preview`; with "
                 "`--model-zoom K` each row ends with its last frame at the resolution the models see, "
                 "`data.image_size`, enlarged K times with nearest-neighbour pixels).",
                 _figure(content, "preview", "Corruption preview grid")),
    ]
    parts = [
        header,
        reading,
        _families_section(content),
        robustness_section(content.verdicts, robustness_block(content.verdicts)),
        *_method_sections(content),
        _external_section(content),
        _failure_section(content),
        _calibration_detail_section(content),
        _section("Other views", "mIoU over the classes present in the val ground truth; the PRR as naver/relis "
                 "computes it (`relis_comparable`: oracle area \u03b5\u00b2/200 instead of the exact one, about PRR "
                 "(1 - \u03b5) at error rate \u03b5; for comparison with numbers from relis-based code only); "
                 "PRR_\u03c3: voxels ranked by the model's learned sigma instead of its confidence (models with a "
                 "sigma head only); clean val split.",
                 marks_note(content, [m for m in inputs.roles.order(inputs.models) if (m, CLEAN) in inputs.runs],
                            SECOND_VIEW_COLUMNS) if second else None,
                 second.render() if second else None),
        _section("Per-class IoU, clean", per_class.render() if per_class else "_No clean baseline or ReliOcc run._"),
        _robustness_section(content),
        *figures,
        _definitions(content),
        _provenance_section(content.provenance),
    ]
    return "\n\n".join(p for p in parts if p).rstrip() + "\n"
