"""The reading's paragraphs on corruptions: what each does to the baseline against its clean run (depth or
appearance lost, from the condition's stereo diagnostics), why a strong one leaves mIoU where it was, and
every model under every corruption against the ``prior`` reference (it reads no image). Every verdict is the
judge's (``reliocc.report.verdicts``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from corruptions.registry import parse_condition
from reliocc.report.catalog import ACCURACY_METRICS, BASELINE, CLEAN, METRICS, PRIOR, STEREO_COLUMNS, condition_order
from reliocc.report.inputs import ReportInputs
from reliocc.report.verdicts import BETTER, MISSING, WORSE, Comparison, Judge, accuracy_moved
from reliocc.report.wording import change_text, compare, num, pct, phrase, pp

STRONG = "strong"
FALLS_BACK = "falls back to (or below) the prior"
TOWARD = "moves toward the prior"
NOT_ABOVE = "not above the prior on clean"
HOLDS = "holds its lead over the prior"
FALL_BACK_KEPT = 0.5
"""A resolved drop that keeps less than this share of the clean lead over the prior (so ends nearer the prior
than its own clean value) is a fall back; a definition, not a noise margin (those are the judge's)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class CorruptionEffect:
    """What one corruption does to a model against its clean run, with the condition's stereo verdicts."""

    condition: str
    accuracy: dict[str, Comparison]
    held: dict[str, bool | None]
    stereo: dict[str, str]
    stereo_values: dict[str, tuple[float, float]]  # key -> (clean, condition)

    @property
    def depth_lost(self) -> bool | None:
        """Stereo within-5 % share or coverage judged worse than clean; None without stereo diagnostics."""
        verdicts = [self.stereo[k] for k in ("within_5pct", "coverage")]
        if all(v == MISSING for v in verdicts):
            return None
        return WORSE in verdicts

    @property
    def accuracy_fell(self) -> bool | None:
        held = [h for h in self.held.values() if h is not None]
        return None if not held else not all(held)

    @property
    def reading(self) -> str:
        fell, lost = self.accuracy_fell, self.depth_lost
        if fell is None:
            return "not available"
        if lost is None:
            return "accuracy falls; no stereo diagnostics" if fell else "accuracy held; no stereo diagnostics"
        if fell:
            return "depth lost (stereo falls, accuracy falls)" if lost else "appearance lost (stereo holds, accuracy falls)"
        return "accuracy held although stereo falls" if lost else "accuracy held, stereo holds"

    def as_dict(self) -> dict:
        return {
            "change": {m: c.change for m, c in self.accuracy.items()},
            "held": dict(self.held),
            "stereo": dict(self.stereo),
            "reading": self.reading,
        }


def corruption_effect(inputs: ReportInputs, model: str, condition: str, judge: Judge) -> CorruptionEffect:
    """``model`` at ``condition`` against its own clean run, and the condition's stereo against clean's."""
    accuracy = {m: compare(inputs, m, (model, CLEAN), (model, condition)) for m in ACCURACY_METRICS}
    values = {k: (inputs.stereo_total(CLEAN, k), inputs.stereo_total(condition, k)) for k in STEREO_COLUMNS}
    return CorruptionEffect(
        condition=condition, accuracy=accuracy,
        held={m: judge.accuracy_held(c) for m, c in accuracy.items()},
        stereo={k: judge.stereo_verdict(k, *v) for k, v in values.items()},
        stereo_values=values,
    )


def _stereo_phrase(effect: CorruptionEffect, keys: Sequence[str] = ("within_5pct", "coverage")) -> str:
    """``27.97 % within 5 % (clean 30.69 %) and 66.65 % coverage (clean 67.63 %)``."""
    return " and ".join(
        f"{pct(effect.stereo_values[k][1])} {STEREO_COLUMNS[k].label} (clean {pct(effect.stereo_values[k][0])})"
        for k in keys
    )


def corruption_paragraphs(inputs: ReportInputs, judge: Judge, facts: dict, model: str = BASELINE) -> list[str]:
    conditions = [c for c in condition_order(inputs.conditions) if c != CLEAN and (model, c) in inputs.runs]
    if (model, CLEAN) not in inputs.runs or not conditions:
        return []
    effects = [corruption_effect(inputs, model, c, judge) for c in conditions]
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
        causes = [f"`{e.condition}`: {e.reading}; stereo at {_stereo_phrase(e)}" for e in effects
                  if e.condition in set(block["worst"].values())]
        lines.append(f"**What the corruptions do to `{model}`** (against its clean run): "
                     + "; ".join(worst_parts) + "." + "".join(f" {c}." for c in causes))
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
    """Why a strong corruption leaves mIoU where it was (a change the judge does not resolve), from the stereo."""
    why, stereo_lost = [], False
    for e in effects:
        c = e.accuracy["miou"]
        if parse_condition(e.condition)[1] != STRONG or accuracy_moved(judge, c) is not False:
            continue
        moved = f"moves mIoU by only {pp(c, judge)} (not resolved)"
        if e.depth_lost is None:
            why.append(f"`{e.condition}` {moved}; it has no stereo diagnostics to say why.")
        elif not e.depth_lost:
            why.append(f"`{e.condition}` {moved}: it leaves stereo at {_stereo_phrase(e)}.")
        else:
            stereo_lost = True
            why.append(f"`{e.condition}` drops stereo to {_stereo_phrase(e)}, yet {moved}.")
    if not why:
        return []
    lead = compare(inputs, "miou", (PRIOR, CLEAN), (model, CLEAN))
    if stereo_lost and lead.defined:
        place = {BETTER: "above", WORSE: "below"}.get(judge.verdict(lead), "level with")
        why.append(f"`{model}`'s clean mIoU is {place} the prior's ({num(lead.candidate_value)} vs "
                   f"{pct(lead.reference_value)}).")
    return ["**Strong corruptions whose mIoU change is not resolved:** " + " ".join(why)]


def prior_status(inputs: ReportInputs, model: str, condition: str, metric: str, judge: Judge) -> tuple[str, float]:
    """(status, share of the clean lead over the prior kept under ``condition``, NaN without a lead) of ``model``.

    Status: :data:`FALLS_BACK` when the run is judged worse than its clean run and ends at or below the
    prior, or keeps less than ``FALL_BACK_KEPT`` of its clean lead; :data:`TOWARD` for the other drops of a
    model above the prior on clean; else :data:`HOLDS` (above the prior on clean) or :data:`NOT_ABOVE`;
    ``MISSING`` without the files.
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
    if judge.verdict(now_vs_prior) != BETTER or kept < FALL_BACK_KEPT:
        return FALLS_BACK, kept
    return TOWARD, kept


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
        fallen, toward, kept_cells = [], 0, {}
        for model in judged:
            statuses = {}
            for metric in ACCURACY_METRICS:
                status, kept = prior_status(inputs, model, condition, metric, judge)
                block.setdefault(condition, {}).setdefault(model, {})[metric] = {"status": status, "kept": kept}
                statuses[metric] = (status, kept)
            low = [f"{METRICS[k].label} {pct(inputs.runs[(model, condition)].value(k))}"
                   for k, (status, _) in statuses.items() if status == FALLS_BACK]
            if low:
                fallen.append(f"`{model}` ({', '.join(low)})")
            elif any(status == TOWARD for status, _ in statuses.values()):
                toward += 1
            kept_cells[model] = " / ".join(f"{100 * kept:.0f} %" if math.isfinite(kept) else "–" for _, kept in statuses.values())
        rows.append(f"| {condition} | {'; '.join(fallen) or '–'} | {toward} of {len(judged)} | "
                    + " | ".join(kept_cells.get(m, "–") for m in models[:shown]) + " |")
    facts["prior"] = block
    labels = " / ".join(METRICS[k].label for k in ACCURACY_METRICS)
    text = [f"**Against the prior** (per-voxel training class frequencies; it reads no image, so its clean "
            f"mIoU {pct(prior.value('miou'))} and IoU {pct(prior.value('iou'))} hold for every condition). A model "
            f"*falls back* when its drop is resolved and it ends level with or below the prior, or keeps under "
            f"{100 * FALL_BACK_KEPT:.0f} % of its clean lead over it; it *moves toward* the prior for the other "
            f"resolved drops; *lead kept* = (run - prior) / (clean - prior) for {labels}."]
    lagging = [f"`{m}` ({', '.join(ks)})" for m in models if (ks := [
        METRICS[k].label for k in ACCURACY_METRICS if judge.verdict(compare(inputs, k, (PRIOR, CLEAN), (m, CLEAN))) != BETTER
    ])]
    if lagging:
        text.append("Not above the prior even on clean: " + ", ".join(lagging) + ".")
    head = " | ".join(f"lead kept, `{m}`" for m in models[:shown])
    table = [f"| Condition | falls back to (or below) the prior | moves toward it (models) | {head} |",
             "|:---|:---|---:|" + "---:|" * min(shown, len(models))]
    return " ".join(text) + "\n\n" + "\n".join(table + rows)
