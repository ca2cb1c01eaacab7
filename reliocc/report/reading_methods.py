"""The reading's paragraphs on methods: mean resilience rates, the online methods, the sanity check against
the trivial predictors, and the offline calibrators (with the paper's Table 3, ``reliocc.report.paper``).

A "best" is the best point value; whether it is resolved (judged better than every other method of the
group by the judge) is said beside it.
"""

from __future__ import annotations

import math
from collections.abc import Sequence

from reliocc.report.catalog import (
    ACCURACY_METRICS,
    BASELINE,
    CLEAN,
    METRICS,
    OFFLINE_TABLE,
    ONLINE_TABLE,
    PAPER_COLUMNS,
    PROPOSED,
    PROPOSED_OFFLINE,
    PRR_NOT_COMPARABLE,
    RELIABILITY_COLUMNS,
    prr_comparable,
)
from reliocc.report.inputs import ReportInputs
from reliocc.report.paper import paper_best
from reliocc.report.resilience import resilience_table
from reliocc.report.verdicts import BETTER, MISSING, WORSE, Judge, accuracy_moved
from reliocc.report.wording import compare, num, pct, short


def resilience_sentence(inputs: ReportInputs, facts: dict) -> str | None:
    models = [m for m in inputs.roles.order(inputs.models) if (m, CLEAN) in inputs.runs
              and any(c != CLEAN for mm, c in inputs.runs if mm == m)]
    if not models:
        return None
    mrr = {}
    for model in models:
        values = {c: {k: inputs.runs[(model, c)].value(k) for k in PAPER_COLUMNS} for mm, c in inputs.runs if mm == model}
        mrr[model] = resilience_table(values, PAPER_COLUMNS)[1]
    ranges = {}
    for metric in PAPER_COLUMNS:
        finite = [mrr[m][metric] for m in models if math.isfinite(mrr[m][metric])]
        if finite:
            ranges[metric] = (min(finite), max(finite))
    if not ranges:
        return None
    facts["resilience_ranges"] = {k: list(v) for k, v in ranges.items()}
    parts = [f"{METRICS[k].label} {100 * lo:.1f}\u2013{100 * hi:.1f} %" for k, (lo, hi) in ranges.items()]
    return (f"**Mean resilience rates** (metric under corruption / clean; RoboBEV's mean over the corruption types of the mean over their severities), "
            f"range over the {len(models)} models with clean and corrupted runs, per metric: " + "; ".join(parts)
            + ". For ECE a rate above 100 % means calibration got worse.")


def _comparable(judge: Judge | None, model: str, metric: str) -> bool:
    """Whether ``model``'s clean ``metric`` is ranked: False for an error-set metric (PRR, AUROC, FPR95, E-AURC) of a
    calibrator whose argmax differs from its base's, as measured for the tables (``Stats.argmax``); the static rule
    (``catalog.PRR_NOT_COMPARABLE``) for a judge without states."""
    stats = getattr(judge, "stats", None)
    if stats is None:
        return prr_comparable(model, metric)
    return stats.argmax.comparable(model, metric, CLEAN)


def _clean_values(inputs: ReportInputs, models: Sequence[str], metric: str,
                  judge: Judge | None = None) -> list[tuple[str, float]]:
    """(model, clean value) of the models with a finite value, leaving out an error-set metric that is not
    comparable (:func:`_comparable`)."""
    scored = [(m, inputs.runs[(m, CLEAN)].value(metric)) for m in models
              if (m, CLEAN) in inputs.runs and _comparable(judge, m, metric)]
    return [(m, v) for m, v in scored if math.isfinite(v)]


def _why_not_comparable(judge: Judge | None, model: str) -> str:
    stats = getattr(judge, "stats", None)
    reason = stats.argmax.status(model, CLEAN).reason if stats is not None else ""
    return reason or PRR_NOT_COMPARABLE.get(model, "its argmax differs from its base's")


def _best_of(inputs: ReportInputs, models: Sequence[str], metric: str,
             judge: Judge | None = None) -> tuple[str, float] | None:
    scored = _clean_values(inputs, models, metric, judge)
    if not scored:
        return None
    pick = max if METRICS[metric].higher_is_better else min
    return pick(scored, key=lambda mv: mv[1])


def _rank(inputs: ReportInputs, models: Sequence[str], metric: str, model: str,
          judge: Judge | None = None) -> tuple[int, int] | None:
    scored = _clean_values(inputs, models, metric, judge)
    if model not in dict(scored):
        return None
    ordered = sorted(scored, key=lambda mv: -mv[1] if METRICS[metric].higher_is_better else mv[1])
    return [m for m, _ in ordered].index(model) + 1, len(ordered)


def sanity_paragraph(inputs: ReportInputs, judge: Judge) -> str | None:
    refs = [r for r in inputs.roles.references if (r, CLEAN) in inputs.runs]
    if (BASELINE, CLEAN) not in inputs.runs or not refs:
        return None
    beaten, lost = [], []
    for ref in refs:
        for metric in ACCURACY_METRICS:
            c = compare(inputs, metric, (ref, CLEAN), (BASELINE, CLEAN))
            text = f"{METRICS[metric].label} {num(c.candidate_value)} vs {pct(c.reference_value)} ({short(ref)})"
            (beaten if judge.verdict(c) == BETTER else lost).append(text)
    if not lost:
        return "**Sanity check:** the baseline is above the trivial predictors: " + "; ".join(beaten) + "."
    return (
        "**Sanity check FAILED:** the baseline is not above the trivial predictors in "
        + "; ".join(lost)
        + ". It has not learned more than they know, so its reliability numbers say little."
    )


def _paper_sentence(inputs: ReportInputs, methods: Sequence[str], facts: dict, judge: Judge | None = None) -> str | None:
    parts = []
    block = {}
    for metric in RELIABILITY_COLUMNS:
        here = _best_of(inputs, methods, metric, judge)
        if here is None:
            continue
        theirs = paper_best(metric, [m for m, _ in _clean_values(inputs, methods, metric, judge)])
        if not theirs:
            continue
        block[metric] = {"here": here[0], "paper": theirs}
        agree = [fw for fw, m in theirs.items() if m == here[0]]
        verdict = ("agrees" if len(agree) == len(theirs)
                   else f"agrees with {agree[0]} only" if agree else "differs")
        by_method: dict[str, list[str]] = {}
        for framework, method in theirs.items():
            by_method.setdefault(method, []).append(framework)
        paper_text = ", ".join(f"{short(m)} ({' and '.join(fws)})" for m, fws in by_method.items())
        parts.append(f"{METRICS[metric].label}: here {short(here[0])}, the paper {paper_text}: {verdict}")
    if not parts:
        return None
    facts["paper"] = block
    return ("Against the paper's Table 3, best of the same calibrators (encoded in `reliocc.report.paper`): "
            + "; ".join(parts) + ".")


def offline_paragraph(inputs: ReportInputs, judge: Judge) -> tuple[str | None, dict]:
    methods = [m for m in OFFLINE_TABLE.rows if m != BASELINE and (m, CLEAN) in inputs.runs]
    base = inputs.get(BASELINE, CLEAN)
    if not methods:
        return None, {}
    facts: dict = {"best": {}}
    parts = []
    for metric in RELIABILITY_COLUMNS:
        best = _best_of(inputs, methods, metric, judge)
        if best is None:
            continue
        facts["best"][metric] = best[0]
        facts.setdefault("best_unresolved_against", {})[metric] = unresolved_against(inputs, judge, methods, metric, best[0])
        ref = f", baseline {pct(base.value(metric))}" if base else ""
        parts.append(f"{METRICS[metric].label}: {short(best[0])} ({pct(best[1])}{ref}; "
                     f"{_resolution(inputs, judge, methods, metric, best[0])})")
    text = "**Offline calibration:** best value per metric: " + "; ".join(parts) + "."
    for model in (m for m in methods if not _comparable(judge, m, "prr_sem")):
        values = ", ".join(f"{METRICS[k].label} {pct(inputs.runs[(model, CLEAN)].value(k))}"
                           for k in ("prr_sem", "prr_geo"))
        text += f" {short(model)}'s PRR ({values}) is left out of these bests: {_why_not_comparable(judge, model)}."
        facts.setdefault("prr_not_comparable", []).append(model)
    if base is not None:
        ece = {m: judge.verdict(compare(inputs, "ece_sem", (BASELINE, CLEAN), (m, CLEAN))) for m in methods}
        worse = [m for m in methods if ece[m] == WORSE]
        not_better = [m for m in methods if ece[m] not in (BETTER, WORSE, MISSING)]
        changed = [m for m in methods if any(
            accuracy_moved(judge, compare(inputs, k, (BASELINE, CLEAN), (m, CLEAN))) for k in ACCURACY_METRICS)]
        facts["raised_ece_sem"], facts["accuracy_changed"] = worse, changed
        if worse:
            text += " ECE_sem rose above the uncalibrated baseline's with: " + ", ".join(short(m) for m in worse) + "."
        if not_better:
            text += " ECE_sem change not resolved with: " + ", ".join(short(m) for m in not_better) + "."
        if not worse and not not_better:
            text += " Every method lowered ECE_sem below the uncalibrated baseline's (resolved)."
        if changed:
            text += " Accuracy changed (resolved) with: " + ", ".join(short(m) for m in changed) + "."
        kept = [m for m in methods if m not in changed]
        if kept:
            text += " Accuracy change not resolved with: " + ", ".join(short(m) for m in kept) + "."
    rank = _rank(inputs, methods, "ece_sem", PROPOSED_OFFLINE, judge)
    if rank is not None:
        prr_rank = _rank(inputs, methods, "prr_sem", PROPOSED_OFFLINE, judge)
        text += f" ReliOcc's offline calibration ranks {rank[0]} of {rank[1]} by ECE_sem"
        text += f" and {prr_rank[0]} of {prr_rank[1]} by PRR_sem." if prr_rank else "."
        facts["reliocc_cal_rank_ece_sem"] = rank[0]
    paper = _paper_sentence(inputs, methods, facts, judge)
    return (text + (f" {paper}" if paper else "")), facts


def unresolved_against(inputs: ReportInputs, judge: Judge, methods: Sequence[str], metric: str, best: str) -> list[str]:
    """The methods of ``methods`` (clean runs) that ``best`` is not judged better than on ``metric``."""
    others = [m for m, _ in _clean_values(inputs, methods, metric, judge) if m != best]
    return [m for m in others if judge.verdict(compare(inputs, metric, (m, CLEAN), (best, CLEAN))) != BETTER]


def _resolution(inputs: ReportInputs, judge: Judge, methods: Sequence[str], metric: str, best: str) -> str:
    left = unresolved_against(inputs, judge, methods, metric, best)
    if not left:
        return "better than every other"
    return "not resolved against " + ", ".join(short(m) for m in left)


def online_paragraph(inputs: ReportInputs, judge: Judge) -> str | None:
    methods = [m for m in ONLINE_TABLE.rows if (m, CLEAN) in inputs.runs]
    if len(methods) < 3 or PROPOSED not in methods:
        return None
    bests = {k: _best_of(inputs, methods, k, judge) for k in RELIABILITY_COLUMNS}
    wins = [f"{METRICS[k].label} ({_resolution(inputs, judge, methods, k, PROPOSED)})"
            for k, b in bests.items() if b and b[0] == PROPOSED]
    others = [f"{METRICS[k].label}: {short(b[0])} ({_resolution(inputs, judge, methods, k, b[0])})"
              for k, b in bests.items() if b and b[0] != PROPOSED]
    text = f"**Against the other online methods** ({', '.join(short(m) for m in methods if m != PROPOSED)}): "
    text += f"ReliOcc has the best value in {'; '.join(wins) if wins else 'none'} of the reliability columns"
    return text + (f"; best elsewhere: {'; '.join(others)}." if others else ".")
