"""The report's honest reading: sentences generated from the numbers, never from hopes.

Every "better", "worse", "held" or "falls" comes from a :class:`~reliocc.report.verdicts.Judge`
(``reliocc.report.verdicts``), the one place that holds the rule; this module only words its verdicts.
All inputs are fractions. Paragraphs, each left out when its files are missing:

- the paper's claim per condition: ReliOcc (online) against the baseline raises PRR and lowers ECE,
  semantic and geometric, while accuracy (mIoU, IoU) is held: ``holds`` (every reliability metric
  better, accuracy held), ``partly`` (some better), ``fails`` (none better, or accuracy lost),
  ``missing`` (no files to judge);
- what each corruption does to the baseline against its clean run, and whether that is depth lost
  (the condition's stereo within-5 % share or coverage falls) or appearance lost (stereo holds);
- every model under every corruption against the ``prior`` reference (it reads no image): which
  fall back to it (at or below it, or closer to it than to their own clean value) or move toward it;
- the mean resilience rates, each range scoped to its metric;
- the online methods, the sanity check against the trivial predictors, the offline calibrators
  (and, where the paper's Table 3 lists the same methods, whether its best agrees: ``reliocc.report.paper``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from corruptions.registry import parse_condition
from reliocc.report.catalog import (
    ACCURACY_METRICS,
    BASELINE,
    CLEAN,
    METRICS,
    OFFLINE_TABLE,
    ONLINE_TABLE,
    PAPER_COLUMNS,
    PRIOR,
    PROPOSED,
    PROPOSED_OFFLINE,
    RELIABILITY_COLUMNS,
    STEREO_COLUMNS,
    condition_order,
    display_name,
)
from reliocc.report.inputs import ReportInputs
from reliocc.report.paper import paper_best
from reliocc.report.resilience import resilience_table
from reliocc.report.verdicts import BETTER, MISSING, WORSE, Comparison, Judge, accuracy_moved

STRONG = "strong"
FALLS_BACK = "falls back to (or below) the prior"
TOWARD = "moves toward the prior"
NOT_ABOVE = "not above the prior on clean"
HOLDS = "holds its lead over the prior"
FALL_BACK_KEPT = 0.5
"""A resolved drop that keeps less than this share of the clean lead over the prior (so ends nearer the prior
than its own clean value) is a fall back; a definition, not a noise margin (those are the judge's)."""


def compare(
    inputs: ReportInputs, metric: str, reference: tuple[str, str], candidate: tuple[str, str]
) -> Comparison:
    """``metric`` of run ``candidate`` against run ``reference`` (each (model, condition); NaN where missing).
    A reference predictor's clean run stands in for a condition it has no file for."""

    def value(run: tuple[str, str]) -> float:
        model, condition = run
        record = inputs.reference_run(model, condition) if model in inputs.roles.references else inputs.get(*run)
        return record.value(metric) if record is not None else math.nan

    return Comparison(metric=metric, reference=reference, candidate=candidate,
                      reference_value=value(reference), candidate_value=value(candidate))


def _short(model: str) -> str:
    """Display name for prose (``Baseline``, ``ReliOcc (offline)``)."""
    return display_name(model).removeprefix("+ ")


def _num(value: float) -> str:
    """A fraction as percent, two decimals (``0.047`` -> ``4.70``); en dash when not finite."""
    return f"{100 * value:.2f}" if math.isfinite(value) else "\u2013"


def _pct(value: float) -> str:
    return f"{100 * value:.2f} %" if math.isfinite(value) else "\u2013"


def _signed(value: float) -> str:
    """A difference of fractions in percentage points with its sign (``+0.21``); en dash when not finite."""
    return f"{100 * value:+.2f}" if math.isfinite(value) else "\u2013"


def _pp(value: float) -> str:
    return f"{_signed(value)} pp" if math.isfinite(value) else "\u2013"


def phrase(comparison: Comparison, verdict: str | None = None) -> str:
    """``PRR_sem 44.72 → 50.72 % (+6.00 pp, better)``; without ``verdict`` the parenthesis holds the change only."""
    label = METRICS[comparison.metric].label
    if not comparison.defined:
        return f"{label} not available"
    tail = f", {verdict}" if verdict else ""
    return (f"{label} {100 * comparison.reference_value:.2f} \u2192 {100 * comparison.candidate_value:.2f} % "
            f"({_pp(comparison.change)}{tail})")


@dataclass(frozen=True, slots=True, kw_only=True)
class ClaimCheck:
    """The paper's claim at one condition, with the judge's verdict per metric."""

    condition: str
    reliability: tuple[Comparison, ...]
    accuracy: tuple[Comparison, ...]
    verdicts: dict[str, str]
    held: dict[str, bool | None]

    @property
    def accuracy_held(self) -> bool:
        return all(h is not False for h in self.held.values())

    @property
    def verdict(self) -> str:
        defined = [self.verdicts[c.metric] for c in self.reliability if self.verdicts[c.metric] != MISSING]
        if not defined:
            return MISSING
        if not self.accuracy_held:
            return "fails"
        better = sum(v == BETTER for v in defined)
        if better == len(defined):
            return "holds"
        return "partly" if better else "fails"

    def as_dict(self) -> dict:
        every = (*self.reliability, *self.accuracy)
        return {
            "verdict": self.verdict,
            "accuracy_held": self.accuracy_held,
            "change": {c.metric: c.change for c in every},
            "verdicts": dict(self.verdicts),
        }


def check_claim(
    inputs: ReportInputs, condition: str, *, judge: Judge, reference: str = BASELINE, candidate: str = PROPOSED,
) -> ClaimCheck:
    """Compare ``candidate`` with ``reference`` at ``condition`` (missing files give NaN values)."""
    pair = ((reference, condition), (candidate, condition))
    reliability = tuple(compare(inputs, m, *pair) for m in RELIABILITY_COLUMNS)
    accuracy = tuple(compare(inputs, m, *pair) for m in ACCURACY_METRICS)
    return ClaimCheck(
        condition=condition, reliability=reliability, accuracy=accuracy,
        verdicts={c.metric: judge.verdict(c) for c in (*reliability, *accuracy)},
        held={c.metric: judge.accuracy_held(c) for c in accuracy},
    )


_VERDICT_WORDS = {
    "holds": "the claim holds",
    "partly": "the claim holds only in part",
    "fails": "the claim does NOT hold",
    "missing": "cannot be judged (files missing)",
}


def _accuracy_sentence(check: ClaimCheck) -> str:
    parts = "; ".join(phrase(c) for c in check.accuracy)
    return f"accuracy: {parts}: {'held' if check.accuracy_held else 'NOT held'}"


def _claim_paragraphs(inputs: ReportInputs, judge: Judge, facts: dict) -> list[str]:
    lines = []
    clean = check_claim(inputs, CLEAN, judge=judge)
    facts["conditions"][CLEAN] = clean.as_dict()
    if clean.verdict == MISSING:
        lines.append(f"**Clean data: cannot be judged**: metrics of `{BASELINE}` and `{PROPOSED}` on `clean` are both needed.")
    else:
        lines.append(
            f"**Clean data: {_VERDICT_WORDS[clean.verdict]}.** ReliOcc against the baseline: "
            + "; ".join(phrase(c, clean.verdicts[c.metric]) for c in clean.reliability)
            + f"; {_accuracy_sentence(clean)}."
        )
    checks = [check_claim(inputs, c, judge=judge) for c in condition_order(inputs.conditions) if c != CLEAN]
    judged = [c for c in checks if c.verdict != MISSING]
    for check in checks:
        facts["conditions"][check.condition] = check.as_dict()
    if not judged:
        return lines
    counts = {v: sum(c.verdict == v for c in judged) for v in ("holds", "partly", "fails")}
    lines.append(
        f"**Under corruption:** of {len(judged)} corrupted conditions with both models, the claim holds in "
        f"{counts['holds']}, holds in part in {counts['partly']} and does not hold in {counts['fails']}."
    )
    metrics = (*RELIABILITY_COLUMNS, *ACCURACY_METRICS)
    table = ["| Condition | Verdict | " + " | ".join(f"\u0394{METRICS[m].label} (pp)" for m in metrics) + " |",
             "|:---|:---|" + "---:|" * len(metrics)]
    for check in judged:
        cells = [_signed(c.change) for c in (*check.reliability, *check.accuracy)]
        table.append(f"| {check.condition} | {check.verdict} | " + " | ".join(cells) + " |")
    lines.append("\n".join(table))
    return lines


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
        f"{_pct(effect.stereo_values[k][1])} {STEREO_COLUMNS[k].label} (clean {_pct(effect.stereo_values[k][0])})"
        for k in keys
    )


def _corruption_paragraphs(inputs: ReportInputs, judge: Judge, facts: dict, model: str = BASELINE) -> list[str]:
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
                           f"{phrase(c, f'{judge.verdict(c)}, {held}')}")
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
            f"| {e.condition} | {_signed(e.accuracy['miou'].change)} | {_signed(e.accuracy['iou'].change)} | "
            f"{_num(e.stereo_values['within_5pct'][1])} | {_num(e.stereo_values['coverage'][1])} | {e.reading} |"
        )
    lines.append("\n".join(table))
    lines += _strong_sentences(inputs, effects, judge, model)
    return lines


def _strong_sentences(inputs: ReportInputs, effects: Sequence[CorruptionEffect], judge: Judge, model: str) -> list[str]:
    """Why a strong corruption leaves mIoU held (moved by no more than the judge allows), from the stereo."""
    why, stereo_lost = [], False
    for e in effects:
        c = e.accuracy["miou"]
        if parse_condition(e.condition)[1] != STRONG or accuracy_moved(judge, c) is not False:
            continue
        moved = f"moves mIoU by only {_pp(c.change)}"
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
        why.append(f"`{model}`'s clean mIoU is {place} the prior's ({_num(lead.candidate_value)} vs "
                   f"{_pct(lead.reference_value)}).")
    return ["**Strong corruptions that leave mIoU held:** " + " ".join(why)]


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


def _prior_paragraph(inputs: ReportInputs, judge: Judge, facts: dict) -> str | None:
    prior = inputs.reference_run(PRIOR, CLEAN)
    models = [m for m in inputs.roles.order(inputs.models) if m not in inputs.roles.references and (m, CLEAN) in inputs.runs]
    conditions = [c for c in condition_order(inputs.conditions) if c != CLEAN]
    if prior is None or not models or not conditions:
        return None
    block: dict = {}
    quiet = []
    sentences = []
    for condition in conditions:  # every model judged under every corruption (the facts keep each status)
        groups: dict[str, list[str]] = {FALLS_BACK: [], TOWARD: []}
        for model in [m for m in models if (m, condition) in inputs.runs]:
            for metric in ACCURACY_METRICS:
                status, kept = prior_status(inputs, model, condition, metric, judge)
                block.setdefault(condition, {}).setdefault(model, {})[metric] = {"status": status, "kept": kept}
                if status in groups:
                    value = inputs.runs[(model, condition)].value(metric)
                    kept_text = f", keeps {100 * kept:.0f} % of its clean lead" if math.isfinite(kept) else ""
                    groups[status].append(f"`{model}` {METRICS[metric].label} {_pct(value)}{kept_text}")
        if condition not in block:
            continue
        parts = [f"{status}: " + ", ".join(items) for status, items in groups.items() if items]
        if parts:
            sentences.append(f"Under `{condition}`, " + "; ".join(parts) + ".")
        else:
            quiet.append(f"`{condition}`")
    facts["prior"] = block
    text = [f"**Against the prior** (per-voxel training class frequencies; it reads no image, so its clean "
            f"mIoU {_pct(prior.value('miou'))} and IoU {_pct(prior.value('iou'))} hold for every condition)."]
    lagging = [f"`{m}` ({', '.join(ks)})" for m in models if (ks := [
        METRICS[k].label for k in ACCURACY_METRICS if judge.verdict(compare(inputs, k, (PRIOR, CLEAN), (m, CLEAN))) != BETTER
    ])]
    if lagging:
        text.append("Not above the prior even on clean: " + ", ".join(lagging) + ".")
    text += sentences
    if quiet:
        listed = ", ".join(quiet[:-1]) + f" and {quiet[-1]}" if len(quiet) > 1 else quiet[0]
        text.append(f"Under {listed}, no model falls back to or moves toward the prior.")
    return " ".join(text)


def _resilience_sentence(inputs: ReportInputs, facts: dict) -> str | None:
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
    return (f"**Mean resilience rates** (metric under corruption / clean, mean over the corrupted conditions), "
            f"range over the {len(models)} models with clean and corrupted runs, per metric: " + "; ".join(parts)
            + ". For ECE a rate above 100 % means calibration got worse.")


def _clean_values(inputs: ReportInputs, models: Sequence[str], metric: str) -> list[tuple[str, float]]:
    scored = [(m, inputs.runs[(m, CLEAN)].value(metric)) for m in models if (m, CLEAN) in inputs.runs]
    return [(m, v) for m, v in scored if math.isfinite(v)]


def _best_of(inputs: ReportInputs, models: Sequence[str], metric: str) -> tuple[str, float] | None:
    scored = _clean_values(inputs, models, metric)
    if not scored:
        return None
    pick = max if METRICS[metric].higher_is_better else min
    return pick(scored, key=lambda mv: mv[1])


def _rank(inputs: ReportInputs, models: Sequence[str], metric: str, model: str) -> tuple[int, int] | None:
    scored = _clean_values(inputs, models, metric)
    if model not in dict(scored):
        return None
    ordered = sorted(scored, key=lambda mv: -mv[1] if METRICS[metric].higher_is_better else mv[1])
    return [m for m, _ in ordered].index(model) + 1, len(ordered)


def _sanity_paragraph(inputs: ReportInputs, judge: Judge) -> str | None:
    refs = [r for r in inputs.roles.references if (r, CLEAN) in inputs.runs]
    if (BASELINE, CLEAN) not in inputs.runs or not refs:
        return None
    beaten, lost = [], []
    for ref in refs:
        for metric in ACCURACY_METRICS:
            c = compare(inputs, metric, (ref, CLEAN), (BASELINE, CLEAN))
            text = f"{METRICS[metric].label} {_num(c.candidate_value)} vs {_pct(c.reference_value)} ({_short(ref)})"
            (beaten if judge.verdict(c) == BETTER else lost).append(text)
    if not lost:
        return "**Sanity check:** the baseline is above the trivial predictors: " + "; ".join(beaten) + "."
    return (
        "**Sanity check FAILED:** the baseline is not above the trivial predictors in "
        + "; ".join(lost)
        + ". It has not learned more than they know, so its reliability numbers say little."
    )


def _paper_sentence(inputs: ReportInputs, methods: Sequence[str], facts: dict) -> str | None:
    parts = []
    block = {}
    for metric in RELIABILITY_COLUMNS:
        here = _best_of(inputs, methods, metric)
        if here is None:
            continue
        theirs = paper_best(metric, [m for m, _ in _clean_values(inputs, methods, metric)])
        if not theirs:
            continue
        block[metric] = {"here": here[0], "paper": theirs}
        agree = [fw for fw, m in theirs.items() if m == here[0]]
        verdict = ("agrees" if len(agree) == len(theirs)
                   else f"agrees with {agree[0]} only" if agree else "differs")
        by_method: dict[str, list[str]] = {}
        for framework, method in theirs.items():
            by_method.setdefault(method, []).append(framework)
        paper_text = ", ".join(f"{_short(m)} ({' and '.join(fws)})" for m, fws in by_method.items())
        parts.append(f"{METRICS[metric].label}: here {_short(here[0])}, the paper {paper_text}: {verdict}")
    if not parts:
        return None
    facts["paper"] = block
    return ("Against the paper's Table 3, best of the same calibrators (encoded in `reliocc.report.paper`): "
            + "; ".join(parts) + ".")


def _offline_paragraph(inputs: ReportInputs, judge: Judge) -> tuple[str | None, dict]:
    methods = [m for m in OFFLINE_TABLE.rows if m != BASELINE and (m, CLEAN) in inputs.runs]
    base = inputs.get(BASELINE, CLEAN)
    if not methods:
        return None, {}
    facts: dict = {"best": {}}
    parts = []
    for metric in RELIABILITY_COLUMNS:
        best = _best_of(inputs, methods, metric)
        if best is None:
            continue
        facts["best"][metric] = best[0]
        ref = f", baseline {_pct(base.value(metric))}" if base else ""
        parts.append(f"{METRICS[metric].label}: {_short(best[0])} ({_pct(best[1])}{ref})")
    text = "**Offline calibration:** best per metric: " + "; ".join(parts) + "."
    if base is not None:
        ece = {m: judge.verdict(compare(inputs, "ece_sem", (BASELINE, CLEAN), (m, CLEAN))) for m in methods}
        worse = [m for m in methods if ece[m] == WORSE]
        not_better = [m for m in methods if ece[m] not in (BETTER, WORSE, MISSING)]
        changed = [m for m in methods if any(
            accuracy_moved(judge, compare(inputs, k, (BASELINE, CLEAN), (m, CLEAN))) for k in ACCURACY_METRICS)]
        facts["raised_ece_sem"], facts["accuracy_changed"] = worse, changed
        if worse:
            text += " ECE_sem rose above the uncalibrated baseline's with: " + ", ".join(_short(m) for m in worse) + "."
        if not_better:
            text += " ECE_sem unchanged with: " + ", ".join(_short(m) for m in not_better) + "."
        if not worse and not not_better:
            text += " Every method lowered ECE_sem below the uncalibrated baseline's."
        if changed:
            text += " Accuracy moved beyond what counts as held with: " + ", ".join(_short(m) for m in changed) + "."
        kept = [m for m in methods if m not in changed]
        if kept:
            text += " Accuracy held with: " + ", ".join(_short(m) for m in kept) + "."
    rank = _rank(inputs, methods, "ece_sem", PROPOSED_OFFLINE)
    if rank is not None:
        prr_rank = _rank(inputs, methods, "prr_sem", PROPOSED_OFFLINE)
        text += f" ReliOcc's offline calibration ranks {rank[0]} of {rank[1]} by ECE_sem"
        text += f" and {prr_rank[0]} of {prr_rank[1]} by PRR_sem." if prr_rank else "."
        facts["reliocc_cal_rank_ece_sem"] = rank[0]
    paper = _paper_sentence(inputs, methods, facts)
    return (text + (f" {paper}" if paper else "")), facts


def _online_paragraph(inputs: ReportInputs) -> str | None:
    methods = [m for m in ONLINE_TABLE.rows if (m, CLEAN) in inputs.runs]
    if len(methods) < 3 or PROPOSED not in methods:
        return None
    bests = {k: _best_of(inputs, methods, k) for k in RELIABILITY_COLUMNS}
    wins = [METRICS[k].label for k, b in bests.items() if b and b[0] == PROPOSED]
    others = [f"{METRICS[k].label}: {_short(b[0])}" for k, b in bests.items() if b and b[0] != PROPOSED]
    text = f"**Against the other online methods** ({', '.join(_short(m) for m in methods if m != PROPOSED)}): "
    text += f"ReliOcc is best in {', '.join(wins) if wins else 'none'} of the reliability columns"
    return text + (f"; best elsewhere: {'; '.join(others)}." if others else ".")


def honest_reading(inputs: ReportInputs, *, judge: Judge) -> tuple[str, dict]:
    """Markdown paragraphs and their facts as a dict (for ``summary.json``)."""
    facts: dict = {"judge": judge.facts(), "conditions": {}}
    offline_text, offline_facts = _offline_paragraph(inputs, judge)
    if offline_text:
        facts["offline"] = offline_facts
    paragraphs = [
        *_claim_paragraphs(inputs, judge, facts),
        *_corruption_paragraphs(inputs, judge, facts),
        _prior_paragraph(inputs, judge, facts),
        _resilience_sentence(inputs, facts),
        _online_paragraph(inputs),
        _sanity_paragraph(inputs, judge),
        offline_text,
        f"How the verdicts are decided: {judge.describe()}. Deltas are candidate minus reference in percentage "
        f"points; PRR and mIoU/IoU are better higher, ECE lower. One training seed per model, so small "
        f"differences may be seed-to-seed noise, which this report does not estimate.",
    ]
    return "\n\n".join(p for p in paragraphs if p), facts
