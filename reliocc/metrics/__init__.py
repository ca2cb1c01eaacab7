"""Accuracy and reliability metrics of semantic occupancy: IoU, mIoU, ECE and PRR, geometric and semantic.

Modules: ``accumulators`` (``OccupancyMetrics``, streaming a split through sum-only tallies),
``functional`` (the math on those tallies), ``binning``, ``definitions``, ``results``,
``validation``, ``statistics``, ``voxel_views``, ``external`` (predictions made elsewhere).
Definitions are in ``docs/metrics.md``. This package file imports nothing: import the modules.
"""
