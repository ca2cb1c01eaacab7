"""Error maps beside uncertainty maps in top view, baseline vs ReliOcc (paper Figure 3).

One row per val sample; columns: the ground truth seen from above, then for each model its error
map (red: a voxel of the column is wrong) and its uncertainty map (max over the column of
1 - confidence; yellow = uncertain), and for a model with a learned sigma also the sigma map
(max over the column, scaled to the model's 99th percentile). Each uncertainty panel gives the
AUROC with which the column's uncertainty singles out its error (0.5 = no better than chance).
A legend names the classes the ground-truth panels show. The rows are the saved frames that differ
most (:func:`select_rows`), not simply the first ones, which are often consecutive frames of one street.
Reductions: ``reliocc.report.topview``.
"""

from __future__ import annotations

from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib import colormaps
from matplotlib.colors import ListedColormap
from matplotlib.figure import Figure
from matplotlib.patches import Patch

from reliocc.classes import CLASS_COLORS, CLASS_NAMES, IGNORE
from reliocc.data.grid import SEMANTICKITTI_ORIGIN_M, SEMANTICKITTI_SHAPE, SEMANTICKITTI_VOXEL_M
from reliocc.report.catalog import display_name, model_colour
from reliocc.report.figures.style import new_figure, save_png, styled
from reliocc.report.inputs import SampleSet
from reliocc.report.topview import auroc, column_error, column_max, column_top_class

X_RANGE = (SEMANTICKITTI_ORIGIN_M[0], SEMANTICKITTI_ORIGIN_M[0] + SEMANTICKITTI_SHAPE[0] * SEMANTICKITTI_VOXEL_M)
Y_RANGE = (SEMANTICKITTI_ORIGIN_M[1], SEMANTICKITTI_ORIGIN_M[1] + SEMANTICKITTI_SHAPE[1] * SEMANTICKITTI_VOXEL_M)
NO_VALID = "#ffffff"
EMPTY_GREY = 0.93
ERROR_CMAP = ListedColormap(["#dfe7f2", "#d62728"])
UNCERTAINTY_CMAP = colormaps["viridis"].with_extremes(bad=NO_VALID)


def _show(ax, image: np.ndarray, **kwargs):
    """Draw an (X, Y) map with forward up and left on the left, axes in metres."""
    handle = ax.imshow(image, origin="lower", extent=(*Y_RANGE, *X_RANGE), interpolation="nearest", **kwargs)
    ax.set_xlim(Y_RANGE[1], Y_RANGE[0])
    ax.plot([0], [X_RANGE[0] + 0.8], marker="^", color="black", ms=5, clip_on=False)
    ax.grid(False)
    ax.tick_params(labelsize=7)
    for spine in ax.spines.values():
        spine.set_visible(True)
        spine.set_color("#999999")
    return handle


def _gt_image(labels: np.ndarray) -> np.ndarray:
    classes = column_top_class(labels)
    rgb = CLASS_COLORS[np.clip(classes, 0, None)].astype(np.float32) / 255.0
    rgb[classes == 0] = EMPTY_GREY
    rgb[classes < 0] = 1.0
    return rgb


def class_legend(labels: Sequence[np.ndarray]) -> list[Patch]:
    """Legend entries for the ground-truth top views of ``labels`` (each (X, Y, Z)): the classes they show,
    in class order, then the empty and no-valid-voxel colours."""
    shown = sorted({int(c) for grid in labels for c in np.unique(column_top_class(grid)) if c > 0})
    handles = [Patch(facecolor=CLASS_COLORS[c] / 255.0, edgecolor="#999999", lw=0.4, label=CLASS_NAMES[c]) for c in shown]
    handles.append(Patch(facecolor=(EMPTY_GREY,) * 3, edgecolor="#999999", lw=0.4, label="empty column"))
    handles.append(Patch(facecolor=NO_VALID, edgecolor="#999999", lw=0.4, label="no valid voxel"))
    return handles


def _sequence(name: str) -> str:
    """The sequence of a sample name ``SS/FFFFFF`` (empty for position names)."""
    return name.split("/")[0] if "/" in name else ""


def frame_distance(a: np.ndarray, b: np.ndarray, name_a: str, name_b: str) -> float:
    """How different two saved frames are: 1 for different sequences (streets), plus the share of the voxels
    valid in both whose ground-truth label differs (0..1)."""
    valid = (a != IGNORE) & (b != IGNORE)
    changed = float(np.mean(a[valid] != b[valid])) if valid.any() else 0.0
    return float(_sequence(name_a) != _sequence(name_b)) + changed


def select_rows(sets: Sequence[SampleSet], count: int) -> list[tuple[int, ...]]:
    """``count`` frames saved by every set (indices per set, :func:`_paired_indices`) that differ most:
    the farthest pair by :func:`frame_distance` on the first set's labels, then greedily the frame farthest
    from those chosen (ties: the earlier frame), returned in saved order."""
    pairs = _paired_indices(sets)
    if count >= len(pairs):
        return pairs
    if count <= 1:
        return pairs[:count]
    ref = sets[0]
    n = len(pairs)
    dist = np.zeros((n, n))
    for i in range(n):
        for j in range(i + 1, n):
            a, b = pairs[i][0], pairs[j][0]
            dist[i, j] = dist[j, i] = frame_distance(ref.labels[a], ref.labels[b], ref.names[a], ref.names[b])
    first = np.unravel_index(int(np.argmax(dist)), dist.shape)
    chosen = sorted(int(k) for k in first)
    while len(chosen) < count:
        rest = [k for k in range(n) if k not in chosen]
        chosen.append(max(rest, key=lambda k: (dist[k, chosen].min(), -k)))
    return [pairs[k] for k in sorted(chosen)]


@styled
def draw_error_maps(samples: dict[str, SampleSet], max_samples: int) -> Figure | None:
    """The figure for ``samples`` {model: SampleSet} (in column order); None if there is nothing to show."""
    models = [m for m, s in samples.items() if s.labels.shape[0] > 0]
    if not models or max_samples < 1:
        return None
    pairs = select_rows([samples[m] for m in models], max_samples)
    rows = len(pairs)
    if rows == 0:
        return None
    columns: list[tuple[str, str]] = [("", "gt")]
    for model in models:
        columns += [(model, "error"), (model, "uncertainty")]
        if samples[model].sigma is not None:
            columns.append((model, "sigma"))
    fig, axes = new_figure(2.45 * len(columns), 2.75 * rows + 0.7, rows, len(columns))
    images = {}
    for row, indices in enumerate(pairs):
        index = dict(zip(models, indices))
        reference, ref_index = samples[models[0]], indices[0]
        for col, (model, kind) in enumerate(columns):
            ax = axes[row][col]
            if kind == "gt":
                _show(ax, _gt_image(reference.labels[ref_index]))
                ax.set_title(f"ground truth\n{reference.names[ref_index]}")
                continue
            s, i = samples[model], index[model]
            error = column_error(s.labels[i], s.pred[i])
            valid = np.isfinite(error)
            name = display_name(model).lstrip("+ ")
            if kind == "error":
                masked = np.ma.masked_invalid(error)
                _show(ax, masked, cmap=ERROR_CMAP.with_extremes(bad=NO_VALID), vmin=0, vmax=1)
                ax.set_title(f"{name}: error\n{100 * np.nanmean(error):.1f} % of columns wrong", color=model_colour(model))
                continue
            values = 1.0 - s.confidence[i] if kind == "uncertainty" else s.sigma[i]  # type: ignore[index]
            column = column_max(values, s.labels[i])
            if kind == "sigma":
                scale = float(np.nanpercentile(s.sigma[s.labels != 255], 99)) or 1.0  # type: ignore[index]
                column = np.clip(column / scale, 0, 1)
            images[kind] = _show(ax, np.ma.masked_invalid(column), cmap=UNCERTAINTY_CMAP, vmin=0, vmax=1)
            score = auroc(column[valid], error[valid] > 0)
            label = "uncertainty 1 \u2212 conf." if kind == "uncertainty" else "\u03c3 / p99(\u03c3)"
            ax.set_title(f"{name}: {label}\nAUROC(error) {score:.2f}", color=model_colour(model))
    for r, axes_row in enumerate(axes):
        for c, ax in enumerate(axes_row):
            ax.tick_params(labelbottom=r == rows - 1, labelleft=c == 0)
    for ax in axes[-1]:
        ax.set_xlabel("y, lateral (m, left +)")
    for ax in axes[:, 0]:
        ax.set_ylabel("x, forward (m)")
    fig.suptitle("Top view: error map beside uncertainty map (each column of voxels reduced over z; "
                 "white: no valid voxel; \u25b2 ego car)", fontsize=11)
    legend = class_legend([samples[models[0]].labels[indices[0]] for indices in pairs])
    fig.legend(handles=legend, loc="outside lower center", ncol=min(len(legend), 10), fontsize=7,
               title="ground truth seen from above (top class of each column)", title_fontsize=8)
    if "uncertainty" in images:
        bar = fig.colorbar(images["uncertainty"], ax=axes, location="bottom", shrink=0.4, aspect=50, pad=0.02)
        bar.set_label("uncertainty (yellow = high); error maps: red = a wrong voxel in the column, blue-grey = all right",
                      fontsize=8)
    return fig


@styled
def error_uncertainty_figure(
    samples: dict[str, SampleSet], path: Path, *, dpi: int, max_samples: int
) -> Path | None:
    """Write the figure for ``samples`` {model: SampleSet} (in column order); None if empty."""
    fig = draw_error_maps(samples, max_samples)
    return save_png(fig, path, dpi) if fig is not None else None


def _paired_indices(sets: Sequence[SampleSet]) -> list[tuple[int, ...]]:
    """Indices of the same val frame in every set (matched by sequence/frame), in the first set's order.

    Sets that share no frame names (older files without them) are paired by position.
    """
    lookups = [{name: i for i, name in enumerate(s.names)} for s in sets]
    shared = [name for name in sets[0].names if all(name in lookup for lookup in lookups)]
    if shared:
        return [tuple(lookup[name] for lookup in lookups) for name in shared]
    count = min(s.labels.shape[0] for s in sets)
    return [(i,) * len(sets) for i in range(count)]
