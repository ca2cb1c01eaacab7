"""The report's honest reading: sentences generated from the numbers, never from hopes.

Every "better", "worse", "non-inferior", "degrades less" or "falls back" comes from a
:class:`~reliocc.report.verdicts.Judge` (``reliocc.report.verdicts``), the one place that holds the rule;
this module only words its verdicts, each change with its paired interval (``reliocc.report.wording``) and,
for the declared tests, its family and Holm-adjusted verdict (``reliocc.report.families``). All inputs are
fractions. Paragraphs, each left out when its files are missing:

- the paper's claim on clean val (the primary family): ReliOcc against the baseline raises PRR and lowers
  ECE, semantic and geometric (two-sided tests), while accuracy (mIoU, IoU) is non-inferior at the declared
  margins: ``holds`` (every reliability metric better and accuracy non-inferior, after adjustment),
  ``partly`` (some better, none inferior), ``fails`` (none better, or accuracy inferior), ``missing``;
  the same per corrupted condition (secondary family where declared);
- the robustness claim (``reliocc.report.robustness_claim``): ReliOcc's drop minus the baseline's;
- (in ``reliocc.report.reading_corruption``) what each corruption does to the baseline against its clean run,
  what the drop is due to (the attribution runs, ``reliocc.report.attribution``), which strong level costs
  least, and every model under every corruption against the ``prior`` reference;
- the mean resilience rates, each range scoped to its metric;
- the online methods, the sanity check against the trivial predictors, the offline calibrators
  (and, where the paper's Table 3 lists the same methods, whether its best agrees: ``reliocc.report.paper``),
  in ``reliocc.report.reading_methods``.
"""

from __future__ import annotations

from dataclasses import dataclass

from reliocc.report.catalog import ACCURACY_METRICS, BASELINE, CLEAN, METRICS, PROPOSED, RELIABILITY_COLUMNS, condition_order
from reliocc.report.estimates import Difference
from reliocc.report.families import INCONCLUSIVE, INFERIOR, NON_INFERIOR, PRIMARY, RELATIVE, SECONDARY
from reliocc.report.inputs import ReportInputs
from reliocc.report.reading_corruption import (
    FALLS_BACK,
    HOLDS,
    KEEPS_UNDER_HALF,
    NOT_ABOVE,
    TOWARD,
    corruption_paragraphs,
    prior_paragraph,
    prior_status,
)
from reliocc.report.robustness_claim import robustness_block, robustness_sentence
from reliocc.report.reading_methods import offline_paragraph, online_paragraph, resilience_sentence, sanity_paragraph
from reliocc.report.verdicts import BETTER, MISSING, Comparison, Judge
from reliocc.report.wording import compare, signed

__all__ = ["FALLS_BACK", "HOLDS", "KEEPS_UNDER_HALF", "NOT_ABOVE", "TOWARD", "ClaimCheck", "check_claim",
           "honest_reading", "prior_status"]


def claim_verdict(reliability: list[str], accuracy: list[str]) -> str:
    """"holds" (every defined reliability verdict better, every accuracy verdict non-inferior), "partly" (some
    better and no accuracy inferior), "fails" (none better, or an accuracy inferior), "missing"."""
    defined = [v for v in reliability if v != MISSING]
    if not defined:
        return MISSING
    if INFERIOR in accuracy:
        return "fails"
    better = sum(v == BETTER for v in defined)
    if better == len(defined) and accuracy and all(a == NON_INFERIOR for a in accuracy):
        return "holds"
    return "partly" if better else "fails"


@dataclass(frozen=True, slots=True, kw_only=True)
class ClaimCheck:
    """The paper's claim at one condition: the reliability differences and the accuracy non-inferiority tests,
    raw and, for the declared tests, adjusted within their family."""

    condition: str
    reliability: tuple[Comparison, ...]
    accuracy: tuple[Comparison, ...]
    verdicts: dict[str, str]  # metric -> raw verdict (better/worse/not resolved; accuracy: non-inferiority)
    adjusted: dict[str, str]  # metric -> verdict after Holm within its family (the raw one where exploratory)
    family: str
    tests: dict[str, Difference]

    @property
    def verdict(self) -> str:
        """The claim's verdict from the adjusted verdicts."""
        return claim_verdict([self.adjusted[c.metric] for c in self.reliability],
                             [self.adjusted[c.metric] for c in self.accuracy if c.metric in self.tests])

    @property
    def raw_verdict(self) -> str:
        return claim_verdict([self.verdicts[c.metric] for c in self.reliability],
                             [self.verdicts[c.metric] for c in self.accuracy if c.metric in self.tests])

    @property
    def accuracy_held(self) -> bool:
        return all(self.adjusted[c.metric] != INFERIOR for c in self.accuracy)

    def as_dict(self) -> dict:
        every = (*self.reliability, *self.accuracy)
        return {
            "verdict": self.verdict,
            "unadjusted_verdict": self.raw_verdict,
            "family": self.family,
            "accuracy_held": self.accuracy_held,
            "change": {c.metric: c.change for c in every},
            "verdicts": dict(self.verdicts),
            "adjusted_verdicts": dict(self.adjusted),
        }


def check_claim(
    inputs: ReportInputs, condition: str, *, judge: Judge, reference: str = BASELINE, candidate: str = PROPOSED,
) -> ClaimCheck:
    """Compare ``candidate`` with ``reference`` at ``condition`` (missing files give NaN values)."""
    pair = ((reference, condition), (candidate, condition))
    reliability = tuple(compare(inputs, m, *pair) for m in RELIABILITY_COLUMNS)
    accuracy = tuple(compare(inputs, m, *pair) for m in ACCURACY_METRICS)
    tests: dict[str, Difference] = {}
    verdicts, adjusted, families = {}, {}, set()
    for c in reliability:
        tests_of = judge.difference(c)
        verdicts[c.metric] = MISSING if tests_of is None else tests_of.verdict
        if tests_of is not None:
            tests[c.metric] = tests_of
    for c in accuracy:
        found = judge.non_inferiority(c)
        if found is None:  # no margin declared: "not worse"
            verdicts[c.metric] = judge.verdict(c)
        else:
            tests[c.metric], verdicts[c.metric] = found, found.verdict
    for metric, verdict in verdicts.items():
        test = judge.adjusted(tests[metric]) if metric in tests else None
        adjusted[metric] = test.adjusted_verdict if test is not None else verdict
        if test is not None:
            families.add(test.family)
    family = next(iter(families)) if len(families) == 1 else ("exploratory" if not families else "mixed")
    return ClaimCheck(condition=condition, reliability=reliability, accuracy=accuracy, verdicts=verdicts,
                      adjusted=adjusted, family=family, tests=tests)


_VERDICT_WORDS = {
    "holds": "the claim holds",
    "partly": "the claim holds only in part",
    "fails": "the claim does NOT hold",
    "missing": "cannot be judged (files missing)",
}


def _verdict_tail(check: ClaimCheck, metric: str) -> str:
    raw, adjusted = check.verdicts[metric], check.adjusted[metric]
    return raw if raw == adjusted or check.family == "exploratory" else f"{raw}; Holm: {adjusted}"


def _reliability_phrase(check: ClaimCheck, c: Comparison, judge: Judge) -> str:
    from reliocc.report.wording import phrase

    return phrase(c, judge, _verdict_tail(check, c.metric))


def accuracy_phrase(check: ClaimCheck, c: Comparison, judge: Judge) -> str:
    """``mIoU 12.10 → 11.19 % (-0.91 pp [-1.39, -0.30]; -7.52 % [-11.50, -3.54] against the margin -5.0 %:
    inconclusive)``."""
    from reliocc.report.wording import phrase, pp

    test = check.tests.get(c.metric)
    if test is None or test.kind != "non-inferiority":
        return phrase(c, judge, _verdict_tail(check, c.metric))
    label = METRICS[c.metric].label
    if test.null != 0 and not c.defined:
        return f"{label} not available"
    margin = judge.families.margins.get(c.metric)
    if margin is not None and margin.scale == RELATIVE:
        scale = (f"{100 * test.value:+.2f} %" + (f" [{100 * test.low:+.2f}, {100 * test.high:+.2f}]"
                                                if test.has_interval else "") + f" relative, margin {100 * test.null:+.1f} %")
    else:
        scale = f"margin {signed(test.null)} pp"
    return (f"{label} {100 * c.reference_value:.2f} → {100 * c.candidate_value:.2f} % ({pp(c, judge)}; {scale}: "
            f"{_verdict_tail(check, c.metric)})")


def _accuracy_sentence(check: ClaimCheck, judge: Judge) -> str:
    parts = "; ".join(accuracy_phrase(check, c, judge) for c in check.accuracy)
    word = ("non-inferior" if all(check.adjusted[c.metric] == NON_INFERIOR for c in check.accuracy)
            else "inferior" if not check.accuracy_held else "not shown non-inferior")
    return f"accuracy (non-inferiority): {parts}: {word}"


def _family_note(check: ClaimCheck, judge: Judge) -> str:
    if check.family in (PRIMARY, SECONDARY):
        size = len(judge.families_of_tests().members(check.family))
        return f" ({check.family} family, Holm over its {size} tests)"
    return " (exploratory, unadjusted)"


def _claim_paragraphs(inputs: ReportInputs, judge: Judge, facts: dict) -> list[str]:
    lines = []
    clean = check_claim(inputs, CLEAN, judge=judge)
    facts["conditions"][CLEAN] = clean.as_dict()
    if clean.verdict == MISSING:
        lines.append(f"**Clean data: cannot be judged**: metrics of `{BASELINE}` and `{PROPOSED}` on `clean` are both needed.")
    else:
        unadjusted = "" if clean.raw_verdict == clean.verdict else f" (before adjustment: {clean.raw_verdict})"
        lines.append(
            f"**Clean data{_family_note(clean, judge)}: {_VERDICT_WORDS[clean.verdict]}{unadjusted}.** ReliOcc "
            "against the baseline: " + "; ".join(_reliability_phrase(clean, c, judge) for c in clean.reliability)
            + f"; {_accuracy_sentence(clean, judge)}."
        )
    checks = [check_claim(inputs, c, judge=judge) for c in condition_order(inputs.conditions) if c != CLEAN]
    judged = [c for c in checks if c.verdict != MISSING]
    for check in checks:
        facts["conditions"][check.condition] = check.as_dict()
    if not judged:
        return lines
    counts = {v: sum(c.verdict == v for c in judged) for v in ("holds", "partly", "fails")}
    note = _family_note(judged[0], judge)
    lines.append(
        f"**The clean claim re-tested under corruption{note}:** of {len(judged)} corrupted conditions with both "
        f"models, it holds in {counts['holds']}, holds in part in {counts['partly']} and does not hold in "
        f"{counts['fails']} (verdicts after adjustment; the paper's claim out of domain is the robustness claim "
        "below)."
    )
    metrics = (*RELIABILITY_COLUMNS, *ACCURACY_METRICS)
    table = ["| Condition | Verdict | " + " | ".join(f"Δ{METRICS[m].label} (pp)" for m in metrics) + " |",
             "|:---|:---|" + "---:|" * len(metrics)]
    for check in judged:
        cells = []
        for c in (*check.reliability, *check.accuracy):
            found = judge.difference(c)
            text = found.text() if found is not None else signed(c.change)
            cells.append(f"{text} {_verdict_tail(check, c.metric)}")
        table.append(f"| {check.condition} | {check.verdict} | " + " | ".join(cells) + " |")
    lines.append("\n".join(table))
    return lines


def _seed_sentence(inputs: ReportInputs) -> str:
    models = [m for m in inputs.roles.order(inputs.models) if m not in inputs.roles.references]
    if all(len(inputs.plan.of(m)) < 2 for m in models):
        return ("One training seed per network: the intervals cover which val streets and scans were drawn, not "
                "seed-to-seed variation, which this report cannot estimate.")
    single = [m for m in models if len(inputs.plan.of(m)) < 2]
    text = (f"Training seeds: {inputs.plan.describe(models)}. A number is the mean over the seeds found; the intervals "
            "and verdicts of multi-seed models include the variation between seeds")
    if single:
        text += (f"; those of {', '.join(f'`{m}`' for m in single)} do not (one seed): their comparisons hold only the "
                 "seed variation of the other side")
    return text + "."


def honest_reading(inputs: ReportInputs, *, judge: Judge) -> tuple[str, dict]:
    """Markdown paragraphs and their facts as a dict (for ``summary.json``)."""
    facts: dict = {"conditions": {}}
    offline_text, offline_facts = offline_paragraph(inputs, judge)
    if offline_text:
        facts["offline"] = offline_facts
    paragraphs = [
        *_claim_paragraphs(inputs, judge, facts),
        robustness_sentence(robustness_block(judge)),
        *corruption_paragraphs(inputs, judge, facts),
        prior_paragraph(inputs, judge, facts),
        resilience_sentence(inputs, facts),
        online_paragraph(inputs, judge),
        sanity_paragraph(inputs, judge),
        offline_text,
    ]
    paragraphs.append(
        f"How the verdicts are decided: {judge.describe()}. Deltas are candidate minus reference in percentage "
        f"points, with their paired {100 * judge.stats.settings.level:.0f} % interval in brackets; PRR and mIoU/IoU "
        "are better higher, ECE lower. Only the primary and secondary families are adjusted for multiplicity; "
        "every other verdict is exploratory, and among them some resolved ones are expected by chance. "
        f"{_seed_sentence(inputs)}"
    )
    facts["judge"] = judge.facts()
    return "\n\n".join(p for p in paragraphs if p), facts
