"""Robustness tables: a metric per model and condition, resilience rates and their mean (mRR), and the
stereo diagnostics per condition beside the models' metrics; every value with its interval
(``reliocc.report.cells``: ``x ± h``, bold on the resolved best only).

A rate's interval is the percentile interval of the paired per-replicate ratio corrupted / clean
(``Stats.rate``); mRR's that of the per-replicate mean of the rates (``Stats.mean_rate``).
"""

from __future__ import annotations

from collections.abc import Sequence

from reliocc.report.catalog import (
    BASELINE,
    CLEAN,
    METRICS,
    PRIOR,
    PROPOSED,
    STEREO_COLUMNS,
    condition_order,
    display_name,
    prr_comparable,
)
from reliocc.report.cells import cell, format_percent, resolved_best
from reliocc.report.estimates import Quantity
from reliocc.report.inputs import ReportInputs
from reliocc.report.intervals import Stats
from reliocc.report.tables import NOT_COMPARABLE_MARK, MarkdownTable, metric_cells, model_cell


def robustness_models(inputs: ReportInputs) -> list[str]:
    """Models evaluated under at least one corrupted condition, in catalog order."""
    return [m for m in inputs.roles.order(inputs.models) if any(c != CLEAN for mm, c in inputs.runs if mm == m)]


def _column(stats: Stats, quantities: Sequence[Quantity], metric: str, models: Sequence[str]) -> list[str]:
    """Cells of one column of ``quantities`` (one per model of ``models``), bold on the resolved best; a PRR that
    is not comparable (``catalog.PRR_NOT_COMPARABLE``) is marked and never compared."""
    comparable = [i for i, m in enumerate(models) if prr_comparable(m, metric)]
    flags = resolved_best(stats, [quantities[i] for i in comparable], metric, METRICS[metric].higher_is_better)
    bold = dict(zip(comparable, flags))
    return [cell(stats.estimate(q), bold.get(i, False)) + ("" if i in bold else f" {NOT_COMPARABLE_MARK}")
            for i, q in enumerate(quantities)]


def _corrupted(inputs: ReportInputs, model: str) -> list[str]:
    return condition_order({c for m, c in inputs.runs if m == model and c != CLEAN})


def robustness_tables(inputs: ReportInputs, metric: str, stats: Stats | None = None) -> tuple[MarkdownTable, MarkdownTable] | None:
    """For one metric: (values per model x condition with mRR, resilience rate per condition).

    Bold marks the resolved best model per condition column (and per mRR column, where for a
    lower-is-better metric the lowest rate is best).
    """
    stats = stats if stats is not None else Stats(inputs)
    models = robustness_models(inputs)
    conditions = condition_order({c for m, c in inputs.runs if m in models})
    if not models or len(conditions) < 2:
        return None
    spec = METRICS[metric]
    corrupted = [c for c in conditions if c != CLEAN]
    values = {c: metric_cells(stats, models, models, metric, c) for c in conditions}
    rates = {c: _column(stats, [stats.rate(m, c, metric) for m in models], metric, models) for c in corrupted}
    mrr = _column(stats, [stats.mean_rate(m, _corrupted(inputs, m), metric) for m in models], metric, models)
    value_rows = [[model_cell(m, inputs.roles), *(values[c][m] for c in conditions), mrr[i]] for i, m in enumerate(models)]
    rate_rows = [[model_cell(m, inputs.roles), *(rates[c][i] for c in corrupted), mrr[i]] for i, m in enumerate(models)]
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


def mrr_table(inputs: ReportInputs, metrics: Sequence[str], stats: Stats | None = None) -> MarkdownTable | None:
    """Mean resilience rate per model (rows) and metric (columns), over the corrupted conditions."""
    stats = stats if stats is not None else Stats(inputs)
    models = [m for m in robustness_models(inputs) if (m, CLEAN) in inputs.runs]
    if not models:
        return None
    columns = {k: _column(stats, [stats.mean_rate(m, _corrupted(inputs, m), k) for m in models], k, models)
               for k in metrics}
    body = [[model_cell(m, inputs.roles), *(columns[k][i] for k in metrics)] for i, m in enumerate(models)]
    header = ["Method", *(f"mRR {METRICS[k].label} (%) {METRICS[k].arrow}" for k in metrics)]
    return MarkdownTable(header=header, rows=body, align=["l", *("r" for _ in metrics)])


CONDITION_MODEL_METRICS = ("iou", "miou", "prr_sem", "ece_sem")
"""Per condition, these metrics of each compared model beside the stereo diagnostics."""
CONDITION_REFERENCE_METRICS = ("iou", "miou")
"""Per condition, these metrics of the reference predictor (the prior)."""


def stereo_condition_table(
    inputs: ReportInputs, models: Sequence[str] = (BASELINE, PROPOSED), reference: str = PRIOR,
    stats: Stats | None = None,
) -> MarkdownTable | None:
    """Per condition (rows): the stereo diagnostics of its val frames (no interval: no per-scan states), then
    accuracy and reliability of ``models`` and the accuracy of ``reference`` (its clean run where the condition
    has none: it reads no image), with intervals. Models without any run are left out; no bold (the rows are
    conditions, not methods)."""
    stats = stats if stats is not None else Stats(inputs)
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
            row += [cell(stats.value((model, condition), k)) for k in CONDITION_MODEL_METRICS]
        if has_reference:
            ref = (reference, condition if (reference, condition) in inputs.runs else CLEAN)
            row += [cell(stats.value(ref, k)) for k in CONDITION_REFERENCE_METRICS]
        body.append(row)
    return MarkdownTable(header=header, rows=body, align=["l", *("r" for _ in header[1:])])
