"""Reliability diagrams (paper Figure 5) and rejection curves, clean val split.

Both figures have one column per model (baseline, ReliOcc, ReliOcc offline, whichever have files)
and one row per view (semantic over all valid voxels, geometric), from the ``reliability`` and
``rejection`` entries of each metrics file.

- Reliability diagram: per confidence bin, the accuracy (bar in the model's colour) and the gap to
  the bin's mean confidence (red, hatched); the diagonal is perfect calibration. Empty bins are left out.
- Rejection curve: errors still kept / all valid voxels against the fraction of least-confident
  voxels rejected, for the model, for random rejection and for the oracle that rejects errors first.
  PRR is the model's area gain over random as a share of the oracle's.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.lines import Line2D
from matplotlib.patches import Patch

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
from reliocc.report.inputs import ReportInputs, RunRecord

VIEWS = {"sem": "semantic", "geo": "geometric"}
DEFAULT_MODELS = (BASELINE, PROPOSED, PROPOSED_OFFLINE)


def _floats(values: object) -> np.ndarray:
    return np.array([math.nan if v is None else float(v) for v in (values or [])], dtype=np.float64)  # type: ignore[union-attr]


def _runs_with(inputs: ReportInputs, models: Sequence[str], entry: str) -> list[RunRecord]:
    runs = []
    for model in models:
        run = inputs.get(model, CLEAN)
        if run is not None and isinstance(run.metrics.get(entry), dict) and any(v in run.metrics[entry] for v in VIEWS):
            runs.append(run)
    return runs


def _title(run: RunRecord, view: str, metric: str) -> str:
    value = run.value(f"{metric}_{view}")
    shown = f"{100 * value:.2f} %" if math.isfinite(value) else "undefined"
    return f"{display_name(run.model).lstrip('+ ')}, {VIEWS[view]}\n{metric.upper()}_{view} = {shown}"


@styled
def reliability_figure(
    inputs: ReportInputs, path: Path, *, dpi: int, models: Sequence[str] = DEFAULT_MODELS
) -> Path | None:
    """Write the reliability diagrams; None when no model has reliability data on clean."""
    runs = _runs_with(inputs, models, "reliability")
    if not runs:
        return None
    fig, axes = new_figure(3.3 * len(runs), 6.6, len(VIEWS), len(runs))
    for col, run in enumerate(runs):
        for row, view in enumerate(VIEWS):
            ax = axes[row][col]
            bins = run.metrics["reliability"].get(view)
            ax.plot([0, 100], [0, 100], color=ORACLE_COLOUR, lw=0.9, ls="--", zorder=4)
            if bins:
                lower, upper = _floats(bins.get("bin_lower")), _floats(bins.get("bin_upper"))
                count = _floats(bins.get("count"))
                conf, acc = _floats(bins.get("mean_confidence")), _floats(bins.get("accuracy"))
                keep = (count > 0) & np.isfinite(conf) & np.isfinite(acc)
                left, width = 100 * lower[keep], 100 * (upper[keep] - lower[keep])
                ax.bar(left, 100 * acc[keep], width=width, align="edge", color=model_colour(run.model),
                       edgecolor="white", lw=0.5, zorder=2)
                ax.bar(left, 100 * (conf[keep] - acc[keep]), bottom=100 * acc[keep], width=width, align="edge",
                       facecolor=GAP_FACE, hatch="///", edgecolor=GAP_COLOUR, lw=0.5, zorder=3)
                share = count[keep] / max(count.sum(), 1.0)
                fullest = f"\nfullest bin: {100 * share.max():.0f} % of voxels" if share.size else ""
            else:
                fullest = ""
            ax.set_xlim(0, 100)
            ax.set_ylim(0, 100)
            ax.set_aspect("equal")
            ax.set_title(_title(run, view, "ece") + fullest, fontsize=9)
            ax.set_xlabel("confidence (%)")
            ax.set_ylabel("accuracy (%)")
    handles = [
        Patch(facecolor="#9a9a9a", label="accuracy per confidence bin (model colour)"),
        Patch(facecolor=GAP_FACE, hatch="///", edgecolor=GAP_COLOUR, label="gap to the bin's mean confidence"),
        Line2D([], [], color=ORACLE_COLOUR, ls="--", lw=0.9, label="perfect calibration"),
    ]
    figure_header(fig, "Reliability diagrams, clean val split\n(gap above the bar: over-confident)", handles,
                  ncol=min(3, len(runs)))
    return save_png(fig, path, dpi)


@styled
def rejection_figure(
    inputs: ReportInputs, path: Path, *, dpi: int, models: Sequence[str] = DEFAULT_MODELS
) -> Path | None:
    """Write the rejection curves; None when no model has rejection data on clean."""
    runs = _runs_with(inputs, models, "rejection")
    if not runs:
        return None
    fig, axes = new_figure(3.4 * len(runs), 6.2, len(VIEWS), len(runs))
    for col, run in enumerate(runs):
        for row, view in enumerate(VIEWS):
            ax = axes[row][col]
            curve = run.metrics["rejection"].get(view)
            if curve:
                r = 100 * _floats(curve.get("rejected_fraction"))
                ax.plot(r, 100 * _floats(curve.get("random")), color=RANDOM_COLOUR, ls="--", lw=1.2, label="random")
                ax.plot(r, 100 * _floats(curve.get("oracle")), color=ORACLE_COLOUR, ls=":", lw=1.4, label="oracle")
                ax.plot(r, 100 * _floats(curve.get("model")), color=model_colour(run.model), lw=1.8, label="model")
            ax.set_xlim(0, 100)
            ax.set_ylim(bottom=0)
            ax.set_title(_title(run, view, "prr"))
            ax.set_xlabel("voxels rejected, least confident first (%)")
            ax.set_ylabel("errors kept / all voxels (%)")
    handles = [
        Line2D([], [], color="#9a9a9a", lw=1.8, label="model (its colour), least confident first"),
        Line2D([], [], color=RANDOM_COLOUR, ls="--", lw=1.2, label="random rejection"),
        Line2D([], [], color=ORACLE_COLOUR, ls=":", lw=1.4, label="oracle (errors first)"),
    ]
    figure_header(fig, "Rejection curves, clean val split\n(lower is better; PRR = area gained over random / "
                  "area gained by the oracle)", handles, ncol=min(3, len(runs)))
    return save_png(fig, path, dpi)
