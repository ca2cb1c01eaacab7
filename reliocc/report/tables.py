"""Markdown tables shaped like the paper's: percent with two decimals, arrows, best in bold.

Values come in as fractions (the metrics contract) and are printed as percent. A cell with no file
or an undefined metric prints as an en dash. Rows without any file and columns without any value
are left out. Bold marks the best value of a column among the compared rows (ties at the printed
precision are all bold; trivial reference rows are never compared).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from reliocc.report.catalog import (
    BASELINE,
    CLEAN,
    METRICS,
    MISSING_CELL,
    PRIOR,
    PROPOSED,
    STEREO_COLUMNS,
    SECOND_VIEW_COLUMNS,
    SEMANTIC_CLASSES,
    TableSpec,
    condition_order,
    display_name,
)
from reliocc.report.inputs import ReportInputs
from reliocc.report.resilience import resilience_table

CHECK = "\u2713"


@dataclass(frozen=True, slots=True, kw_only=True)
class MarkdownTable:
    """A table as text cells; ``align`` holds ``l``, ``c`` or ``r`` per column."""

    header: list[str]
    rows: list[list[str]]
    align: list[str]

    def render(self) -> str:
        rule = {"l": ":---", "c": ":---:", "r": "---:"}
        lines = [
            "| " + " | ".join(self.header) + " |",
            "|" + "|".join(rule[a] for a in self.align) + "|",
        ]
        lines += ["| " + " | ".join(row) + " |" for row in self.rows]
        return "\n".join(lines)


def format_percent(value: float) -> str:
    """A fraction as percent with two decimals (``0.4472`` -> ``44.72``); en dash when not finite."""
    return f"{100.0 * value:.2f}" if math.isfinite(value) else MISSING_CELL


def best_flags(values: Sequence[float], higher_is_better: bool) -> list[bool]:
    """Which values are best at the printed precision; all False when fewer than two are finite."""
    printed = [round(100.0 * v, 2) if math.isfinite(v) else None for v in values]
    finite = [p for p in printed if p is not None]
    if len(finite) < 2:
        return [False] * len(values)
    best = max(finite) if higher_is_better else min(finite)
    return [p == best for p in printed]


def _cell(value: float, bold: bool) -> str:
    text = format_percent(value)
    return f"**{text}**" if bold and math.isfinite(value) else text


def model_cell(model: str, reference: bool = False) -> str:
    """``+ HAU (`hau`)``; trivial reference predictors in italics."""
    name = display_name(model)
    return f"*{name}* (`{model}`)" if reference else f"{name} (`{model}`)"


def _value_grid(inputs: ReportInputs, models: Sequence[str], metrics: Sequence[str], condition: str) -> dict:
    return {
        m: {k: (inputs.runs[(m, condition)].value(k) if (m, condition) in inputs.runs else math.nan) for k in metrics}
        for m in models
    }


def _metric_columns(grid: dict[str, dict[str, float]], metrics: Sequence[str]) -> list[str]:
    return [k for k in metrics if any(math.isfinite(grid[m][k]) for m in grid)]


def method_table(spec: TableSpec, inputs: ReportInputs, condition: str = CLEAN) -> MarkdownTable | None:
    """The paper-shaped table ``spec`` for ``condition``; None when none of its rows has a file."""
    flags = dict(zip(spec.rows, spec.flag_values))
    rows = [m for m in spec.rows if (m, condition) in inputs.runs]
    refs = [m for m in inputs.roles.references if (m, condition) in inputs.runs] if spec.show_references else []
    if not rows:
        return None
    grid = _value_grid(inputs, rows + refs, spec.metrics, condition)
    columns = _metric_columns(grid, spec.metrics)
    bold = {k: dict(zip(rows, best_flags([grid[m][k] for m in rows], METRICS[k].higher_is_better))) for k in columns}
    header = ["Method", *spec.flags, *(METRICS[k].header for k in columns)]
    align = ["l", *("c" for _ in spec.flags), *("r" for _ in columns)]
    body = []
    for model in rows + refs:
        reference = model in refs
        marks = [CHECK if f else "" for f in flags.get(model, (False,) * len(spec.flags))]
        cells = [_cell(grid[model][k], (not reference) and bold[k].get(model, False)) for k in columns]
        body.append([model_cell(model, reference), *marks, *cells])
    return MarkdownTable(header=header, rows=body, align=align)


def empty_share(inputs: ReportInputs, condition: str = CLEAN) -> float:
    """Share of the valid voxels whose ground truth is empty (``class_voxels`` of a run at ``condition``; the
    labels are the same for every model); NaN when no run has the counts."""
    for run in inputs.runs.values():
        counts = run.metrics.get("class_voxels")
        if run.condition == condition and isinstance(counts, dict) and counts:
            total = sum(float(v) for v in counts.values())
            return float(counts.get("empty", 0)) / total if total > 0 else math.nan
    return math.nan


def second_view_table(inputs: ReportInputs, condition: str = CLEAN) -> MarkdownTable | None:
    """mIoU over the classes present in the GT, PRR/ECE over GT-occupied voxels only."""
    models = [m for m in inputs.roles.order(inputs.models) if (m, condition) in inputs.runs]
    if not models:
        return None
    grid = _value_grid(inputs, models, SECOND_VIEW_COLUMNS, condition)
    columns = _metric_columns(grid, SECOND_VIEW_COLUMNS)
    if not columns:
        return None
    compared = [m for m in models if m not in inputs.roles.references]
    bold = {k: dict(zip(compared, best_flags([grid[m][k] for m in compared], METRICS[k].higher_is_better))) for k in columns}
    body = [
        [model_cell(m, m in inputs.roles.references), *(_cell(grid[m][k], bold[k].get(m, False)) for k in columns)]
        for m in models
    ]
    return MarkdownTable(
        header=["Method", *(METRICS[k].header for k in columns)], rows=body, align=["l", *("r" for _ in columns)]
    )


def per_class_table(
    inputs: ReportInputs, models: Sequence[str] = (BASELINE, PROPOSED), condition: str = CLEAN
) -> MarkdownTable | None:
    """Per-class IoU (rows: the 19 classes, then mIoU); classes absent from the GT are marked."""
    runs = [inputs.runs[(m, condition)] for m in models if (m, condition) in inputs.runs]
    if not runs:
        return None
    present: set[str] = set()
    for run in runs:
        present.update(run.metrics.get("present_classes", []) or [])
    body = []
    for name in SEMANTIC_CLASSES:
        values = [run.metrics["per_class_iou"].get(name, math.nan) for run in runs]
        flags = best_flags(values, higher_is_better=True)
        label = name if (name in present or not present) else f"{name} (absent from GT)"
        body.append([label, *(_cell(v, b) for v, b in zip(values, flags))])
    for key in ("miou", "miou_present"):
        values = [run.value(key) for run in runs]
        flags = best_flags(values, higher_is_better=True)
        body.append([f"**{METRICS[key].label}**", *(_cell(v, b) for v, b in zip(values, flags))])
    header = ["Class", *(f"{display_name(r.model)} IoU (%) \u2191" for r in runs)]
    return MarkdownTable(header=header, rows=body, align=["l", *("r" for _ in runs)])


def robustness_models(inputs: ReportInputs) -> list[str]:
    """Models evaluated under at least one corrupted condition, in catalog order."""
    return [m for m in inputs.roles.order(inputs.models) if any(c != CLEAN for mm, c in inputs.runs if mm == m)]


def robustness_tables(inputs: ReportInputs, metric: str) -> tuple[MarkdownTable, MarkdownTable] | None:
    """For one metric: (values per model x condition with mRR, resilience rate per condition).

    Bold marks the best model per condition column (and per mRR column, where for a
    lower-is-better metric the lowest rate is best).
    """
    models = robustness_models(inputs)
    conditions = condition_order({c for m, c in inputs.runs if m in models})
    if not models or len(conditions) < 2:
        return None
    spec = METRICS[metric]
    values = {m: {c: {metric: _value_grid(inputs, [m], [metric], c)[m][metric]} for c in conditions} for m in models}
    rates, mrr = {}, {}
    for m in models:
        rates[m], mrr_m = resilience_table(values[m], [metric])
        mrr[m] = mrr_m[metric]
    corrupted = [c for c in conditions if c != CLEAN]
    cols = {c: best_flags([values[m][c][metric] for m in models], spec.higher_is_better) for c in conditions}
    rr_cols = {c: best_flags([rates[m][c][metric] for m in models], spec.higher_is_better) for c in corrupted}
    mrr_flags = best_flags([mrr[m] for m in models], spec.higher_is_better)
    value_rows, rate_rows = [], []
    for i, m in enumerate(models):
        value_rows.append(
            [model_cell(m), *(_cell(values[m][c][metric], cols[c][i]) for c in conditions), _cell(mrr[m], mrr_flags[i])]
        )
        rate_rows.append(
            [model_cell(m), *(_cell(rates[m][c][metric], rr_cols[c][i]) for c in corrupted), _cell(mrr[m], mrr_flags[i])]
        )
    value_table = MarkdownTable(
        header=["Method", *(f"{c} (%)" for c in conditions), f"mRR (%) {spec.arrow}"],
        rows=value_rows,
        align=["l", *("r" for _ in conditions), "r"],
    )
    rate_table = MarkdownTable(
        header=["Method", *(f"RR {c} (%)" for c in corrupted), f"mRR (%) {spec.arrow}"],
        rows=rate_rows,
        align=["l", *("r" for _ in corrupted), "r"],
    )
    return value_table, rate_table


def mrr_table(inputs: ReportInputs, metrics: Sequence[str]) -> MarkdownTable | None:
    """Mean resilience rate per model (rows) and metric (columns), over the corrupted conditions."""
    models = [m for m in robustness_models(inputs) if (m, CLEAN) in inputs.runs]
    if not models:
        return None
    mrr: dict[str, dict[str, float]] = {}
    for m in models:
        conditions = [c for mm, c in inputs.runs if mm == m]
        values = {c: {k: inputs.runs[(m, c)].value(k) for k in metrics} for c in conditions}
        mrr[m] = resilience_table(values, metrics)[1]
    flags = {k: best_flags([mrr[m][k] for m in models], METRICS[k].higher_is_better) for k in metrics}
    body = [[model_cell(m), *(_cell(mrr[m][k], flags[k][i]) for k in metrics)] for i, m in enumerate(models)]
    header = ["Method", *(f"mRR {METRICS[k].label} (%) {METRICS[k].arrow}" for k in metrics)]
    return MarkdownTable(header=header, rows=body, align=["l", *("r" for _ in metrics)])


CONDITION_MODEL_METRICS = ("iou", "miou", "prr_sem", "ece_sem")
"""Per condition, these metrics of each compared model beside the stereo diagnostics."""
CONDITION_REFERENCE_METRICS = ("iou", "miou")
"""Per condition, these metrics of the reference predictor (the prior)."""


def stereo_condition_table(
    inputs: ReportInputs, models: Sequence[str] = (BASELINE, PROPOSED), reference: str = PRIOR
) -> MarkdownTable | None:
    """Per condition (rows): the stereo diagnostics of its val frames, then accuracy and reliability of
    ``models`` and the accuracy of ``reference`` (its clean run where the condition has none: it reads no
    image). Models without any run are left out; no bold (the rows are conditions, not methods)."""
    conditions = condition_order(inputs.conditions | inputs.stereo_conditions)
    models = [m for m in models if any(mm == m for mm, _ in inputs.runs)]
    has_reference = inputs.reference_run(reference, CLEAN) is not None
    if not conditions:
        return None
    header = ["Condition", *(f"stereo {STEREO_COLUMNS[k].label} (%) {STEREO_COLUMNS[k].arrow}" for k in STEREO_COLUMNS)]
    header += [f"{display_name(m).lstrip('+ ')} {METRICS[k].header}" for m in models for k in CONDITION_MODEL_METRICS]
    if has_reference:
        header += [f"{display_name(reference)} {METRICS[k].header}" for k in CONDITION_REFERENCE_METRICS]
    body = []
    for condition in conditions:
        row = [condition, *(format_percent(inputs.stereo_total(condition, k)) for k in STEREO_COLUMNS)]
        for model in models:
            run = inputs.get(model, condition)
            row += [format_percent(run.value(k) if run else math.nan) for k in CONDITION_MODEL_METRICS]
        if has_reference:
            run = inputs.reference_run(reference, condition)
            row += [format_percent(run.value(k) if run else math.nan) for k in CONDITION_REFERENCE_METRICS]
        body.append(row)
    return MarkdownTable(header=header, rows=body, align=["l", *("r" for _ in header[1:])])
