"""Reliability diagrams (paper Figure 5) and rejection curves, clean val split.

From the ``reliability`` and ``rejection`` entries of each metrics file, for the compared models
(baseline, ReliOcc, ReliOcc offline, whichever have files) and each view they hold: semantic over
all valid voxels (``sem``), semantic over GT-occupied voxels (``sem_occupied``), geometric (``geo``).

- Reliability diagrams: one column per model, per view a diagram and under it the voxel count per
  bin (log scale), so a bin's gap can be weighed by how many voxels it holds. The diagram: per
  confidence bin the accuracy (bar in the model's colour) and the gap to the bin's mean confidence
  (hatched); the diagonal is perfect calibration. Empty bins are left out.
- Rejection curves: one panel per view with every model overlaid: errors still kept / all valid
  voxels against the fraction of least-confident voxels rejected (solid), with each model's random
  rejection (dashed) and oracle that rejects errors first (dotted), in its colour (models with the
  same errors share them). PRR is the model's area gain over random as a share of the oracle's.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.patches import Patch
from matplotlib.ticker import LogLocator, NullFormatter

from reliocc.report.catalog import BASELINE, CLEAN, PROPOSED, PROPOSED_OFFLINE, display_name, model_colour
from reliocc.report.figures.style import (
    GAP_COLOUR,
    GAP_FACE,
    ORACLE_COLOUR,
    RANDOM_COLOUR,
    figure_header,
    new_figure,
    save_png,
    styled,
)
from reliocc.report.inputs import ReportInputs

VIEWS = {"sem": "semantic", "sem_occupied": "semantic, GT-occupied voxels", "geo": "geometric"}
"""View key (``prr_<view>``, ``ece_<view>``, ``reliability[<view>]``) -> panel title, in drawing order."""
DEFAULT_MODELS = (BASELINE, PROPOSED, PROPOSED_OFFLINE)


def _floats(values: object) -> np.ndarray:
    return np.array([math.nan if v is None else float(v) for v in (values or [])], dtype=np.float64)  # type: ignore[union-attr]


def _short(model: str) -> str:
    return display_name(model).lstrip("+ ")


@dataclass(frozen=True, slots=True, kw_only=True)
class ReliabilityPanel:
    """One model and view: the non-empty bins (percent) and their voxel counts, and the run's ECE (fraction)."""

    model: str
    view: str
    left: np.ndarray
    width: np.ndarray
    accuracy: np.ndarray
    confidence: np.ndarray
    count: np.ndarray
    ece: float


@dataclass(frozen=True, slots=True, kw_only=True)
class RejectionCurve:
    """One model and view: rejected share and the model's, random and oracle errors kept (percent), PRR (fraction)."""

    model: str
    view: str
    rejected: np.ndarray
    model_curve: np.ndarray
    random: np.ndarray
    oracle: np.ndarray
    prr: float


def _entries(inputs: ReportInputs, models: Sequence[str], entry: str) -> list[tuple[str, str, dict]]:
    """(model, view, entry dict) for every compared model with a clean run and every view it holds, views in order."""
    found = []
    for view in VIEWS:
        for model in models:
            run = inputs.get(model, CLEAN)
            block = run.metrics.get(entry) if run is not None else None
            if isinstance(block, dict) and isinstance(block.get(view), dict):
                found.append((model, view, block[view]))
    return found


def reliability_data(inputs: ReportInputs, models: Sequence[str] = DEFAULT_MODELS) -> list[ReliabilityPanel]:
    """Every (model, view) diagram of the clean runs, views in ``VIEWS`` order."""
    panels = []
    for model, view, bins in _entries(inputs, models, "reliability"):
        lower, upper = _floats(bins.get("bin_lower")), _floats(bins.get("bin_upper"))
        count = _floats(bins.get("count"))
        conf, acc = _floats(bins.get("mean_confidence")), _floats(bins.get("accuracy"))
        keep = (count > 0) & np.isfinite(conf) & np.isfinite(acc)
        panels.append(ReliabilityPanel(
            model=model, view=view, left=100 * lower[keep], width=100 * (upper[keep] - lower[keep]),
            accuracy=100 * acc[keep], confidence=100 * conf[keep], count=count[keep],
            ece=inputs.runs[(model, CLEAN)].value(f"ece_{view}"),
        ))
    return panels


def rejection_data(inputs: ReportInputs, models: Sequence[str] = DEFAULT_MODELS) -> list[RejectionCurve]:
    """Every (model, view) rejection curve of the clean runs, views in ``VIEWS`` order."""
    return [
        RejectionCurve(
            model=model, view=view, rejected=100 * _floats(curve.get("rejected_fraction")),
            model_curve=100 * _floats(curve.get("model")), random=100 * _floats(curve.get("random")),
            oracle=100 * _floats(curve.get("oracle")), prr=inputs.runs[(model, CLEAN)].value(f"prr_{view}"),
        )
        for model, view, curve in _entries(inputs, models, "rejection")
    ]


def _shown(value: float) -> str:
    return f"{100 * value:.2f} %" if math.isfinite(value) else "undefined"


@styled
def draw_reliability(panels: Sequence[ReliabilityPanel]) -> Figure:
    """Columns: models; per view two rows, the diagram and the log voxel count per bin under it."""
    models = list(dict.fromkeys(p.model for p in panels))
    views = list(dict.fromkeys(p.view for p in panels))
    ratios = [r for _ in views for r in (3.0, 1.0)]
    fig, axes = new_figure(3.3 * len(models), 4.4 * len(views), 2 * len(views), len(models),
                           gridspec_kw={"height_ratios": ratios})
    by_key = {(p.model, p.view): p for p in panels}
    for col, model in enumerate(models):
        for row, view in enumerate(views):
            ax, hist = axes[2 * row][col], axes[2 * row + 1][col]
            panel = by_key.get((model, view))
            ax.plot([0, 100], [0, 100], color=ORACLE_COLOUR, lw=0.9, ls="--", zorder=4)
            if panel is not None and panel.count.size:
                ax.bar(panel.left, panel.accuracy, width=panel.width, align="edge", color=model_colour(model),
                       edgecolor="white", lw=0.5, zorder=2)
                ax.bar(panel.left, panel.confidence - panel.accuracy, bottom=panel.accuracy, width=panel.width,
                       align="edge", facecolor=GAP_FACE, hatch="///", edgecolor=GAP_COLOUR, lw=0.5, zorder=3)
                hist.bar(panel.left, panel.count, width=panel.width, align="edge", color=model_colour(model),
                         edgecolor="white", lw=0.5)
                hist.set_yscale("log")
                hist.yaxis.set_major_locator(LogLocator(base=10, numticks=4))
                hist.yaxis.set_minor_formatter(NullFormatter())
            ece = _shown(panel.ece) if panel is not None else "no data"
            ax.set_title(f"{_short(model)}, {VIEWS[view]}\nECE = {ece}", fontsize=9)
            ax.set_xlim(0, 100)
            ax.set_ylim(0, 100)
            ax.set_ylabel("accuracy (%)")
            ax.tick_params(labelbottom=False)
            hist.set_xlim(0, 100)
            hist.set_xlabel("confidence (%)")
            hist.set_ylabel("voxels (log)")
    handles = [
        Patch(facecolor="#9a9a9a", label="accuracy per confidence bin (model colour)"),
        Patch(facecolor=GAP_FACE, hatch="///", edgecolor=GAP_COLOUR, label="gap to the bin's mean confidence"),
        Line2D([], [], color=ORACLE_COLOUR, ls="--", lw=0.9, label="perfect calibration"),
    ]
    figure_header(fig, "Reliability diagrams, clean val split (gap above the bar: over-confident);\n"
                  "under each, the voxels per bin (log scale)", handles, ncol=min(3, len(handles)))
    return fig


@styled
def draw_rejection(curves: Sequence[RejectionCurve]) -> Figure:
    """One panel per view, every model overlaid with its random and oracle curves."""
    views = list(dict.fromkeys(c.view for c in curves))
    fig, axes = new_figure(4.2 * len(views), 4.0, 1, len(views))
    for ax, view in zip(axes[0], views):
        for curve in (c for c in curves if c.view == view):
            colour = model_colour(curve.model)
            ax.plot(curve.rejected, curve.random, color=colour, ls="--", lw=0.9, alpha=0.7)
            ax.plot(curve.rejected, curve.oracle, color=colour, ls=":", lw=1.1, alpha=0.7)
            ax.plot(curve.rejected, curve.model_curve, color=colour, lw=1.8,
                    label=f"{_short(curve.model)}: PRR {_shown(curve.prr)}")
        ax.set_xlim(0, 100)
        ax.set_ylim(bottom=0)
        ax.set_title(VIEWS[view])
        ax.set_xlabel("voxels rejected, least confident first (%)")
        ax.set_ylabel("errors kept / all voxels (%)")
        ax.legend(loc="upper right", fontsize=7)
    handles = [
        Line2D([], [], color="#9a9a9a", lw=1.8, label="model (its colour), least confident first"),
        Line2D([], [], color=RANDOM_COLOUR, ls="--", lw=0.9, label="its random rejection"),
        Line2D([], [], color=ORACLE_COLOUR, ls=":", lw=1.1, label="its oracle (errors first)"),
    ]
    figure_header(fig, "Rejection curves, clean val split (lower is better; PRR = area gained over random / "
                  "area gained by the oracle)", handles, ncol=3)
    return fig


@styled
def reliability_figure(
    inputs: ReportInputs, path: Path, *, dpi: int, models: Sequence[str] = DEFAULT_MODELS
) -> Path | None:
    """Write the reliability diagrams; None when no model has reliability data on clean."""
    return _drawn(reliability_data(inputs, models), draw_reliability, path, dpi)


@styled
def rejection_figure(
    inputs: ReportInputs, path: Path, *, dpi: int, models: Sequence[str] = DEFAULT_MODELS
) -> Path | None:
    """Write the rejection curves; None when no model has rejection data on clean."""
    return _drawn(rejection_data(inputs, models), draw_rejection, path, dpi)


def _drawn(data: Any, draw: Callable[[Any], Figure], path: Path, dpi: int) -> Path | None:
    """``draw(data)`` written to ``path``; None (nothing written) when ``data`` is empty."""
    return save_png(draw(data), path, dpi) if data else None
