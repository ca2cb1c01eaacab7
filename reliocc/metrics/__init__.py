"""Accuracy and reliability metrics of semantic occupancy, geometric and semantic: IoU, mIoU, ECE
(top-label, adaptive, class-wise, by range), PRR, NLL, Brier, AUROC, FPR95, AURC and E-AURC.

Modules: ``accumulators`` (``OccupancyMetrics``, streaming a split through sum-only tallies),
``statistics`` (the tallies and how a batch adds to them), ``classwise`` (the class-wise tallies),
``formulas`` (every metric once, batched over resampled tallies), ``specs`` (the table of metrics:
names, directions, labels, views), ``functional`` (the scalar face of the formulas), ``binning``,
``definitions``, ``results``, ``validation``, ``voxel_views``, ``scan_states`` and ``bootstrap``
(per-scan tallies and intervals), ``external`` (predictions made elsewhere). Definitions are in
``docs/metrics.md``. This package file imports nothing: import the modules.
"""
