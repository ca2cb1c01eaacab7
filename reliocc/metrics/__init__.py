"""Accuracy and reliability metrics of semantic occupancy: IoU, mIoU, ECE and PRR, geometric and semantic.

``OccupancyMetrics`` streams a whole split through sum-only tallies; ``functional`` holds the math
on those tallies; definitions are in ``docs/metrics.md`` and ``definitions``.
"""

from reliocc.metrics.accumulators import OccupancyMetrics
from reliocc.metrics.definitions import DEFINITIONS_VERSION, PROBABILITY_SUM_TOLERANCE
from reliocc.metrics.results import headline_rows
from reliocc.metrics.validation import probabilities_from_logits

__all__ = [
    "DEFINITIONS_VERSION",
    "PROBABILITY_SUM_TOLERANCE",
    "OccupancyMetrics",
    "headline_rows",
    "probabilities_from_logits",
]
