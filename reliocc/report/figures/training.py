"""Training curves from ``reports/train/<model>.csv``: one panel per loss term, then one per val metric.

The ``loss`` (or ``total``) column comes first; every other column but ``epoch``, ``lr``,
``wall_time_s`` and the ``val_*`` metrics is a loss term, drawn for the models that log it. A loss
panel whose values span more than a factor of 30 uses a log scale. Each ``val_<metric>`` column
(clean val after an epoch, in percent: ``val_iou``, ``val_miou``, ``val_ece_sem``) gets a panel of
its own with a point per evaluated epoch; a column without any value (``val_every: 0``) draws none.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from pathlib import Path

import numpy as np
from matplotlib.figure import Figure
from matplotlib.ticker import FormatStrFormatter, MaxNLocator, NullFormatter

from reliocc.report.catalog import METRICS, display_name, model_colour
from reliocc.report.figures.style import figure_header, new_figure, save_png, styled
from reliocc.report.inputs import TOTAL_LOSS_COLUMNS, VAL_PREFIX, TrainLog

MAX_COLUMNS = 4


@dataclass(frozen=True, slots=True, kw_only=True)
class TrainingPanel:
    """One panel: its column, title, y label, and per model the (epochs, values) points to draw (finite only)."""

    column: str
    title: str
    ylabel: str
    curves: dict[str, tuple[np.ndarray, np.ndarray]]
    percent: bool


def _val_title(column: str) -> str:
    key = column[len(VAL_PREFIX):]
    spec = METRICS.get(key)
    return f"val {spec.label} (clean val, {spec.arrow})" if spec else f"val {key}"


def training_data(logs: dict[str, TrainLog]) -> list[TrainingPanel]:
    """The panels of ``logs``: loss terms (the total first), then the val metrics that have a value."""
    logs = {m: log for m, log in logs.items() if log.columns["epoch"].size}
    terms: list[str] = []
    vals: list[str] = []
    for log in logs.values():
        terms += [t for t in log.loss_terms if t not in terms]
        vals += [VAL_PREFIX + v for v in log.val_metrics if VAL_PREFIX + v not in vals]
    terms.sort(key=lambda t: t not in TOTAL_LOSS_COLUMNS)
    panels = []
    for column in (*terms, *vals):
        curves = {}
        for model, log in logs.items():
            if column not in log.columns:
                continue
            y = log.columns[column]
            finite = np.isfinite(y)
            if finite.any():
                curves[model] = (log.columns["epoch"][finite], y[finite])
        if not curves:
            continue
        val = column.startswith(VAL_PREFIX)
        title = _val_title(column) if val else ("total loss" if column in TOTAL_LOSS_COLUMNS else column)
        panels.append(TrainingPanel(column=column, title=title, ylabel="%" if val else "loss (batch mean)",
                                    curves=curves, percent=val))
    return panels


@styled
def draw_training(panels: list[TrainingPanel], title: str) -> Figure:
    """One axes per panel, ``MAX_COLUMNS`` to a row; the caller saves or inspects it."""
    ncols = min(MAX_COLUMNS, len(panels))
    nrows = math.ceil(len(panels) / ncols)
    fig, axes = new_figure(3.4 * ncols, 2.7 * nrows + 0.5, nrows, ncols)
    for ax, panel in zip(axes.ravel(), panels):
        drawn = []
        for model, (x, y) in panel.curves.items():
            y = 100 * y if panel.percent else y
            ax.plot(x, y, marker="o", ms=2.5, lw=1.4, color=model_colour(model), label=display_name(model).lstrip("+ "))
            drawn.append(y)
        values = np.concatenate(drawn)
        if not panel.percent and values.min() > 0 and values.max() / values.min() > 30:
            ax.set_yscale("log")
            ax.yaxis.set_major_formatter(FormatStrFormatter("%g"))
            ax.yaxis.set_minor_formatter(NullFormatter())
        epochs = np.unique(np.concatenate([x for x, _ in panel.curves.values()]))
        if epochs.size == 1:
            ax.set_xticks(epochs)
        else:
            ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_title(panel.title)
        ax.set_xlabel("epoch")
        ax.set_ylabel(panel.ylabel)
    for ax in axes.ravel()[len(panels):]:
        ax.set_visible(False)
    handles: dict = {}
    for ax in axes.ravel()[: len(panels)]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    figure_header(fig, title, list(handles.values()), list(handles),
                  ncol=len(handles) if len(handles) <= 7 else math.ceil(len(handles) / 2))
    return fig


@styled
def training_figure(logs: dict[str, TrainLog], path: Path, *, dpi: int, title: str) -> Path | None:
    """Write the curves of ``logs``; None when no log has a row."""
    panels = training_data(logs)
    return save_png(draw_training(panels, title), path, dpi) if panels else None
