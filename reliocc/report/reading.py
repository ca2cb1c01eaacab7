"""The report's honest reading: sentences generated from the numbers, never from hopes.

Every "better", "worse", "held" or "falls" comes from a :class:`~reliocc.report.verdicts.Judge`
(``reliocc.report.verdicts``), the one place that holds the rule; this module only words its verdicts,
each change with its paired interval (``reliocc.report.wording``). All inputs are fractions.
Paragraphs, each left out when its files are missing:

- the paper's claim per condition: ReliOcc (online) against the baseline raises PRR and lowers ECE,
  semantic and geometric, while accuracy (mIoU, IoU) is held: ``holds`` (every reliability metric
  better, accuracy held), ``partly`` (some better), ``fails`` (none better, or accuracy lost),
  ``missing`` (no files to judge);
- (in ``reliocc.report.reading_corruption``) what each corruption does to the baseline against its clean run, and whether that is depth lost
  (the condition's stereo within-5 % share or coverage falls) or appearance lost (stereo holds);
- every model under every corruption against the ``prior`` reference (it reads no image): which
  fall back to it (at or below it, or closer to it than to their own clean value) or move toward it;
- the mean resilience rates, each range scoped to its metric;
- the online methods, the sanity check against the trivial predictors, the offline calibrators
  (and, where the paper's Table 3 lists the same methods, whether its best agrees: ``reliocc.report.paper``),
  in ``reliocc.report.reading_methods``.
"""

from __future__ import annotations

from dataclasses import dataclass

from reliocc.report.catalog import ACCURACY_METRICS, BASELINE, CLEAN, METRICS, PROPOSED, RELIABILITY_COLUMNS, condition_order
from reliocc.report.inputs import ReportInputs
from reliocc.report.reading_corruption import (
    FALLS_BACK,
    HOLDS,
    NOT_ABOVE,
    TOWARD,
    corruption_paragraphs,
    prior_paragraph,
    prior_status,
)
from reliocc.report.reading_methods import offline_paragraph, online_paragraph, resilience_sentence, sanity_paragraph
from reliocc.report.verdicts import BETTER, MISSING, Comparison, Judge
from reliocc.report.wording import change_text, compare, phrase

__all__ = ["FALLS_BACK", "HOLDS", "NOT_ABOVE", "TOWARD", "ClaimCheck", "check_claim", "honest_reading", "prior_status"]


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


def _accuracy_sentence(check: ClaimCheck, judge: Judge) -> str:
    parts = "; ".join(phrase(c, judge) for c in check.accuracy)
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
            + "; ".join(phrase(c, judge) for c in clean.reliability)
            + f"; {_accuracy_sentence(clean, judge)}."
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
        cells = [change_text(c, judge) for c in (*check.reliability, *check.accuracy)]
        table.append(f"| {check.condition} | {check.verdict} | " + " | ".join(cells) + " |")
    lines.append("\n".join(table))
    return lines


def _seed_sentence(inputs: ReportInputs) -> str:
    seeds = inputs.seeds
    if len(seeds) < 2:
        return ("One training seed per network: the intervals cover which val streets and scans were drawn, not "
                "seed-to-seed variation, which this report cannot estimate.")
    return (f"{len(seeds)} training seeds per network and calibrator ({', '.join(map(str, seeds))}): each number is "
            f"the mean over the seeds found, its sample standard deviation over seeds beside its interval.")


def honest_reading(inputs: ReportInputs, *, judge: Judge) -> tuple[str, dict]:
    """Markdown paragraphs and their facts as a dict (for ``summary.json``)."""
    facts: dict = {"conditions": {}}
    offline_text, offline_facts = offline_paragraph(inputs, judge)
    if offline_text:
        facts["offline"] = offline_facts
    paragraphs = [
        *_claim_paragraphs(inputs, judge, facts),
        *corruption_paragraphs(inputs, judge, facts),
        prior_paragraph(inputs, judge, facts),
        resilience_sentence(inputs, facts),
        online_paragraph(inputs, judge),
        sanity_paragraph(inputs, judge),
        offline_text,
    ]
    paragraphs.append(
        f"How the verdicts are decided: {judge.describe()}. Deltas are candidate minus reference in percentage "
        f"points, with their paired 95 % interval in brackets; PRR and mIoU/IoU are better higher, ECE lower. "
        f"No correction for the many comparisons: some resolved verdicts are expected by chance. {_seed_sentence(inputs)}"
    )
    facts["judge"] = judge.facts()
    return "\n\n".join(p for p in paragraphs if p), facts
