"""``reports/summary.json``: every number of the report in one machine-readable file.

Values are fractions in [0, 1] as in the metrics contract (the README prints percent);
resilience rates are ratios (1.0 = 100 %, may exceed 1). Layout::

    {"schema": "reliocc-report/1", "models": [...], "conditions": [...],
     "metrics":    {model: {condition: {<scalar metric>: float | null, "per_class_iou": {...},
                                         "present_classes": [...], "undefined": {...}, "num_voxels": int}}},
     "resilience": {model: {"rates": {condition: {metric: rr}}, "mrr": {metric: mean rr}}},
     "stereo":     {condition: {"within_5pct", "coverage", "median_relative_error", "pixels"}},  (incl. train+calib)
     "reading": {...}, "missing": [...], "provenance": {...}}
"""

from __future__ import annotations

import math

from reliocc.report.catalog import CLEAN, SCALAR_METRICS, condition_order
from reliocc.report.inputs import ReportInputs
from reliocc.report.resilience import resilience_table

SCHEMA = "reliocc-report/1"


def _finite_or_none(value: float) -> float | None:
    return value if math.isfinite(value) else None


def metrics_block(inputs: ReportInputs) -> dict:
    """model -> condition -> the scalars, per-class IoU, present classes and undefined reasons."""
    block: dict = {}
    for (model, condition), run in sorted(inputs.runs.items()):
        entry = {k: _finite_or_none(run.value(k)) for k in SCALAR_METRICS if k in run.metrics}
        entry["per_class_iou"] = {k: _finite_or_none(v) for k, v in run.metrics.get("per_class_iou", {}).items()}
        for key in ("present_classes", "undefined", "num_voxels", "definitions_version"):
            if key in run.metrics:
                entry[key] = run.metrics[key]
        block.setdefault(model, {})[condition] = entry
    return block


def resilience_block(inputs: ReportInputs) -> dict:
    """model -> {"rates": condition -> metric -> RR, "mrr": metric -> mRR}, for models with clean and a corruption."""
    block: dict = {}
    for model in inputs.roles.order(inputs.models):
        conditions = [c for m, c in inputs.runs if m == model]
        if CLEAN not in conditions or len(conditions) < 2:
            continue
        values = {c: {k: inputs.runs[(model, c)].value(k) for k in SCALAR_METRICS} for c in conditions}
        rates, mrr = resilience_table(values, SCALAR_METRICS)
        block[model] = {
            "rates": {c: {k: _finite_or_none(v) for k, v in rates[c].items()} for c in condition_order(rates)},
            "mrr": {k: _finite_or_none(v) for k, v in mrr.items()},
        }
    return block


def stereo_block(inputs: ReportInputs) -> dict:
    """Split or condition -> the ``total`` of its stereo diagnostics (fractions, null when undefined)."""
    return {
        name: {k: (_finite_or_none(float(v)) if isinstance(v, float) else v) for k, v in doc["total"].items()}
        for name, doc in sorted(inputs.stereo.items())
    }


def build_summary(inputs: ReportInputs, *, reading: dict, missing: list[str], provenance: dict) -> dict:
    """The whole summary document (JSON-ready)."""
    return {
        "schema": SCHEMA,
        "units": "metrics as fractions in [0, 1]; resilience rates as ratios corrupted / clean (1.0 = 100 %)",
        "models": inputs.roles.order(inputs.models),
        "conditions": condition_order(inputs.conditions),
        "metrics": metrics_block(inputs),
        "resilience": resilience_block(inputs),
        "stereo": stereo_block(inputs),
        "reading": reading,
        "missing": missing,
        "provenance": provenance,
    }
