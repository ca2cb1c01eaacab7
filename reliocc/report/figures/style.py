"""Shared look of every figure: the Agg backend, fonts, grid, and byte-stable PNG writing."""

from __future__ import annotations

import functools
from collections.abc import Callable
from pathlib import Path
from typing import Any, TypeVar

import matplotlib

matplotlib.use("Agg")

import matplotlib.pyplot as plt  # noqa: E402
from matplotlib.figure import Figure  # noqa: E402

RC = {
    "font.size": 9,
    "axes.titlesize": 10,
    "axes.labelsize": 9,
    "axes.spines.top": False,
    "axes.spines.right": False,
    "axes.grid": True,
    "grid.alpha": 0.3,
    "grid.linewidth": 0.6,
    "legend.fontsize": 8,
    "legend.frameon": False,
    "figure.facecolor": "white",
    "savefig.facecolor": "white",
}
RANDOM_COLOUR = "#8c8c8c"
ORACLE_COLOUR = "#222222"
GAP_COLOUR = "#222222"  # hatch of the reliability gap: dark, so it shows on every model colour
GAP_FACE = (0.0, 0.0, 0.0, 0.12)
F = TypeVar("F", bound=Callable[..., Any])


def styled(func: F) -> F:
    """Run a figure function under the report's rc settings (labels, grid, fonts)."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        with plt.rc_context(RC):
            return func(*args, **kwargs)

    return wrapper  # type: ignore[return-value]


def new_figure(width_in: float, height_in: float, nrows: int = 1, ncols: int = 1, **kwargs):
    """A figure (constrained layout) and its axes array (always 2-D); call inside a ``@styled`` function."""
    kwargs.setdefault("layout", "constrained")
    return plt.subplots(nrows, ncols, figsize=(width_in, height_in), squeeze=False, **kwargs)


def figure_header(fig: Figure, title: str, handles: list, labels: list[str] | None = None, ncol: int | None = None) -> None:
    """The figure's title with its legend right below it, above the panels (constrained layout)."""
    labels = labels if labels is not None else [h.get_label() for h in handles]
    fig.legend(handles, labels, loc="outside upper center", ncol=ncol or len(handles), title=title,
               title_fontsize=11)


def save_png(fig: Figure, path: Path, dpi: int) -> Path:
    """Write ``fig`` as PNG at ``dpi`` without the version stamp (same input -> same bytes); closes it."""
    fig.savefig(path, format="png", dpi=dpi, metadata={"Software": None}, bbox_inches="tight", pad_inches=0.1)
    plt.close(fig)
    return path
