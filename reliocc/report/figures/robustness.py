"""Metric vs condition for the baseline and ReliOcc (paper Figures 4 and A1).

One panel per metric (semantic view: mIoU, PRR_sem, ECE_sem; geometric view: IoU, PRR_geo, ECE_geo),
grouped bars per condition with weak and strong side by side under their corruption, and a dashed
line at each model's clean value so the loss under corruption reads at a glance.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

from matplotlib import transforms

from corruptions.registry import parse_condition
from reliocc.report.catalog import BASELINE, CLEAN, METRICS, PROPOSED, condition_order, display_name, model_colour
from reliocc.report.figures.style import figure_header, new_figure, save_png, styled
from reliocc.report.inputs import ReportInputs

VIEW_METRICS = {"sem": ("miou", "prr_sem", "ece_sem"), "geo": ("iou", "prr_geo", "ece_geo")}
VIEW_TITLES = {"sem": "Semantic accuracy and reliability", "geo": "Geometric (class-agnostic) accuracy and reliability"}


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


@styled
def robustness_figure(
    inputs: ReportInputs, view: str, path: Path, *, dpi: int, models: Sequence[str] = (BASELINE, PROPOSED)
) -> Path | None:
    """Write the ``view`` ("sem" or "geo") comparison; None without a corrupted run of ``models``."""
    models = [m for m in models if any(mm == m for mm, _ in inputs.runs)]
    if not models:
        return None
    conditions = condition_order({c for m, c in inputs.runs if m in models})
    if not any(c != CLEAN for c in conditions):
        return None
    xs, groups = _positions(conditions)
    metrics = VIEW_METRICS[view]
    fig, axes = new_figure(4.1 * len(metrics), 3.5, 1, len(metrics))
    width = 0.8 / len(models)
    for ax, metric in zip(axes[0], metrics):
        spec = METRICS[metric]
        for i, model in enumerate(models):
            values = [inputs.runs[(model, c)].value(metric) if (model, c) in inputs.runs else math.nan for c in conditions]
            offsets = [x + (i - (len(models) - 1) / 2) * width for x in xs]
            ax.bar(offsets, [100 * v for v in values], width=width * 0.92, color=model_colour(model),
                   label=display_name(model).lstrip("+ "), zorder=3)
            clean = inputs.runs.get((model, CLEAN))
            if clean is not None and math.isfinite(clean.value(metric)):
                ax.axhline(100 * clean.value(metric), color=model_colour(model), lw=0.9, ls="--", alpha=0.8, zorder=2)
        ax.set_title(f"{spec.label} ({'higher' if spec.higher_is_better else 'lower'} is better {spec.arrow})")
        ax.set_ylabel(f"{spec.label} (%)")
        ax.set_xticks(xs)
        ax.set_xticklabels([_severity_tick(c) for c in conditions], fontsize=7)
        ax.grid(axis="x", visible=False)
        blend = transforms.blended_transform_factory(ax.transData, ax.transAxes)
        for label, centre in groups:
            ax.text(centre, -0.13, label.replace("_", " "), transform=blend, ha="center", va="top", fontsize=8)
        ax.set_xlim(xs[0] - 0.7, xs[-1] + 0.7)
    handles, labels = axes[0][0].get_legend_handles_labels()
    figure_header(fig, f"{VIEW_TITLES[view]} under corruption (w: weak, s: strong; dashed: clean value)",
                  handles, labels)
    return save_png(fig, path, dpi)
