"""What a corruption's drop is due to: its images or its stereo depth, measured by ablation (``summary.json``
``attribution``).

For a condition c with both attribution variants evaluated (``c@clean-stereo``: c's corrupted images with
the clean stereo depth; ``c@clean-images``: the clean images with c's stereo depth), for each model and
metric M, all four runs on the same val scans and paired (the same street left out of each):

- total = M(c) - M(clean): what the corruption does;
- images = M(c@clean-stereo) - M(clean): the images alone corrupted;
- depth = M(c@clean-images) - M(clean): the depth alone corrupted;
- interaction = total - images - depth = M(c) - M(c@clean-stereo) - M(c@clean-images) + M(clean): how far
  the two parts fail to add up (non-additivity); reported with its interval, never folded into a part.

Each part is judged by its interval (a resolved drop: "worse" for the metric's direction). The cause is
"images", "depth", "images and depth" (both parts resolved drops) or "neither part resolved", followed by
", not additive" where the interaction is resolved. No threshold on the stereo diagnostics is used.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass

from reliocc.layout import CLEAN_IMAGES, CLEAN_STEREO, variant_name
from reliocc.report.catalog import CLEAN, METRICS, PAPER_COLUMNS, condition_order
from reliocc.report.estimates import WORSE, Difference, subtract
from reliocc.report.verdicts import Judge

IMAGES = "images"
DEPTH = "depth"
BOTH = "images and depth"
NEITHER = "neither part resolved"
NOT_ADDITIVE = "not additive"


@dataclass(frozen=True, slots=True, kw_only=True)
class Attribution:
    """One model, condition and metric: the total change and its parts, each with its interval and verdict."""

    model: str
    condition: str
    metric: str
    total: Difference
    images: Difference
    depth: Difference
    interaction: Difference

    @property
    def cause(self) -> str:
        images, depth = self.images.verdict == WORSE, self.depth.verdict == WORSE
        cause = BOTH if images and depth else IMAGES if images else DEPTH if depth else NEITHER
        resolved = self.interaction.verdict not in ("not resolved", "missing") and self.interaction.has_interval
        return f"{cause}, {NOT_ADDITIVE}" if resolved else cause

    def as_dict(self) -> dict:
        def part(d: Difference) -> dict:
            return {k: v for k, v in d.as_dict().items() if k in ("value", "low", "high", "p", "verdict", "seeds",
                                                                  "one_seed")}

        return {"total": part(self.total), "images": part(self.images), "depth": part(self.depth),
                "interaction": part(self.interaction), "cause": self.cause}


def attribution_conditions(judge: Judge, model: str) -> list[str]:
    """The corrupted conditions of ``model`` with a clean run and both variants evaluated."""
    inputs = judge.stats.inputs
    return [c for c in condition_order(inputs.conditions) if c != CLEAN and (model, c) in inputs.runs
            and (model, CLEAN) in inputs.runs
            and all((model, variant_name(c, v)) in inputs.variants for v in (CLEAN_STEREO, CLEAN_IMAGES))]


def attribute(judge: Judge, model: str, condition: str, metric: str) -> Attribution | None:
    """The attribution of ``model``'s change under ``condition`` on ``metric``; None without the four runs."""
    if condition not in attribution_conditions(judge, model):
        return None
    stats = judge.stats
    clean, run = (model, CLEAN), (model, condition)
    stereo, images = (model, variant_name(condition, CLEAN_STEREO)), (model, variant_name(condition, CLEAN_IMAGES))
    q = {r: stats.quantity(r, metric) for r in (clean, run, stereo, images)}
    if not all(math.isfinite(x.point) for x in q.values()):
        return None

    def part(a, b, kind):
        return judge.keep(judge.judged(q[a].combine(q[b], subtract), metric, candidate=a, reference=b, kind=kind))

    interaction = q[run].combine(q[stereo], subtract).combine(q[images], subtract).combine(q[clean], lambda x, y: x + y)
    return Attribution(
        model=model, condition=condition, metric=metric,
        total=part(run, clean, "attribution: total"), images=part(stereo, clean, "attribution: images"),
        depth=part(images, clean, "attribution: depth"),
        interaction=judge.keep(judge.judged(interaction, metric, candidate=run, reference=clean,
                                             kind="attribution: interaction")),
    )


def attribution_block(judge: Judge, models: Sequence[str], metrics: Sequence[str] = PAPER_COLUMNS) -> dict:
    """model -> condition -> metric -> the attribution (``summary.json`` ``attribution``)."""
    block: dict = {}
    for model in models:
        for condition in attribution_conditions(judge, model):
            for metric in metrics:
                found = attribute(judge, model, condition, metric)
                if found is not None:
                    block.setdefault(model, {}).setdefault(condition, {})[metric] = found.as_dict()
    return block


def attribution_table(judge: Judge, models: Sequence[str], metrics: Sequence[str] = ("iou", "miou")) -> str | None:
    """A markdown table: per model and condition, each metric's total change and its images / depth parts (pp,
    with intervals), the interaction and the cause; None when no condition has both variants."""
    rows = []
    for model in models:
        for condition in attribution_conditions(judge, model):
            for metric in metrics:
                found = attribute(judge, model, condition, metric)
                if found is None:
                    continue
                rows.append(f"| `{model}` | {condition} | {METRICS[metric].label} | {found.total.text()} | "
                            f"{found.images.text()} | {found.depth.text()} | {found.interaction.text()} | {found.cause} |")
    if not rows:
        return None
    header = ["| Model | Condition | Metric | total (pp) | images only (pp) | depth only (pp) | interaction (pp) | cause |",
              "|:---|:---|:---|---:|---:|---:|---:|:---|"]
    return "\n".join(header + rows)
