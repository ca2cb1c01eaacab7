"""The report's honest reading: sentences generated from the numbers, never from hopes.

The paper's claim, tested per condition: ReliOcc (online) raises PRR and lowers ECE, semantic and
geometric, against the baseline, while accuracy (mIoU, IoU) stays within ``tolerance`` below the
baseline's. A change smaller than ``margin`` counts as unchanged. All inputs are fractions.

Verdicts per condition: ``holds`` (every reliability metric better, accuracy held), ``partly``
(some better), ``fails`` (none better, or accuracy lost), ``missing`` (no files to judge).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

from reliocc.report.catalog import (
    ACCURACY_METRICS,
    BASELINE,
    CLEAN,
    METRICS,
    OFFLINE_TABLE,
    ONLINE_TABLE,
    PROPOSED,
    PROPOSED_OFFLINE,
    RELIABILITY_COLUMNS,
    condition_order,
    display_name,
)
from reliocc.report.inputs import ReportInputs


@dataclass(frozen=True, slots=True, kw_only=True)
class Delta:
    """One metric of a candidate against a reference (fractions)."""

    metric: str
    reference: float
    candidate: float
    margin: float

    @property
    def change(self) -> float:
        """candidate - reference (NaN when either is missing)."""
        return self.candidate - self.reference

    @property
    def verdict(self) -> str:
        if not (math.isfinite(self.reference) and math.isfinite(self.candidate)):
            return "missing"
        gain = self.change if METRICS[self.metric].higher_is_better else -self.change
        if abs(gain) < self.margin:
            return "unchanged"
        return "better" if gain > 0 else "worse"

    def phrase(self) -> str:
        """``PRR_sem 44.72 → 50.72 % (+6.00 pp, better)``."""
        label = METRICS[self.metric].label
        if self.verdict == "missing":
            return f"{label} not available"
        return (
            f"{label} {100 * self.reference:.2f} \u2192 {100 * self.candidate:.2f} % "
            f"({100 * self.change:+.2f} pp, {self.verdict})"
        )


@dataclass(frozen=True, slots=True, kw_only=True)
class ClaimCheck:
    """The paper's claim at one condition."""

    condition: str
    reliability: tuple[Delta, ...]
    accuracy: tuple[Delta, ...]
    tolerance: float

    @property
    def accuracy_held(self) -> bool:
        return all(d.change >= -self.tolerance for d in self.accuracy if d.verdict != "missing")

    @property
    def verdict(self) -> str:
        defined = [d for d in self.reliability if d.verdict != "missing"]
        if not defined:
            return "missing"
        if not self.accuracy_held:
            return "fails"
        better = sum(d.verdict == "better" for d in defined)
        if better == len(defined):
            return "holds"
        return "partly" if better else "fails"

    def as_dict(self) -> dict:
        return {
            "verdict": self.verdict,
            "accuracy_held": self.accuracy_held,
            "change": {d.metric: d.change for d in (*self.reliability, *self.accuracy)},
            "verdicts": {d.metric: d.verdict for d in (*self.reliability, *self.accuracy)},
        }


def check_claim(
    inputs: ReportInputs, condition: str, *, tolerance: float, margin: float,
    reference: str = BASELINE, candidate: str = PROPOSED,
) -> ClaimCheck:
    """Compare ``candidate`` with ``reference`` at ``condition`` (missing files give NaN deltas)."""

    def delta(metric: str) -> Delta:
        ref, cand = inputs.get(reference, condition), inputs.get(candidate, condition)
        return Delta(
            metric=metric,
            reference=ref.value(metric) if ref else math.nan,
            candidate=cand.value(metric) if cand else math.nan,
            margin=margin,
        )

    return ClaimCheck(
        condition=condition,
        reliability=tuple(delta(m) for m in RELIABILITY_COLUMNS),
        accuracy=tuple(delta(m) for m in ACCURACY_METRICS),
        tolerance=tolerance,
    )


_VERDICT_WORDS = {
    "holds": "the claim holds",
    "partly": "the claim holds only in part",
    "fails": "the claim does NOT hold",
    "missing": "cannot be judged (files missing)",
}


def _accuracy_sentence(check: ClaimCheck) -> str:
    parts = [d.phrase().replace(", better", "").replace(", worse", "").replace(", unchanged", "") for d in check.accuracy]
    held = "within" if check.accuracy_held else "OUTSIDE"
    return f"accuracy: {'; '.join(parts)}: {held} the {100 * check.tolerance:.2f} pp tolerance"


def _best_of(inputs: ReportInputs, models: list[str], metric: str) -> tuple[str, float] | None:
    scored = [(m, inputs.runs[(m, CLEAN)].value(metric)) for m in models if (m, CLEAN) in inputs.runs]
    scored = [(m, v) for m, v in scored if math.isfinite(v)]
    if not scored:
        return None
    pick = max if METRICS[metric].higher_is_better else min
    return pick(scored, key=lambda mv: mv[1])


def _rank(inputs: ReportInputs, models: list[str], metric: str, model: str) -> tuple[int, int] | None:
    scored = [(m, inputs.runs[(m, CLEAN)].value(metric)) for m in models if (m, CLEAN) in inputs.runs]
    scored = [(m, v) for m, v in scored if math.isfinite(v)]
    if model not in dict(scored):
        return None
    ordered = sorted(scored, key=lambda mv: -mv[1] if METRICS[metric].higher_is_better else mv[1])
    return [m for m, _ in ordered].index(model) + 1, len(ordered)


def _sanity_paragraph(inputs: ReportInputs) -> str | None:
    base = inputs.get(BASELINE, CLEAN)
    refs = [r for r in (inputs.get("empty", CLEAN), inputs.get("prior", CLEAN)) if r is not None]
    if base is None or not refs:
        return None
    beaten, lost = [], []
    for ref in refs:
        for metric in ACCURACY_METRICS:
            (beaten if base.value(metric) > ref.value(metric) else lost).append(
                f"{METRICS[metric].label} {100 * base.value(metric):.2f} vs {100 * ref.value(metric):.2f} % "
                f"({display_name(ref.model)})"
            )
    if not lost:
        return "**Sanity check:** the baseline is above the trivial predictors: " + "; ".join(beaten) + "."
    return (
        "**Sanity check FAILED:** the baseline is not above the trivial predictors in "
        + "; ".join(lost)
        + ". It has not learned more than they know, so its reliability numbers say little."
    )


def _offline_paragraph(inputs: ReportInputs, tolerance: float) -> tuple[str | None, dict]:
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
        ref = f", baseline {100 * base.value(metric):.2f} %" if base else ""
        parts.append(f"{METRICS[metric].label}: {display_name(best[0])} ({100 * best[1]:.2f} %{ref})")
    text = "**Offline calibration:** best per metric: " + "; ".join(parts) + "."
    if base is not None:
        worse = [m for m in methods if inputs.runs[(m, CLEAN)].value("ece_sem") > base.value("ece_sem")]
        changed = [
            m for m in methods
            if any(abs(inputs.runs[(m, CLEAN)].value(k) - base.value(k)) > tolerance for k in ACCURACY_METRICS)
        ]
        facts["raised_ece_sem"], facts["accuracy_changed"] = worse, changed
        text += (
            " ECE_sem rose above the uncalibrated baseline's with: " + ", ".join(display_name(m) for m in worse) + "."
            if worse else " Every method lowered ECE_sem below the uncalibrated baseline's."
        )
        if changed:
            text += " Accuracy moved by more than the tolerance with: " + ", ".join(display_name(m) for m in changed) + "."
    rank = _rank(inputs, methods, "ece_sem", PROPOSED_OFFLINE)
    if rank is not None:
        prr_rank = _rank(inputs, methods, "prr_sem", PROPOSED_OFFLINE)
        text += f" ReliOcc's offline calibration ranks {rank[0]} of {rank[1]} by ECE_sem"
        text += f" and {prr_rank[0]} of {prr_rank[1]} by PRR_sem." if prr_rank else "."
        facts["reliocc_cal_rank_ece_sem"] = rank[0]
    return text, facts


def _online_paragraph(inputs: ReportInputs) -> str | None:
    methods = [m for m in ONLINE_TABLE.rows if (m, CLEAN) in inputs.runs]
    if len(methods) < 3 or PROPOSED not in methods:
        return None
    bests = {k: _best_of(inputs, methods, k) for k in RELIABILITY_COLUMNS}
    wins = [METRICS[k].label for k, b in bests.items() if b and b[0] == PROPOSED]
    others = [f"{METRICS[k].label}: {display_name(b[0])}" for k, b in bests.items() if b and b[0] != PROPOSED]
    text = f"**Against the other online methods** ({', '.join(display_name(m) for m in methods if m != PROPOSED)}): "
    text += f"ReliOcc is best in {', '.join(wins) if wins else 'none'} of the reliability columns"
    return text + (f"; best elsewhere: {'; '.join(others)}." if others else ".")


def honest_reading(inputs: ReportInputs, *, tolerance: float, margin: float) -> tuple[str, dict]:
    """Markdown paragraphs and their facts as a dict (for ``summary.json``)."""
    lines: list[str] = []
    facts: dict = {"tolerance": tolerance, "margin": margin, "conditions": {}}
    clean = check_claim(inputs, CLEAN, tolerance=tolerance, margin=margin)
    facts["conditions"][CLEAN] = clean.as_dict()
    if clean.verdict == "missing":
        lines.append(
            f"**Clean data: cannot be judged**: metrics of `{BASELINE}` and `{PROPOSED}` on `clean` are both needed."
        )
    else:
        lines.append(
            f"**Clean data: {_VERDICT_WORDS[clean.verdict]}.** ReliOcc against the baseline: "
            + "; ".join(d.phrase() for d in clean.reliability)
            + f"; {_accuracy_sentence(clean)}."
        )
    corrupted = [c for c in condition_order(inputs.conditions) if c != CLEAN]
    checks = [check_claim(inputs, c, tolerance=tolerance, margin=margin) for c in corrupted]
    judged = [c for c in checks if c.verdict != "missing"]
    for check in checks:
        facts["conditions"][check.condition] = check.as_dict()
    if judged:
        counts = {v: sum(c.verdict == v for c in judged) for v in ("holds", "partly", "fails")}
        lines.append(
            f"**Under corruption:** of {len(judged)} corrupted conditions with both models, the claim holds in "
            f"{counts['holds']}, holds in part in {counts['partly']} and does not hold in {counts['fails']}."
        )
        header = "| Condition | Verdict | " + " | ".join(
            f"\u0394{METRICS[m].label} (pp)" for m in (*RELIABILITY_COLUMNS, *ACCURACY_METRICS)
        ) + " |"
        lines.append(header + "\n|:---|:---|" + "---:|" * (len(RELIABILITY_COLUMNS) + len(ACCURACY_METRICS)))
        for check in judged:
            cells = [
                f"{100 * d.change:+.2f}" if d.verdict != "missing" else "\u2013"
                for d in (*check.reliability, *check.accuracy)
            ]
            lines[-1] += f"\n| {check.condition} | {check.verdict} | " + " | ".join(cells) + " |"
    for paragraph in (_online_paragraph(inputs), _sanity_paragraph(inputs)):
        if paragraph:
            lines.append(paragraph)
    offline_text, offline_facts = _offline_paragraph(inputs, tolerance)
    if offline_text:
        lines.append(offline_text)
        facts["offline"] = offline_facts
    lines.append(
        f"Deltas are ReliOcc minus baseline in percentage points; PRR and mIoU/IoU are better higher, ECE lower; "
        f"changes under {100 * margin:.2f} pp count as unchanged; one training seed per model, so small "
        f"differences are within seed-to-seed noise, which this report does not estimate."
    )
    return "\n\n".join(lines), facts
