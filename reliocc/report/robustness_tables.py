"""Robustness tables: a metric per model and condition, resilience rates and their mean (mRR), the corruption
summary (mCE and mRR per model), and the stereo diagnostics per condition beside the models' metrics; every value
with its interval (``reliocc.report.cells``: ``x ± h``, bold on the resolved best only).

A rate's interval is the street-jackknife t interval of the paired ratio corrupted / clean (``Stats.rate``); mRR's
that of RoboBEV's mean of the rates (``Stats.mean_rate``); mCE's that of the mean of the corruption errors
(``Stats.mean_corruption_error``), every ratio paired (the same street left out of every run).
"""

from __future__ import annotations

from collections.abc import Sequence

import math

from reliocc.report.catalog import (
    BASELINE,
    CLEAN,
    MCE_METRICS,
    METRICS,
    NOT_COMPARABLE_MARK,
    OTHER_NETWORK_MARK,
    PRIOR,
    PROPOSED,
    STEREO_COLUMNS,
    condition_order,
    display_name,
)
from reliocc.report.cells import cell, format_percent, resolved_best
from reliocc.report.estimates import FRACTION, Quantity
from reliocc.report.inputs import ReportInputs
from reliocc.report.intervals import Stats
from reliocc.report.tables import MarkdownTable, metric_cells, model_cell


def robustness_models(inputs: ReportInputs) -> list[str]:
    """Models evaluated under at least one corrupted condition, in catalog order."""
    return [m for m in inputs.roles.order(inputs.models) if any(c != CLEAN for mm, c in inputs.runs if mm == m)]


def rate_mark(stats: Stats, model: str, metric: str, conditions: Sequence[str]) -> str:
    """The mark of a rate (or mean of rates) of ``model`` over ``conditions`` and clean: :data:`NOT_COMPARABLE_MARK`
    when its argmax differs from its base's under any of them, :data:`OTHER_NETWORK_MARK` when it is another
    network than the baseline, else none (error-set metrics only)."""
    marks = {stats.argmax.mark(model, metric, c) for c in (CLEAN, *conditions)}
    return next((m for m in (NOT_COMPARABLE_MARK, OTHER_NETWORK_MARK) if m in marks), "")


def _column(stats: Stats, quantities: Sequence[Quantity], metric: str, models: Sequence[str],
            conditions: Sequence[Sequence[str]]) -> list[str]:
    """Cells of one column of rates ``quantities`` (one per model of ``models``, over ``conditions[i]``), bold on the
    resolved best; an error-set metric of a calibrator whose argmax changed is marked and never compared, of another
    network marked (:func:`rate_mark`)."""
    marks = [rate_mark(stats, m, metric, c) for m, c in zip(models, conditions)]
    comparable = [i for i, mark in enumerate(marks) if mark != NOT_COMPARABLE_MARK]
    flags = resolved_best(stats, [quantities[i] for i in comparable], metric, METRICS[metric].higher_is_better,
                          unit=FRACTION)
    bold = dict(zip(comparable, flags))
    return [cell(stats.estimate(q), bold.get(i, False)) + (f" {marks[i]}" if marks[i] and math.isfinite(q.point) else "")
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
    rates = {c: _column(stats, [stats.rate(m, c, metric) for m in models], metric, models, [[c]] * len(models))
             for c in corrupted}
    spans = [_corrupted(inputs, m) for m in models]
    mrr = _column(stats, [stats.mean_rate(m, span, metric) for m, span in zip(models, spans)], metric, models, spans)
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
    spans = [_corrupted(inputs, m) for m in models]
    columns = {k: _column(stats, [stats.mean_rate(m, span, k) for m, span in zip(models, spans)], k, models, spans)
               for k in metrics}
    body = [[model_cell(m, inputs.roles), *(columns[k][i] for k in metrics)] for i, m in enumerate(models)]
    header = ["Method", *(f"mRR {METRICS[k].label} (%) {METRICS[k].arrow}" for k in metrics)]
    return MarkdownTable(header=header, rows=body, align=["l", *("r" for _ in metrics)])


def corruption_summary_models(inputs: ReportInputs, baseline: str = BASELINE) -> list[str]:
    """The rows of the corruption summary: every model with clean and corrupted runs, then the references (their
    clean run stands for every condition: they read no image); none without the baseline's corrupted runs."""
    if not baseline_corruptions(inputs, baseline):
        return []
    models = [m for m in robustness_models(inputs) if (m, CLEAN) in inputs.runs]
    return models + [m for m in inputs.roles.references if (m, CLEAN) in inputs.runs and m not in models]


def baseline_corruptions(inputs: ReportInputs, baseline: str = BASELINE) -> list[str]:
    """The corrupted conditions of the baseline: what every model's mCE is taken over."""
    return condition_order({c for m, c in inputs.runs if m == baseline and c != CLEAN})


def summary_conditions(inputs: ReportInputs, model: str, baseline: str = BASELINE) -> list[str]:
    """The corrupted conditions of ``model``'s mRR: its own (a reference: the baseline's)."""
    return baseline_corruptions(inputs, baseline) if model in inputs.roles.references else _corrupted(inputs, model)


def corruption_summary_table(inputs: ReportInputs, metrics: Sequence[str] = MCE_METRICS, stats: Stats | None = None,
                             baseline: str = BASELINE) -> MarkdownTable | None:
    """Per model (rows): mCE of each metric against ``baseline`` (RoboBEV: the mean over corruption types of
    sum_l (1 - metric) / the baseline's), then mRR (RoboBEV's mean of the resilience rates); None without the
    baseline's corrupted runs. Bold on the resolved best (lowest mCE, highest mRR) among the non-references."""
    stats = stats if stats is not None else Stats(inputs)
    models = corruption_summary_models(inputs, baseline)
    if not models:
        return None
    corrupted = baseline_corruptions(inputs, baseline)
    compared = [i for i, m in enumerate(models) if m not in inputs.roles.references]
    columns = []
    for metric in metrics:
        quantities = [stats.mean_corruption_error(m, corrupted, metric, baseline) for m in models]
        flags = dict(zip(compared, resolved_best(stats, [quantities[i] for i in compared], metric,
                                                 not METRICS[metric].higher_is_better, unit=FRACTION)))
        columns.append([cell(stats.estimate(q), flags.get(i, False)) for i, q in enumerate(quantities)])
    for metric in metrics:
        quantities = [stats.mean_rate(m, summary_conditions(inputs, m, baseline), metric) for m in models]
        flags = dict(zip(compared, resolved_best(stats, [quantities[i] for i in compared], metric,
                                                 METRICS[metric].higher_is_better, unit=FRACTION)))
        columns.append([cell(stats.estimate(q), flags.get(i, False)) for i, q in enumerate(quantities)])
    header = ["Method", *(f"mCE {METRICS[k].label} (%) \u2193" for k in metrics),
              *(f"mRR {METRICS[k].label} (%) {METRICS[k].arrow}" for k in metrics)]
    body = [[model_cell(m, inputs.roles), *(column[i] for column in columns)] for i, m in enumerate(models)]
    return MarkdownTable(header=header, rows=body, align=["l", *("r" for _ in header[1:])])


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
