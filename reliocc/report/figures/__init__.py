"""The report's figures, one module per family; each writes one PNG and returns its path (or None)."""

from reliocc.report.figures.calibration import rejection_figure, reliability_figure
from reliocc.report.figures.maps import error_uncertainty_figure
from reliocc.report.figures.robustness import robustness_figure
from reliocc.report.figures.training import training_figure

__all__ = [
    "error_uncertainty_figure",
    "rejection_figure",
    "reliability_figure",
    "robustness_figure",
    "training_figure",
]
