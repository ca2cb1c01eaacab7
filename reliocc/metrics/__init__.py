"""Accuracy and reliability metrics of semantic occupancy, geometric and semantic: IoU, mIoU, ECE
(top-label, adaptive, class-wise, by range), PRR, NLL, Brier, AUROC, FPR95, AURC and E-AURC.

Modules: ``accumulators`` (``OccupancyMetrics``, streaming a split through sum-only tallies),
``statistics`` (the tallies and how a batch adds to them), ``classwise`` (the class-wise tallies),
``formulas`` (every metric once, batched over resampled tallies), ``specs`` (the table of metrics:
names, directions, labels, views), ``functional`` (the scalar face of the formulas), ``binning``,
``definitions``, ``results``, ``validation``, ``voxel_views``, ``scan_states`` and ``bootstrap``
(per-scan tallies and intervals), ``external`` (predictions made elsewhere). Definitions are in
``docs/metrics.md``.

The names most callers need are available from the package itself, imported on first use so that
importing one module of the package loads nothing else::

    from reliocc.metrics import OccupancyMetrics, probabilities_from_logits, DEFINITIONS_VERSION
"""

from __future__ import annotations

from typing import Any

__all__ = ["DEFINITIONS_VERSION", "OccupancyMetrics", "PROBABILITY_SUM_TOLERANCE", "probabilities_from_logits"]


def __getattr__(name: str) -> Any:
    if name == "OccupancyMetrics":
        from reliocc.metrics.accumulators import OccupancyMetrics

        return OccupancyMetrics
    if name == "probabilities_from_logits":
        from reliocc.metrics.validation import probabilities_from_logits

        return probabilities_from_logits
    if name in ("DEFINITIONS_VERSION", "PROBABILITY_SUM_TOLERANCE"):
        from reliocc.metrics import definitions

        return getattr(definitions, name)
    raise AttributeError(f"module 'reliocc.metrics' has no attribute {name!r}")
