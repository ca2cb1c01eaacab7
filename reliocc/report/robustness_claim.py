"""The paper's robustness claim (its Fig. 4: ReliOcc's reliability stays stable out of domain) as a test: the
difference of drops (ReliOcc corrupted - clean) - (baseline corrupted - clean), per corrupted condition and
averaged over them, for every metric, paired (the same left-out street in all four runs), with its interval
and a verdict: "degrades less", "degrades more" or "not resolved" (``summary.json`` ``robustness_claim``).

For ECE (lower is better) a drop is a rise, so "degrades less" is a difference below 0. The 6 columns of the
paper's claim are in the secondary family where ``report.families.secondary`` holds ``robustness``: their
Holm-adjusted verdicts are shown beside the raw ones.
"""

from __future__ import annotations

import math

from reliocc.report.catalog import BASELINE, METRICS, PAPER_COLUMNS, PROPOSED, SCALAR_METRICS
from reliocc.report.estimates import Difference, Quantity, _clean
from reliocc.report.families import EXPLORATORY
from reliocc.report.verdicts import MEAN_CONDITION, Judge, corrupted_conditions
from reliocc.report.wording import signed


def _entry(judge: Judge, found: Difference, candidate: Quantity, reference: Quantity) -> dict:
    test = judge.adjusted(found)
    out = {k: v for k, v in found.as_dict().items() if k in ("value", "low", "high", "p", "verdict", "seeds", "one_seed")}
    out["candidate_drop"], out["reference_drop"] = _clean(candidate.point), _clean(reference.point)
    out["family"] = test.family if test is not None else EXPLORATORY
    if test is not None:
        out["adjusted_p"] = _clean(test.adjusted_p)
        out["adjusted_verdict"] = test.adjusted_verdict
    return out


def robustness_block(judge: Judge, candidate: str = PROPOSED, reference: str = BASELINE) -> dict:
    """``{"candidate", "reference", "conditions": {condition: {metric: entry}}, "mean": {metric: entry}}`` with each
    entry the difference of drops, its interval, p, verdict, family (and adjusted verdict) and both models' drops;
    empty without both models on clean and a corrupted condition."""
    inputs = judge.stats.inputs
    conditions = corrupted_conditions(inputs, (reference, candidate))
    if not conditions:
        return {}
    metrics = [k for k in SCALAR_METRICS if all(math.isfinite(inputs.runs[(m, c)].value(k))
                                                 for m in (reference, candidate) for c in ("clean", *conditions))]
    block: dict = {"candidate": candidate, "reference": reference, "conditions": {}, "mean": {}}
    for metric in metrics:
        for condition in conditions:
            found = judge.drops_difference(condition, metric, candidate, reference)
            if found is not None:
                block["conditions"].setdefault(condition, {})[metric] = _entry(
                    judge, found, judge.drop(candidate, condition, metric), judge.drop(reference, condition, metric))
        found = judge.mean_drops_difference(conditions, metric, candidate, reference)
        if found is not None:
            means = [Quantity.mean([judge.drop(m, c, metric) for c in conditions], complete=len(conditions))
                     for m in (candidate, reference)]
            block["mean"][metric] = _entry(judge, found, *means)
    return block


def _number(value: float | None) -> float:
    return math.nan if value is None else value


def _interval_text(entry: dict) -> str:
    """``-1.20 [-2.00, -0.40]`` (pp) of a block entry."""
    text = signed(_number(entry["value"]))
    if entry["low"] is not None:
        text += f" [{signed(entry['low'])}, {signed(entry['high'])}]"
    return text


def _cell(entry: dict) -> str:
    text = _interval_text(entry)
    verdict = entry["verdict"]
    if "adjusted_verdict" in entry and entry["adjusted_verdict"] != verdict:
        verdict += f"; Holm: {entry['adjusted_verdict']}"
    return f"{text} {verdict}"


def robustness_section(judge: Judge, block: dict) -> str:
    """The README section: what is tested, then one row per condition and the mean, the paper's 6 columns."""
    title = "## Robustness claim (paper Fig. 4): does ReliOcc degrade less than the baseline?"
    if not block:
        return f"{title}\n\n_Needs `{BASELINE}` and `{PROPOSED}` on `clean` and at least one corrupted condition._"
    metrics = [k for k in PAPER_COLUMNS if k in block["mean"]]
    family = "secondary" if any(e.get("family") == "secondary" for e in block["mean"].values()) else "exploratory"
    intro = (f"The difference of drops (ReliOcc corrupted \u2212 clean) \u2212 (baseline corrupted \u2212 clean), pp, "
             "per condition and averaged over the corrupted conditions, paired (the same street left out of all "
             "four runs), with its interval: **degrades less** where ReliOcc's drop is resolved smaller (for ECE: "
             f"its rise), **degrades more** where it is resolved larger. Family: {family} (Holm-adjusted verdict "
             "after `Holm:` where it differs). The mean drop of each model is beside (point values). Every metric "
             "is in `summary.json` (`robustness_claim`).")
    header = "| Condition | " + " | ".join(f"{METRICS[k].label} (pp)" for k in metrics) + " |"
    rows = [header, "|:---|" + "---:|" * len(metrics)]
    for condition, entries in block["conditions"].items():
        rows.append(f"| {condition} | " + " | ".join(_cell(entries[k]) if k in entries else "\u2013" for k in metrics) + " |")
    rows.append(f"| **{MEAN_CONDITION}** | " + " | ".join(_cell(block["mean"][k]) for k in metrics) + " |")
    drops = "; ".join(
        f"{METRICS[k].label} {signed(_number(block['mean'][k]['candidate_drop']))} vs "
        f"{signed(_number(block['mean'][k]['reference_drop']))} pp" for k in metrics)
    return "\n\n".join([title, intro, "\n".join(rows),
                        f"Mean change from clean over the corrupted conditions, ReliOcc vs baseline: {drops}."])


def robustness_sentence(block: dict) -> str | None:
    """One sentence for the reading: the verdict averaged over the conditions, per metric (adjusted where declared)."""
    if not block or not block["mean"]:
        return None
    parts = []
    for metric in (k for k in PAPER_COLUMNS if k in block["mean"]):
        entry = block["mean"][metric]
        verdict = entry.get("adjusted_verdict", entry["verdict"])
        held = "" if verdict == entry["verdict"] else f", unadjusted {entry['verdict']}"
        parts.append(f"{METRICS[metric].label} {_interval_text(entry)} ({verdict}{held})")
    return ("**The robustness claim** (the paper's Fig. 4: ReliOcc's reliability stays stable out of domain), tested "
            "as ReliOcc's drop minus the baseline's, averaged over the corrupted conditions (pp; the section "
            "\"Robustness claim\" has every condition): " + "; ".join(parts) + ".")
