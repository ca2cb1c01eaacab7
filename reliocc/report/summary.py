"""``reports/summary.json``: every number of the report in one machine-readable file.

Values are fractions in [0, 1] as in the metrics contract (the README prints percent);
resilience rates are ratios (1.0 = 100 %, may exceed 1). Every number is an interval object
``{"value", "low", "high"}`` (``low``/``high`` null without states), with ``"seeds": {"n", "mean", "sd",
"min", "max", "values"}`` when several training seeds were averaged. A comparison carries its p-value,
verdict and family (``primary``, ``secondary``: with the Holm-adjusted p and verdict; ``exploratory``).
Layout::

    {"schema": "reliocc-report/4", "models": [...], "conditions": [...],
     "metrics":    {model: {condition: {<scalar metric>: interval, "per_class_iou": {class: interval},
                                         "present_classes": [...], "undefined": {...}, "num_voxels": int}}},
                   (every metric of reliocc.metrics.specs: IoU, mIoU, PRR, ECE, NLL, Brier, adaptive, class-wise
                    and by-range ECE, AUROC, FPR95, AURC, E-AURC, the relis PRR, the sigma rankings)
     "resilience": {model: {"rates": {condition: {metric: interval + "verdict"}}, "mrr": {metric: interval}}},
     "corruption_summary": {"baseline", "metrics": [...], "corruptions": {corruption: [condition, ...]},
                            "definition": {"ce", "mce", "rr", "mrr"},
                            "models": {model: {"mce": {metric: interval + "verdict"},
                                               "ce": {corruption: {metric: interval}},
                                               "mrr": {metric: interval + "verdict"},
                                               "rr": {corruption: {metric: interval}}}}},
     "argmax":     {model: {condition: {"base", "status", "evidence", ["detail"]}}},
                   (status: base, kept, changed, other network, reference, unknown: reliocc.report.comparability)
     "differences": [{"candidate", "reference", "metric", "kind", "value", "low", "high", "p", "verdict",
                      "family", ["adjusted_p", "adjusted_verdict"], ["seeds", "one_seed"],
                      ["error_sets": "same" | "differ", "comparable"]}],   (error-set metrics of two models)
     "families": {"alpha", "primary": {"tests", "resolved", "resolved_after_adjustment", "members": [...]},
                  "secondary": {...}},
     "non_inferiority": {"margins": {metric: {"margin", "scale"}}, "tests": [difference + family]},
     "robustness_claim": {"candidate", "reference", "conditions": {condition: {metric: entry}}, "mean": {metric: entry}},
     "attribution": {model: {condition: {metric: {"total", "images", "depth", "interaction", "cause"}}}},
     "variants": {model: {"<condition>@clean-stereo" | "<condition>@clean-images": {metric: interval}}},
     "pairwise": {table: [difference + family]},       (the rows of the ablation Tables 4 and 5, clean)
     "intervals": {"method", "level", "scan_sets": [{"streets", "scans"}], "seeds": {model: [...]}, ...,
                   "states_recompute": {"exact": [...], "coarsened": [...], "prr_bins": [...],
                                        "max_offset": {metric: {"absolute", "over_se"}}, "note"}},
     "stereo":     {condition: {"within_5pct", "coverage", "median_relative_error", "pixels"}},  (incl. train+calib)
     "reading": {...}, "missing": [...], "provenance": {...}}

NLL (nats) and the Brier score are given as they are, not as fractions. mCE and mRR are ratios (1.0 = 100 %); an
mCE's verdict is against 1 (the baseline's: "better" where its whole interval is below 1), an mRR's against 1 too
(a resolved loss under corruption is "worse" for a higher-is-better metric).
"""

from __future__ import annotations

import math

from reliocc.report.attribution import attribution_block
from reliocc.report.catalog import (
    ABLATION_OFFLINE_TABLE,
    ABLATION_ONLINE_TABLE,
    BASELINE,
    CLEAN,
    FIELD_COLUMNS,
    MCE_METRICS,
    METHOD_COLUMNS,
    METRICS,
    PAPER_COLUMNS,
    PROPOSED,
    RELIABILITY_COLUMNS,
    SCALAR_METRICS,
    condition_order,
)
from reliocc.metrics.bootstrap import Interval
from reliocc.metrics.bootstrap import verdict as interval_verdict
from reliocc.report.estimates import Quantity
from reliocc.report.inputs import ReportInputs
from reliocc.report.intervals import Stats, class_iou_key
from reliocc.report.resilience import by_corruption
from reliocc.report.robustness_claim import robustness_block
from reliocc.report.robustness_tables import baseline_corruptions, corruption_summary_models, summary_conditions
from reliocc.report.verdicts import Comparison, Judge
from reliocc.report.wording import compare

SCHEMA = "reliocc-report/4"
CORRUPTION_DEFINITION = {
    "ce": "CE_i = sum over the severities l of corruption i of (1 - metric) of the model / that of the baseline "
          "(RoboBEV's CE with NDS, Robo3D's with mIoU)",
    "mce": "mCE = the mean of CE_i over the baseline's corruption types (the baseline's is exactly 1)",
    "rr": "RR_i = sum_l metric_{i,l} / (L metric_clean), the mean of the severities' resilience rates",
    "mrr": "mRR = the mean of RR_i over the corruption types",
    "intervals": "street-jackknife t of the same ratio and means on the leave-one-street-out values, paired",
}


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


def variants_block(inputs: ReportInputs, stats: Stats) -> dict:
    """model -> attribution variant (``<condition>@clean-stereo`` / ``@clean-images``) -> the paper's 6 columns as
    intervals (the runs behind ``attribution``)."""
    block: dict = {}
    for (model, name), run in sorted(inputs.variants.items()):
        block.setdefault(model, {})[name] = {k: stats.value((model, name), k).as_dict() for k in PAPER_COLUMNS
                                             if k in run.metrics}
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
                quantity = stats.rate(model, condition, key)
                judged = stats.judge(quantity, key, null=1.0, kind="ratio")
                rates.setdefault(condition, {})[key] = {**stats.estimate(quantity).as_dict(), "p": judged.as_dict()["p"],
                                                        "verdict": judged.verdict}
        mrr = {k: stats.estimate(stats.mean_rate(model, conditions, k)).as_dict() for k in SCALAR_METRICS
               if k in inputs.runs[(model, CLEAN)].metrics}
        block[model] = {"rates": rates, "mrr": mrr}
    return block


def _judged(stats: Stats, quantity: Quantity, higher_is_better: bool) -> dict:
    """An interval of a ratio with its verdict against 1 in the direction ``higher_is_better``."""
    estimate = stats.estimate(quantity)
    verdict = interval_verdict(Interval(estimate.value, estimate.low, estimate.high), higher_is_better, null=1.0)
    return {**estimate.as_dict(), "verdict": verdict}


def corruption_summary_block(inputs: ReportInputs, stats: Stats, baseline: str = BASELINE) -> dict:
    """mCE and mRR (RoboBEV's definitions, ``reliocc.report.resilience``) of every model against ``baseline``, with
    the per-corruption CE and RR behind them; empty without the baseline's corrupted runs."""
    models = corruption_summary_models(inputs, baseline)
    if not models:
        return {}
    corrupted = baseline_corruptions(inputs, baseline)
    groups = by_corruption(corrupted)
    block: dict = {"baseline": baseline, "metrics": list(MCE_METRICS), "corruptions": groups,
                   "definition": CORRUPTION_DEFINITION, "models": {}}
    for model in models:
        own = by_corruption(summary_conditions(inputs, model, baseline))
        block["models"][model] = {
            "mce": {k: _judged(stats, stats.mean_corruption_error(model, corrupted, k, baseline), False)
                    for k in MCE_METRICS},
            "ce": {name: {k: stats.estimate(stats.corruption_error(model, members, k, baseline)).as_dict()
                          for k in MCE_METRICS} for name, members in groups.items()},
            "mrr": {k: _judged(stats, stats.mean_rate(model, [c for m in own.values() for c in m], k),
                               METRICS[k].higher_is_better) for k in MCE_METRICS},
            "rr": {name: {k: stats.estimate(stats.mean_rate(model, members, k)).as_dict() for k in MCE_METRICS}
                   for name, members in own.items()},
        }
    return block


def annotate_error_sets(differences: list[dict], stats: Stats) -> list[dict]:
    """Each difference of an error-set metric (PRR, AUROC, FPR95, E-AURC) between two models with whether their error
    sets are the same (both keep the baseline's argmax) and whether they are compared (``comparability``)."""
    out = []
    for d in differences:
        a = (d["candidate"]["model"], d["candidate"]["condition"])
        b = (d["reference"]["model"], d["reference"]["condition"])
        found = stats.argmax.pair(a, b, d["metric"]) if a[0] and b[0] else None
        out.append({**d, **found} if found else d)
    return out


def standard_comparisons(inputs: ReportInputs, figure_models: tuple[str, ...] = (BASELINE, PROPOSED)) -> list:
    """The differences ``summary.json`` holds besides the reading's, as (candidate, reference, metric): each
    method - baseline on clean (the method tables' columns and their field-metrics companions) and corrupted - clean
    of the models the robustness figures show (their bars and error bars)."""
    found = []
    models = [m for m in inputs.roles.order(inputs.models) if m not in inputs.roles.references]
    for model in models:
        if model != BASELINE and (model, CLEAN) in inputs.runs and (BASELINE, CLEAN) in inputs.runs:
            found += [((model, CLEAN), (BASELINE, CLEAN), k) for k in (*METHOD_COLUMNS, *FIELD_COLUMNS)]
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


def pairwise_block(inputs: ReportInputs, judge: Judge) -> dict:
    """Table key -> every pair of rows of the ablation Tables 4 and 5 on clean (later row - earlier row) in their
    reliability columns, with interval, p and verdict: what their bold and "level with" rest on."""
    block: dict = {}
    families = judge.families_of_tests()
    for spec in (ABLATION_ONLINE_TABLE, ABLATION_OFFLINE_TABLE):
        rows = [m for m in spec.rows if (m, CLEAN) in inputs.runs]
        found = []
        for i, reference in enumerate(rows):
            for candidate in rows[i + 1:]:
                for metric in RELIABILITY_COLUMNS:
                    d = judge.difference(compare(inputs, metric, (reference, CLEAN), (candidate, CLEAN)))
                    if d is not None:
                        found.append(families.annotate(d))
        if found:
            block[spec.key] = found
    return block


def non_inferiority_block(inputs: ReportInputs, judge: Judge) -> dict:
    """The declared margins and every accuracy non-inferiority test: ReliOcc against the baseline under every
    condition (the claim's), and every other model against the baseline on clean (exploratory)."""
    families = judge.families_of_tests()
    tests = []
    pairs = [((BASELINE, c), (PROPOSED, c)) for c in condition_order(inputs.conditions)]
    pairs += [((BASELINE, CLEAN), (m, CLEAN)) for m in inputs.roles.order(inputs.models)
              if m not in (BASELINE, PROPOSED) and m not in inputs.roles.references]
    for reference, candidate in pairs:
        for metric in judge.families.margins:
            c: Comparison = compare(inputs, metric, reference, candidate)
            found = judge.non_inferiority(c)
            if found is not None:
                tests.append(families.annotate(found))
    return {"margins": {k: m.as_dict() for k, m in sorted(judge.families.margins.items())}, "tests": tests}


def build_summary(inputs: ReportInputs, *, stats: Stats, judge: Judge, reading: dict, missing: list[str],
                  provenance: dict) -> dict:
    """The whole summary document (JSON-ready). ``judge``'s differences are read last: every block before adds
    the comparisons it judged."""
    metrics, resilience = metrics_block(inputs, stats), resilience_block(inputs, stats)
    robustness = robustness_block(judge)
    attribution = attribution_block(judge, [m for m in (BASELINE, PROPOSED) if m in inputs.models])
    pairwise = {k: annotate_error_sets(v, stats) for k, v in pairwise_block(inputs, judge).items()}
    non_inferiority = non_inferiority_block(inputs, judge)
    return {
        "schema": SCHEMA,
        "units": "metrics as fractions in [0, 1] (NLL in nats and the Brier score as they are); resilience rates, "
                 "mCE and mRR as ratios (1.0 = 100 %); every "
                 "number as {value, low, high}: the value and its street-jackknife t interval (null: no states)",
        "models": inputs.roles.order(inputs.models),
        "conditions": condition_order(inputs.conditions),
        "metrics": metrics,
        "resilience": resilience,
        "corruption_summary": corruption_summary_block(inputs, stats),
        "argmax": stats.argmax.as_dict(),
        "differences": annotate_error_sets(judge.differences(), stats),
        "families": judge.families_of_tests().as_dict(),
        "non_inferiority": non_inferiority,
        "robustness_claim": robustness,
        "attribution": attribution,
        "variants": variants_block(inputs, stats),
        "pairwise": pairwise,
        "intervals": stats.facts(),
        "stereo": stereo_block(inputs),
        "reading": reading,
        "missing": missing,
        "provenance": provenance,
    }
