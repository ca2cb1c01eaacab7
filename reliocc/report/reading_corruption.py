"""The reading's paragraphs on corruptions: what each does to the baseline against its clean run, what its
drop is due to (images or stereo depth, from the attribution runs, ``reliocc.report.attribution``; never
from a threshold on the stereo diagnostics, which are only described), which strong corruption costs
least (by every metric, or scoped to the metric it holds for), and every model under every corruption
against the ``prior`` reference (it reads no image). Every verdict is the judge's (``reliocc.report.verdicts``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass, field

from corruptions.registry import parse_condition
from reliocc.report.catalog import (
    ACCURACY_METRICS,
    BASELINE,
    CLEAN,
    METRICS,
    PAPER_COLUMNS,
    PRIOR,
    STEREO_COLUMNS,
    condition_order,
)
from reliocc.report.inputs import ReportInputs
from reliocc.report.verdicts import FALL_BACK_KEPT, BETTER, MISSING, WORSE, Comparison, Judge, accuracy_moved
from reliocc.report.wording import change_text, compare, num, pct, phrase, pp

STRONG = "strong"
FALLS_BACK = "falls back to (or below) the prior"
KEEPS_UNDER_HALF = "keeps under half its lead over the prior"
TOWARD = "moves toward the prior"
NOT_ABOVE = "not above the prior on clean"
HOLDS = "holds its lead over the prior"


@dataclass(frozen=True, slots=True, kw_only=True)
class CorruptionEffect:
    """What one corruption does to a model against its clean run, the condition's stereo diagnostics (described,
    not judged) and, where the attribution runs exist, what the drop of each accuracy metric is due to."""

    condition: str
    accuracy: dict[str, Comparison]
    held: dict[str, bool | None]
    stereo_values: dict[str, tuple[float, float]]  # key -> (clean, condition)
    causes: dict[str, str] = field(default_factory=dict)  # metric -> attribution cause

    @property
    def accuracy_fell(self) -> bool | None:
        held = [h for h in self.held.values() if h is not None]
        return None if not held else not all(held)

    @property
    def reading(self) -> str:
        fell = self.accuracy_fell
        if fell is None:
            return "not available"
        if self.causes:
            causes = "; ".join(f"{METRICS[m].label}: {c}" for m, c in self.causes.items())
            return f"{'accuracy falls' if fell else 'accuracy held'}; attribution {causes}"
        return "accuracy falls; cause not tested (no attribution runs)" if fell else "accuracy held"

    def as_dict(self) -> dict:
        return {
            "change": {m: c.change for m, c in self.accuracy.items()},
            "held": dict(self.held),
            "stereo": {k: list(v) for k, v in self.stereo_values.items()},
            "causes": dict(self.causes),
            "reading": self.reading,
        }


def corruption_effect(inputs: ReportInputs, model: str, condition: str, judge: Judge,
                      causes: dict[str, str] | None = None) -> CorruptionEffect:
    """``model`` at ``condition`` against its own clean run, the condition's stereo beside clean's."""
    accuracy = {m: compare(inputs, m, (model, CLEAN), (model, condition)) for m in ACCURACY_METRICS}
    values = {k: (inputs.stereo_total(CLEAN, k), inputs.stereo_total(condition, k)) for k in STEREO_COLUMNS}
    return CorruptionEffect(
        condition=condition, accuracy=accuracy,
        held={m: (None if judge.verdict(c) == MISSING else judge.verdict(c) != WORSE) for m, c in accuracy.items()},
        stereo_values=values, causes=dict(causes or {}),
    )


def _has_stereo(effect: CorruptionEffect) -> bool:
    return not all(math.isnan(v[1]) for v in effect.stereo_values.values())


def _stereo_phrase(effect: CorruptionEffect, keys: Sequence[str] = ("within_5pct", "coverage")) -> str:
    """``27.97 % within 5 % (clean 30.69 %) and 66.65 % coverage (clean 67.63 %)``."""
    return " and ".join(
        f"{pct(effect.stereo_values[k][1])} {STEREO_COLUMNS[k].label} (clean {pct(effect.stereo_values[k][0])})"
        for k in keys
    )


def _causes(judge: Judge, model: str, condition: str) -> dict[str, str]:
    """Metric -> attribution cause of ``model``'s change under ``condition`` (empty without the variant runs)."""
    from reliocc.report.attribution import attribute

    found = {m: attribute(judge, model, condition, m) for m in ACCURACY_METRICS}
    return {m: a.cause for m, a in found.items() if a is not None}


def least_costly(inputs: ReportInputs, model: str, conditions: Sequence[str],
                 metrics: Sequence[str] = PAPER_COLUMNS) -> str | None:
    """Which of ``conditions`` (the strong levels) costs ``model`` least: "by every metric" only where one condition
    has the smallest loss (point values; for ECE the smallest rise) in every metric of ``metrics``, else the
    condition per metric, each scoped to its metric (a metric where the smallest loss is tied names none); None
    with fewer than two conditions."""
    if len(conditions) < 2 or (model, CLEAN) not in inputs.runs:
        return None
    best: dict[str, str] = {}
    for metric in metrics:
        higher = METRICS[metric].higher_is_better
        losses = {}
        for condition in conditions:
            change = inputs.runs[(model, condition)].value(metric) - inputs.runs[(model, CLEAN)].value(metric)
            if math.isfinite(change):
                losses[condition] = -change if higher else change
        ranked = sorted(losses, key=lambda c: (losses[c], c))
        if len(losses) == len(conditions) and losses[ranked[1]] > losses[ranked[0]]:  # a tie names no level
            best[metric] = ranked[0]
    if not best:
        return None
    winners = set(best.values())
    if len(winners) == 1 and len(best) == len(metrics):
        return f"`{best[metrics[0]]}` costs least by every metric ({', '.join(METRICS[m].label for m in metrics)})"
    return "costs least, metric by metric (no level costs least in all of them): " + "; ".join(
        f"by {METRICS[m].label} `{c}`" for m, c in best.items())


def corruption_paragraphs(inputs: ReportInputs, judge: Judge, facts: dict, model: str = BASELINE) -> list[str]:
    conditions = [c for c in condition_order(inputs.conditions) if c != CLEAN and (model, c) in inputs.runs]
    if (model, CLEAN) not in inputs.runs or not conditions:
        return []
    effects = [corruption_effect(inputs, model, c, judge, _causes(judge, model, c)) for c in conditions]
    block: dict = {"model": model, "conditions": {e.condition: e.as_dict() for e in effects}, "worst": {}}
    facts["corruption"] = block
    worst_parts = []
    for metric in ACCURACY_METRICS:
        defined = [e for e in effects if e.accuracy[metric].defined]
        if not defined:
            continue
        worst = min(defined, key=lambda e: e.accuracy[metric].change)
        if worst.accuracy[metric].change >= 0:
            worst_parts.append(f"no corruption lowers its {METRICS[metric].label}")
            continue
        block["worst"][metric] = worst.condition
        c = worst.accuracy[metric]
        held = "held" if worst.held[metric] else "NOT held"
        worst_parts.append(f"the largest {METRICS[metric].label} drop is under `{worst.condition}`: "
                           f"{phrase(c, judge, f'{judge.verdict(c)}, {held}')}")
    lines = []
    if worst_parts:
        causes = [f"`{e.condition}`: {e.reading}" + (f"; its stereo: {_stereo_phrase(e)}" if _has_stereo(e) else "")
                  for e in effects if e.condition in set(block["worst"].values())]
        lines.append(f"**What the corruptions do to `{model}`** (against its clean run): "
                     + "; ".join(worst_parts) + "." + "".join(f" {c}." for c in causes))
    strong = [e.condition for e in effects if parse_condition(e.condition)[1] == STRONG]
    cheapest = least_costly(inputs, model, strong)
    if cheapest:
        block["least_costly_strong"] = cheapest
        lines.append(f"Among the strong levels (point values, `{model}`): {cheapest}.")
    table = ["| Condition | \u0394mIoU (pp) | \u0394IoU (pp) | stereo within 5 % (%) | stereo coverage (%) | reading |",
             "|:---|---:|---:|---:|---:|:---|"]
    for e in effects:
        table.append(
            f"| {e.condition} | {change_text(e.accuracy['miou'], judge)} | {change_text(e.accuracy['iou'], judge)} | "
            f"{num(e.stereo_values['within_5pct'][1])} | {num(e.stereo_values['coverage'][1])} | {e.reading} |"
        )
    lines.append("\n".join(table))
    lines += _strong_sentences(inputs, effects, judge, model)
    return lines


def _strong_sentences(inputs: ReportInputs, effects: Sequence[CorruptionEffect], judge: Judge, model: str) -> list[str]:
    """The strong corruptions that leave mIoU where it was (a change the judge does not resolve), with their stereo
    diagnostics described (not a cause: causes come from the attribution runs)."""
    why = []
    for e in effects:
        c = e.accuracy["miou"]
        if parse_condition(e.condition)[1] != STRONG or accuracy_moved(judge, c) is not False:
            continue
        moved = f"moves mIoU by only {pp(c, judge)} (not resolved)"
        if not _has_stereo(e):
            why.append(f"`{e.condition}` {moved}; it has no stereo diagnostics.")
        else:
            why.append(f"`{e.condition}` {moved}; its stereo: {_stereo_phrase(e)}.")
    if not why:
        return []
    lead = compare(inputs, "miou", (PRIOR, CLEAN), (model, CLEAN))
    if lead.defined:
        place = {BETTER: "above", WORSE: "below"}.get(judge.verdict(lead), "level with")
        why.append(f"`{model}`'s clean mIoU is {place} the prior's ({num(lead.candidate_value)} vs "
                   f"{pct(lead.reference_value)}).")
    return ["**Strong corruptions whose mIoU change is not resolved:** " + " ".join(why)]


def prior_status(inputs: ReportInputs, model: str, condition: str, metric: str, judge: Judge) -> tuple[str, float]:
    """(status, share of the clean lead over the prior kept under ``condition``, NaN without a lead) of ``model``.

    Status, for a drop from clean the judge resolves: :data:`FALLS_BACK` where the run is not resolved above
    the prior, or the upper end of the interval of its kept lead (``Judge.kept_lead``, the same left-out
    streets) is below ``FALL_BACK_KEPT``; :data:`KEEPS_UNDER_HALF` where only its point is; else
    :data:`TOWARD`. A model not above the prior on clean falls back only when it ends resolved below it.
    Without a resolved drop: :data:`HOLDS` (above the prior on clean) or :data:`NOT_ABOVE`; ``MISSING``
    without the files.
    """
    clean_vs_prior = compare(inputs, metric, (PRIOR, condition), (model, CLEAN))
    drop = compare(inputs, metric, (model, CLEAN), (model, condition))
    now_vs_prior = compare(inputs, metric, (PRIOR, condition), (model, condition))
    if not (clean_vs_prior.defined and drop.defined):
        return MISSING, math.nan
    above = judge.verdict(clean_vs_prior) == BETTER
    kept = now_vs_prior.change / clean_vs_prior.change if above else math.nan
    if judge.verdict(drop) != WORSE:
        return (HOLDS if above else NOT_ABOVE), kept
    if not above:
        return (FALLS_BACK if judge.verdict(now_vs_prior) == WORSE else NOT_ABOVE), kept
    if judge.verdict(now_vs_prior) != BETTER:
        return FALLS_BACK, kept
    lead = judge.kept_lead(model, condition, metric)
    if lead is not None and lead.has_interval and lead.high < FALL_BACK_KEPT:
        return FALLS_BACK, kept
    return (KEEPS_UNDER_HALF if kept < FALL_BACK_KEPT else TOWARD), kept


def prior_paragraph(inputs: ReportInputs, judge: Judge, facts: dict, shown: int = 2) -> str | None:
    """Every model judged against the prior under every corruption (``facts["prior"]`` keeps each
    status); the text is one table row per condition: who falls back, how many move toward the prior,
    and how much of their clean lead the first ``shown`` models keep."""
    prior = inputs.reference_run(PRIOR, CLEAN)
    models = [m for m in inputs.roles.order(inputs.models) if m not in inputs.roles.references and (m, CLEAN) in inputs.runs]
    conditions = [c for c in condition_order(inputs.conditions) if c != CLEAN]
    if prior is None or not models or not conditions:
        return None
    block: dict = {}
    rows = []
    for condition in conditions:
        judged = [m for m in models if (m, condition) in inputs.runs]
        if not judged:
            continue
        fallen, under_half, toward, kept_cells = [], [], 0, {}
        for model in judged:
            statuses = {}
            for metric in ACCURACY_METRICS:
                status, kept = prior_status(inputs, model, condition, metric, judge)
                lead = judge.kept_lead(model, condition, metric) if math.isfinite(kept) else None
                block.setdefault(condition, {}).setdefault(model, {})[metric] = {
                    "status": status, "kept": kept,
                    "kept_low": lead.low if lead is not None else math.nan,
                    "kept_high": lead.high if lead is not None else math.nan}
                statuses[metric] = (status, kept)
            low = [f"{METRICS[k].label} {pct(inputs.runs[(model, condition)].value(k))}"
                   for k, (status, _) in statuses.items() if status == FALLS_BACK]
            half = [METRICS[k].label for k, (status, _) in statuses.items() if status == KEEPS_UNDER_HALF]
            if low:
                fallen.append(f"`{model}` ({', '.join(low)})")
            elif half:
                under_half.append(f"`{model}` ({', '.join(half)})")
            elif any(status == TOWARD for status, _ in statuses.values()):
                toward += 1
            kept_cells[model] = " / ".join(f"{100 * kept:.0f} %" if math.isfinite(kept) else "–" for _, kept in statuses.values())
        rows.append(f"| {condition} | {'; '.join(fallen) or '–'} | {'; '.join(under_half) or '–'} | {toward} of {len(judged)} | "
                    + " | ".join(kept_cells.get(m, "–") for m in models[:shown]) + " |")
    facts["prior"] = block
    labels = " / ".join(METRICS[k].label for k in ACCURACY_METRICS)
    text = [f"**Against the prior** (per-voxel training class frequencies; it reads no image, so its clean "
            f"mIoU {pct(prior.value('miou'))} and IoU {pct(prior.value('iou'))} hold for every condition). For a "
            f"resolved drop from clean, a model *falls back* when it is not resolved above the prior, or the whole "
            f"interval of its kept lead lies below {100 * FALL_BACK_KEPT:.0f} %; it *keeps under half its lead* when "
            f"only the point does; it *moves toward* the prior for the other resolved drops; *lead kept* = "
            f"(run - prior) / (clean - prior) for {labels} (its interval in `summary.json`, `reading.prior`)."]
    lagging = [f"`{m}` ({', '.join(ks)})" for m in models if (ks := [
        METRICS[k].label for k in ACCURACY_METRICS if judge.verdict(compare(inputs, k, (PRIOR, CLEAN), (m, CLEAN))) != BETTER
    ])]
    if lagging:
        text.append("Not above the prior even on clean: " + ", ".join(lagging) + ".")
    head = " | ".join(f"lead kept, `{m}`" for m in models[:shown])
    table = [f"| Condition | falls back to (or below) the prior | keeps under half its lead | moves toward it (models) | {head} |",
             "|:---|:---|:---|---:|" + "---:|" * min(shown, len(models))]
    return " ".join(text) + "\n\n" + "\n".join(table + rows)
