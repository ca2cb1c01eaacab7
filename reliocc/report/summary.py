"""``reports/summary.json``: every number of the report in one machine-readable file.

Values are fractions in [0, 1] as in the metrics contract (the README prints percent);
resilience rates are ratios (1.0 = 100 %, may exceed 1). Every number is an interval object
``{"value", "low", "high"}`` (``low``/``high`` null without states), with ``"seeds": {"n", "mean", "sd",
"min", "max", "values"}`` when several training seeds were averaged. Layout::

    {"schema": "reliocc-report/2", "models": [...], "conditions": [...],
     "metrics":    {model: {condition: {<scalar metric>: interval, "per_class_iou": {class: interval},
                                         "present_classes": [...], "undefined": {...}, "num_voxels": int}}},
     "resilience": {model: {"rates": {condition: {metric: interval + "verdict"}}, "mrr": {metric: interval}}},
     "differences": [{"candidate", "reference", "metric", "kind", "value", "low", "high", "verdict"}],
     "bootstrap": {"replicates", "seed", "level", "generator", "scan_sets": [{"streets", "scans"}], ...},
     "stereo":     {condition: {"within_5pct", "coverage", "median_relative_error", "pixels"}},  (incl. train+calib)
     "reading": {...}, "missing": [...], "provenance": {...}}
"""

from __future__ import annotations

import math

from reliocc.report.catalog import (
    BASELINE,
    CLEAN,
    METHOD_COLUMNS,
    PAPER_COLUMNS,
    PROPOSED,
    SCALAR_METRICS,
    condition_order,
)
from reliocc.report.inputs import ReportInputs
from reliocc.report.intervals import Stats, class_iou_key

SCHEMA = "reliocc-report/2"


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


def metrics_block(inputs: ReportInputs, stats: Stats) -> dict:
    """model -> condition -> the scalars and per-class IoUs as intervals, present classes and undefined reasons."""
    block: dict = {}
    for (model, condition), run in sorted(inputs.runs.items()):
        entry = {k: stats.value((model, condition), k).as_dict() for k in SCALAR_METRICS if k in run.metrics}
        entry["per_class_iou"] = {name: stats.value((model, condition), class_iou_key(name)).as_dict()
                                  for name in run.metrics.get("per_class_iou", {})}
        for key in ("present_classes", "undefined", "num_voxels", "definitions_version"):
            if key in run.metrics:
                entry[key] = run.metrics[key]
        block.setdefault(model, {})[condition] = entry
    return block


def resilience_block(inputs: ReportInputs, stats: Stats) -> dict:
    """model -> {"rates": condition -> metric -> RR with interval and verdict against 1, "mrr": metric -> mRR},
    for models with clean and a corruption."""
    block: dict = {}
    for model in inputs.roles.order(inputs.models):
        conditions = condition_order({c for m, c in inputs.runs if m == model} - {CLEAN})
        if (model, CLEAN) not in inputs.runs or not conditions:
            continue
        rates: dict = {}
        for condition in conditions:
            for key in (k for k in SCALAR_METRICS if k in inputs.runs[(model, condition)].metrics):
                estimate, _, _, verdict = stats.judge(stats.rate(model, condition, key), key, null=1.0)
                rates.setdefault(condition, {})[key] = {**estimate.as_dict(), "verdict": verdict}
        mrr = {k: stats.estimate(stats.mean_rate(model, conditions, k)).as_dict() for k in SCALAR_METRICS
               if k in inputs.runs[(model, CLEAN)].metrics}
        block[model] = {"rates": rates, "mrr": mrr}
    return block


def standard_comparisons(inputs: ReportInputs, figure_models: tuple[str, ...] = (BASELINE, PROPOSED)) -> list:
    """The differences ``summary.json`` holds besides the reading's, as (candidate, reference, metric): each
    method - baseline on clean (the method tables' columns) and corrupted - clean of the models the robustness
    figures show (their bars and error bars)."""
    found = []
    models = [m for m in inputs.roles.order(inputs.models) if m not in inputs.roles.references]
    for model in models:
        if model != BASELINE and (model, CLEAN) in inputs.runs and (BASELINE, CLEAN) in inputs.runs:
            found += [((model, CLEAN), (BASELINE, CLEAN), k) for k in METHOD_COLUMNS]
    for model, condition in sorted(inputs.runs):
        if model in figure_models and condition != CLEAN and (model, CLEAN) in inputs.runs:
            found += [((model, condition), (model, CLEAN), k) for k in PAPER_COLUMNS]
    return found


def stereo_block(inputs: ReportInputs) -> dict:
    """Split or condition -> the ``total`` of its stereo diagnostics (fractions, null when undefined)."""
    return {
        name: {k: (_finite_or_none(float(v)) if isinstance(v, float) else v) for k, v in doc["total"].items()}
        for name, doc in sorted(inputs.stereo.items())
    }


def build_summary(inputs: ReportInputs, *, stats: Stats, differences: list[dict], reading: dict, missing: list[str],
                  provenance: dict) -> dict:
    """The whole summary document (JSON-ready); ``differences``: every difference the reading judged."""
    metrics, resilience = metrics_block(inputs, stats), resilience_block(inputs, stats)
    return {
        "schema": SCHEMA,
        "units": "metrics as fractions in [0, 1]; resilience rates as ratios corrupted / clean (1.0 = 100 %); every "
                 "number as {value, low, high}: the value and its percentile bootstrap interval (null: no states)",
        "models": inputs.roles.order(inputs.models),
        "conditions": condition_order(inputs.conditions),
        "metrics": metrics,
        "resilience": resilience,
        "differences": differences,
        "bootstrap": stats.facts(),
        "stereo": stereo_block(inputs),
        "reading": reading,
        "missing": missing,
        "provenance": provenance,
    }
