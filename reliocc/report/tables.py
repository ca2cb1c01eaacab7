"""Markdown tables shaped like the paper's: percent with two decimals, ``x ± h`` intervals, arrows, bold
on the resolved best (``reliocc.report.cells``); the robustness tables are in ``robustness_tables``.

Values come in as fractions (the metrics contract) and are printed as percent. A cell with no file
or an undefined metric prints as an en dash. Rows without any file and columns without any value
are left out. Each table takes a :class:`~reliocc.report.intervals.Stats` (default: the states that
``inputs`` indexes); without states the values print alone and nothing is bold.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from reliocc.report.catalog import (
    BASELINE,
    CALIBRATION_DETAIL_COLUMNS,
    CLEAN,
    FAILURE_ALL_VOXEL_COLUMNS,
    FAILURE_COLUMNS,
    METRICS,
    NOT_COMPARABLE_MARK,
    OTHER_NETWORK_MARK,
    PROPOSED,
    RANGE_ALL_VOXEL_COLUMNS,
    SECOND_VIEW_COLUMNS,
    SEMANTIC_CLASSES,
    Roles,
    TableSpec,
    display_name,
)
from reliocc.report.cells import best_flags, cell, format_percent, metric_unit, resolved_best
from reliocc.report.inputs import ReportInputs
from reliocc.report.intervals import Stats, class_iou_key

__all__ = ["CHECK", "NOT_COMPARABLE_MARK", "OTHER_NETWORK_MARK", "MarkdownTable", "all_models_table", "best_flags",
           "calibration_detail_table", "empty_share", "failure_table", "field_table", "format_percent", "marked_rows", "method_table", "metric_cells", "model_cell",
           "per_class_table", "second_view_table", "seed_range_table"]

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


def model_cell(model: str, roles: Roles | None = None) -> str:
    """``+ HAU (`hau`)``; trivial reference predictors (``roles.references``) in italics, the models of other
    codebases (``roles.external``) marked ``(external)``."""
    roles = roles or Roles()
    name = display_name(model, external=model in roles.external)
    return f"*{name}* (`{model}`)" if model in roles.references else f"{name} (`{model}`)"


def _stats(inputs: ReportInputs, stats: Stats | None) -> Stats:
    return stats if stats is not None else Stats(inputs)


def _metric_columns(inputs: ReportInputs, models: Sequence[str], metrics: Sequence[str], condition: str) -> list[str]:
    runs = [inputs.runs[(m, condition)] for m in models if (m, condition) in inputs.runs]
    return [k for k in metrics if any(math.isfinite(r.value(k)) for r in runs)]


def metric_cells(stats: Stats, compared: Sequence[str], shown: Sequence[str], metric: str, condition: str) -> dict[str, str]:
    """Model -> cell of ``metric`` at ``condition`` for the ``shown`` models, bold on the resolved best of
    the ``compared`` ones. An error-set metric (``catalog.ERROR_SET_METRICS``: PRR, AUROC, FPR95, E-AURC) of a
    calibrator whose argmax differs from its base's is marked :data:`NOT_COMPARABLE_MARK` and never compared; of
    another network than the baseline, marked :data:`OTHER_NETWORK_MARK` (``reliocc.report.comparability``)."""
    quantities = {m: stats.quantity((m, condition), metric) for m in shown}
    higher = METRICS[metric].higher_is_better if metric in METRICS else True
    argmax = stats.argmax
    compared = [m for m in compared if argmax.comparable(m, metric, condition)]
    bold = dict(zip(compared, resolved_best(stats, [quantities[m] for m in compared], metric, higher)))
    unit = metric_unit(metric)
    cells = {m: cell(stats.estimate(quantities[m], unit), bold.get(m, False)) for m in shown}
    marks = {m: argmax.mark(m, metric, condition) for m in shown}
    return {m: (f"{c} {marks[m]}" if marks[m] and c != "\u2013" else c) for m, c in cells.items()}


def marked_rows(stats: Stats, models: Sequence[str], metrics: Sequence[str], condition: str = CLEAN) -> dict[str, list[str]]:
    """Mark -> the models of ``models`` whose error-set metrics among ``metrics`` carry it at ``condition`` (what a
    table's footnote explains)."""
    found: dict[str, list[str]] = {}
    for model in models:
        mark = next((stats.argmax.mark(model, k, condition) for k in metrics if stats.argmax.mark(model, k, condition)), "")
        if mark:
            found.setdefault(mark, []).append(model)
    return found


def method_table(spec: TableSpec, inputs: ReportInputs, condition: str = CLEAN, stats: Stats | None = None,
                 metrics: Sequence[str] | None = None) -> MarkdownTable | None:
    """The paper-shaped table ``spec`` for ``condition`` (its columns, or ``metrics``); None when none of its rows has
    a file or none of the columns a value."""
    stats = _stats(inputs, stats)
    flags = dict(zip(spec.rows, spec.flag_values))
    rows = [m for m in spec.rows if (m, condition) in inputs.runs]
    refs = [m for m in inputs.roles.references if (m, condition) in inputs.runs] if spec.show_references else []
    if not rows:
        return None
    columns = _metric_columns(inputs, rows + refs, spec.metrics if metrics is None else metrics, condition)
    if metrics is not None and not columns:
        return None
    cells = {k: metric_cells(stats, rows, rows + refs, k, condition) for k in columns}
    header = ["Method", *spec.flags, *(METRICS[k].header for k in columns)]
    align = ["l", *("c" for _ in spec.flags), *("r" for _ in columns)]
    body = []
    for model in rows + refs:
        marks = [CHECK if f else "" for f in flags.get(model, (False,) * len(spec.flags))]
        body.append([model_cell(model, inputs.roles), *marks, *(cells[k][model] for k in columns)])
    return MarkdownTable(header=header, rows=body, align=align)


def seed_range_table(spec: TableSpec, inputs: ReportInputs, condition: str = CLEAN,
                     stats: Stats | None = None) -> MarkdownTable | None:
    """``spec``'s rows with each value's range over the training seeds, ``min – max (n)``; None with one seed."""
    stats = _stats(inputs, stats)
    rows = [m for m in spec.rows if (m, condition) in inputs.runs and len(inputs.seed_runs.get((m, condition), {})) > 1]
    if len(inputs.seeds) < 2 or not rows:
        return None
    columns = _metric_columns(inputs, rows, spec.metrics, condition)
    body = []
    for model in rows:
        cells = []
        for key in columns:
            spread = stats.value((model, condition), key).spread
            cells.append(f"{format_percent(spread.low)} \u2013 {format_percent(spread.high)} ({spread.count})"
                         if spread is not None else format_percent(math.nan))
        body.append([model_cell(model, inputs.roles), *cells])
    return MarkdownTable(header=["Method", *(METRICS[k].header for k in columns)], rows=body,
                         align=["l", *("r" for _ in columns)])


def empty_share(inputs: ReportInputs, condition: str = CLEAN) -> float:
    """Share of the valid voxels whose ground truth is empty (``class_voxels`` of a run at ``condition``; the
    labels are the same for every model); NaN when no run has the counts."""
    for run in inputs.runs.values():
        counts = run.metrics.get("class_voxels")
        if run.condition == condition and isinstance(counts, dict) and counts:
            total = sum(float(v) for v in counts.values())
            return float(counts.get("empty", 0)) / total if total > 0 else math.nan
    return math.nan


def field_table(spec: TableSpec, inputs: ReportInputs, condition: str = CLEAN, stats: Stats | None = None) -> MarkdownTable | None:
    """The companion of method table ``spec``: its rows in its ``field_metrics`` (proper scores, equal-mass ECE);
    None when it has none or no row has a value."""
    if not spec.field_metrics:
        return None
    return method_table(spec, inputs, condition, stats, metrics=spec.field_metrics)


def all_models_table(inputs: ReportInputs, metrics: Sequence[str], condition: str = CLEAN,
                     stats: Stats | None = None) -> MarkdownTable | None:
    """Every model with a file at ``condition`` (role order; references in italics, never compared) in the columns of
    ``metrics`` that have a value; bold on the resolved best of the others. None when nothing is left."""
    stats = _stats(inputs, stats)
    models = [m for m in inputs.roles.order(inputs.models) if (m, condition) in inputs.runs]
    if not models:
        return None
    columns = _metric_columns(inputs, models, metrics, condition)
    if not columns:
        return None
    compared = [m for m in models if m not in inputs.roles.references]
    cells = {k: metric_cells(stats, compared, models, k, condition) for k in columns}
    body = [[model_cell(m, inputs.roles), *(cells[k][m] for k in columns)] for m in models]
    return MarkdownTable(
        header=["Method", *(METRICS[k].header for k in columns)], rows=body, align=["l", *("r" for _ in columns)]
    )


def second_view_table(inputs: ReportInputs, condition: str = CLEAN, stats: Stats | None = None) -> MarkdownTable | None:
    """Other views: mIoU over the classes present in the GT, the relis-comparable PRR, PRR ranked by sigma."""
    return all_models_table(inputs, SECOND_VIEW_COLUMNS, condition, stats)


def failure_table(inputs: ReportInputs, condition: str = CLEAN, stats: Stats | None = None,
                  all_voxels: bool = False) -> MarkdownTable | None:
    """Failure detection and selective risk (AUROC, FPR95, AURC, E-AURC) of the GT-occupied semantic and the
    geometric view (``all_voxels``: of the all-voxel semantic view)."""
    return all_models_table(inputs, FAILURE_ALL_VOXEL_COLUMNS if all_voxels else FAILURE_COLUMNS, condition, stats)


def calibration_detail_table(inputs: ReportInputs, condition: str = CLEAN, stats: Stats | None = None,
                             all_voxels: bool = False) -> MarkdownTable | None:
    """ECE by range (0-20, 20-35, > 35 m) and class-wise ECE (``all_voxels``: the all-voxel semantic ECE by range)."""
    return all_models_table(inputs, RANGE_ALL_VOXEL_COLUMNS if all_voxels else CALIBRATION_DETAIL_COLUMNS, condition,
                            stats)


def per_class_table(
    inputs: ReportInputs, models: Sequence[str] = (BASELINE, PROPOSED), condition: str = CLEAN, stats: Stats | None = None
) -> MarkdownTable | None:
    """Per-class IoU (rows: the 19 classes, then mIoU), with intervals; classes absent from the GT are marked."""
    stats = _stats(inputs, stats)
    models = [m for m in models if (m, condition) in inputs.runs]
    if not models:
        return None
    present: set[str] = set()
    for model in models:
        present.update(inputs.runs[(model, condition)].metrics.get("present_classes", []) or [])
    body = []
    for name in SEMANTIC_CLASSES:
        cells = metric_cells(stats, models, models, class_iou_key(name), condition)
        label = name if (name in present or not present) else f"{name} (absent from GT)"
        body.append([label, *(cells[m] for m in models)])
    for key in ("miou", "miou_present"):
        cells = metric_cells(stats, models, models, key, condition)
        body.append([f"**{METRICS[key].label}**", *(cells[m] for m in models)])
    header = ["Class", *(f"{display_name(m)} IoU (%) \u2191" for m in models)]
    return MarkdownTable(header=header, rows=body, align=["l", *("r" for _ in models)])
