"""Change under corruption for the baseline and ReliOcc (paper Figures 4 and A1, as differences).

One panel per metric (semantic view: mIoU, PRR_sem, ECE_sem; geometric view: IoU, PRR_geo, ECE_geo):
per corrupted condition, a bar per model at metric(corrupted) - metric(clean) in percentage points
(weak and strong side by side under their corruption), so a 1 pp change reads at a glance, with the
paired 95 % street-jackknife t interval of that difference as an error bar (the same street left out under
both conditions; ``reliocc.report.intervals``; no bar without states). A dashed
line in the model's colour marks the prior's value relative to that model's clean value
(prior - clean, pp): a bar reaching it means the model fell to the prior. A line outside the bars'
range is not drawn across the panel; an arrow at the panel's edge gives its value instead.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

from matplotlib import transforms
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

from corruptions.registry import parse_condition
from reliocc.report.catalog import BASELINE, CLEAN, METRICS, PRIOR, PROPOSED, condition_order, display_name, model_colour
from reliocc.report.figures.style import figure_header, new_figure, save_png, styled
from reliocc.report.inputs import ReportInputs
from reliocc.report.intervals import Stats

VIEW_METRICS = {"sem": ("miou", "prr_sem", "ece_sem"), "geo": ("iou", "prr_geo", "ece_geo")}
VIEW_TITLES = {"sem": "Semantic accuracy and reliability", "geo": "Geometric (class-agnostic) accuracy and reliability"}
MIN_SPAN_PP = 1.0
"""The y-range of a panel spans at least this many pp, so a change of 0.05 pp does not fill the panel."""
ZERO_COLOUR = "#444444"
ERROR_COLOUR = "#111111"


@dataclass(frozen=True, slots=True, kw_only=True)
class RobustnessPanel:
    """One metric: per model, corrupted - clean per condition with its paired interval (low, high), and
    prior - clean (pp; NaN where missing)."""

    metric: str
    conditions: tuple[str, ...]
    deltas: dict[str, tuple[float, ...]]
    prior_offsets: dict[str, float]
    intervals: dict[str, tuple[tuple[float, float], ...]] | None = None


def robustness_data(
    inputs: ReportInputs, view: str, models: Sequence[str] = (BASELINE, PROPOSED), stats: Stats | None = None
) -> list[RobustnessPanel]:
    """The panels of ``view`` ("sem" or "geo"); empty when no model of ``models`` has clean and a corrupted run."""
    stats = stats if stats is not None else Stats(inputs)
    models = [m for m in models if (m, CLEAN) in inputs.runs and any(mm == m and c != CLEAN for mm, c in inputs.runs)]
    conditions = tuple(c for c in condition_order({c for m, c in inputs.runs if m in models}) if c != CLEAN)
    if not models or not conditions:
        return []
    prior = inputs.reference_run(PRIOR, CLEAN)
    panels = []
    for metric in VIEW_METRICS[view]:
        deltas, offsets, intervals = {}, {}, {}
        for model in models:
            clean = inputs.runs[(model, CLEAN)].value(metric)
            deltas[model] = tuple(
                100 * (inputs.runs[(model, c)].value(metric) - clean) if (model, c) in inputs.runs else math.nan
                for c in conditions
            )
            found = [stats.difference((model, c), (model, CLEAN), metric) for c in conditions]
            intervals[model] = tuple((100 * d.low, 100 * d.high) for d in found)
            offsets[model] = 100 * (prior.value(metric) - clean) if prior is not None else math.nan
        panels.append(RobustnessPanel(metric=metric, conditions=conditions, deltas=deltas, prior_offsets=offsets,
                                      intervals=intervals))
    return panels


def _positions(conditions: Sequence[str]) -> tuple[list[float], list[tuple[str, float]]]:
    """x of each condition (a gap between corruption groups) and (group label, centre) pairs."""
    xs: list[float] = []
    groups: list[tuple[str, list[float]]] = []
    x = 0.0
    for condition in conditions:
        group = parse_condition(condition)[0]
        if groups and groups[-1][0] != group:
            x += 0.6
        if not groups or groups[-1][0] != group:
            groups.append((group, []))
        xs.append(x)
        groups[-1][1].append(x)
        x += 1.0
    return xs, [(g, sum(v) / len(v)) for g, v in groups]


def _severity_tick(condition: str) -> str:
    severity = parse_condition(condition)[1]
    return {"weak": "w", "strong": "s", "none": ""}.get(severity, severity)


def _limits(panel: RobustnessPanel) -> tuple[float, float]:
    """y-range of a panel: the bars, their error bars and 0, at least ``MIN_SPAN_PP`` wide, with the prior lines
    that fall near it."""
    values = [v for d in panel.deltas.values() for v in d if math.isfinite(v)] + [0.0]
    values += [v for d in (panel.intervals or {}).values() for pair in d for v in pair if math.isfinite(v)]
    lo, hi = min(values), max(values)
    span = max(hi - lo, MIN_SPAN_PP)
    for offset in panel.prior_offsets.values():  # take in a prior line within one more span of the bars
        if math.isfinite(offset) and lo - span <= offset <= hi + span:
            lo, hi = min(lo, offset), max(hi, offset)
    span = max(hi - lo, MIN_SPAN_PP)
    centre = (lo + hi) / 2
    lo, hi = min(lo, centre - span / 2), max(hi, centre + span / 2)
    return lo - 0.12 * span, hi + 0.12 * span


def _error_bars(ax, xs: Sequence[float], panel: RobustnessPanel, model: str) -> None:
    """The paired interval of each bar, where it has one (asymmetric; an end inside the bar's value clips to it)."""
    pairs = (panel.intervals or {}).get(model, ())
    shown = [(x, d, lo, hi) for x, d, (lo, hi) in zip(xs, panel.deltas[model], pairs)
             if math.isfinite(d) and math.isfinite(lo) and math.isfinite(hi)]
    if not shown:
        return
    x, d, lo, hi = (list(column) for column in zip(*shown))
    errors = [[max(v - a, 0.0) for v, a in zip(d, lo)], [max(b - v, 0.0) for v, b in zip(d, hi)]]
    ax.errorbar(x, d, yerr=errors, fmt="none", ecolor=ERROR_COLOUR, elinewidth=0.9, capsize=2.0, zorder=5)


@styled
def draw_robustness(panels: Sequence[RobustnessPanel], view: str) -> Figure:
    """The figure of ``panels`` (one axes per metric); the caller saves or inspects it."""
    conditions = panels[0].conditions
    models = list(panels[0].deltas)
    xs, groups = _positions(conditions)
    fig, axes = new_figure(4.1 * len(panels), 3.6, 1, len(panels))
    width = 0.8 / len(models)
    for ax, panel in zip(axes[0], panels):
        spec = METRICS[panel.metric]
        ax.axhline(0.0, color=ZERO_COLOUR, lw=0.8, zorder=2)
        lo, hi = _limits(panel)
        for i, model in enumerate(models):
            offsets = [x + (i - (len(models) - 1) / 2) * width for x in xs]
            ax.bar(offsets, panel.deltas[model], width=width * 0.92, color=model_colour(model),
                   label=display_name(model).lstrip("+ "), zorder=3)
            _error_bars(ax, offsets, panel, model)
            offset = panel.prior_offsets[model]
            if not math.isfinite(offset):
                continue
            if lo <= offset <= hi:
                ax.axhline(offset, color=model_colour(model), lw=1.1, ls="--", zorder=4)
            else:
                edge, va = (hi, "top") if offset > hi else (lo, "bottom")
                arrow = "\u2191" if offset > hi else "\u2193"
                at_edge = transforms.blended_transform_factory(ax.transAxes, ax.transData)
                ax.text(0.02 + i * 0.96 / len(models), edge, f"prior {offset:+.1f} pp {arrow}", transform=at_edge,
                        color=model_colour(model), fontsize=7, va=va, ha="left")
        ax.set_ylim(lo, hi)
        ax.set_title(f"\u0394{spec.label} ({'higher' if spec.higher_is_better else 'lower'} is better {spec.arrow})")
        ax.set_ylabel(f"{spec.label} corrupted \u2212 clean (pp)")
        ax.set_xticks(xs)
        ax.set_xticklabels([_severity_tick(c) for c in conditions], fontsize=7)
        ax.grid(axis="x", visible=False)
        blend = transforms.blended_transform_factory(ax.transData, ax.transAxes)
        for label, centre in groups:
            ax.text(centre, -0.13, label.replace("_", " "), transform=blend, ha="center", va="top", fontsize=8)
        ax.set_xlim(xs[0] - 0.7, xs[-1] + 0.7)
    handles = [Patch(color=model_colour(m), label=display_name(m).lstrip("+ ")) for m in models]
    handles += [Line2D([], [], color="#777777", ls="--", lw=1.1, label="prior \u2212 model's clean value (its colour)"),
                Line2D([], [], color=ZERO_COLOUR, lw=0.8, label="clean (0)")]
    if any(math.isfinite(v) for p in panels for d in (p.intervals or {}).values() for pair in d for v in pair):
        handles.append(Line2D([], [], color=ERROR_COLOUR, lw=0.9, marker="_", label="paired 95 % interval"))
    figure_header(fig, f"{VIEW_TITLES[view]}: change under corruption, corrupted \u2212 clean in pp "
                  "(w: weak, s: strong)", handles)
    return fig


@styled
def robustness_figure(
    inputs: ReportInputs, view: str, path: Path, *, dpi: int, models: Sequence[str] = (BASELINE, PROPOSED),
    stats: Stats | None = None,
) -> Path | None:
    """Write the ``view`` ("sem" or "geo") figure; None without a clean and a corrupted run of ``models``."""
    panels = robustness_data(inputs, view, models, stats)
    return save_png(draw_robustness(panels, view), path, dpi) if panels else None
