"""Training curves from ``reports/train/<model>.csv``: one panel per loss term, one line per model.

The ``loss`` (or ``total``) column comes first; every other column but ``epoch``, ``lr`` and
``wall_time_s`` is a loss term, drawn for the models that log it. A panel whose values span more
than a factor of 30 uses a log scale.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
from matplotlib.ticker import FormatStrFormatter, MaxNLocator, NullFormatter

from reliocc.report.catalog import display_name, model_colour
from reliocc.report.figures.style import figure_header, new_figure, save_png, styled
from reliocc.report.inputs import TOTAL_LOSS_COLUMNS, TrainLog

MAX_COLUMNS = 4


@styled
def training_figure(logs: dict[str, TrainLog], path: Path, *, dpi: int, title: str) -> Path | None:
    """Write the curves of ``logs``; None when no log has a row."""
    logs = {m: logs[m] for m in logs if logs[m].columns["epoch"].size}
    if not logs:
        return None
    terms: list[str] = []
    for log in logs.values():
        terms += [t for t in log.loss_terms if t not in terms]
    terms.sort(key=lambda t: t not in TOTAL_LOSS_COLUMNS)
    ncols = min(MAX_COLUMNS, len(terms))
    nrows = math.ceil(len(terms) / ncols)
    fig, axes = new_figure(3.4 * ncols, 2.7 * nrows + 0.5, nrows, ncols)
    for ax, term in zip(axes.ravel(), terms):
        drawn = []
        for model, log in logs.items():
            if term not in log.columns:
                continue
            y = log.columns[term]
            ax.plot(log.columns["epoch"], y, marker="o", ms=2.5, lw=1.4, color=model_colour(model),
                    label=display_name(model).lstrip("+ "))
            drawn.append(y[np.isfinite(y)])
        values = np.concatenate(drawn) if drawn else np.array([])
        if values.size and values.min() > 0 and values.max() / values.min() > 30:
            ax.set_yscale("log")
            ax.yaxis.set_major_formatter(FormatStrFormatter("%g"))
            ax.yaxis.set_minor_formatter(NullFormatter())
        ax.xaxis.set_major_locator(MaxNLocator(integer=True))
        ax.set_title("total loss" if term in TOTAL_LOSS_COLUMNS else term)
        ax.set_xlabel("epoch")
        ax.set_ylabel("loss (batch mean)")
    for ax in axes.ravel()[len(terms):]:
        ax.set_visible(False)
    handles: dict = {}
    for ax in axes.ravel()[: len(terms)]:
        for h, lab in zip(*ax.get_legend_handles_labels()):
            handles.setdefault(lab, h)
    figure_header(fig, title, list(handles.values()), list(handles),
                  ncol=len(handles) if len(handles) <= 7 else math.ceil(len(handles) / 2))
    return save_png(fig, path, dpi)
