"""The fixed choices behind every metric, in one place (see ``docs/metrics.md``).

Changing any of them changes reported numbers: bump ``DEFINITIONS_VERSION`` with it.
"""

from __future__ import annotations

DEFINITIONS_VERSION = "reliocc-metrics-2"
"""Written into every result so that numbers computed under other definitions are never mixed."""

PROBABILITY_SUM_TOLERANCE = 1e-3
"""Largest accepted |sum_c p_c - 1| per voxel. Loose enough for float16-stored softmax outputs
(each value carries a relative error of 2^-11, so their sum is off by up to ~5e-4), tight enough to
catch logits or unnormalised scores passed as probabilities."""

FINE_BIN_OCTAVES = 25.0
"""PRR histograms bin ``g(c) = c / 2 + min(-log2(1 - c), L) / (2 L)``, L = FINE_BIN_OCTAVES, uniformly
over [0, 1]: half of the bins resolve c uniformly (2e-4 wide with 10^4 bins), half resolve each
halving of ``1 - c`` (200 per halving), so the many near-certain voxels of a scan (float32 resolves
1 - c down to 2^-24) are still ordered; c = 1 falls alone in the last bin."""

SIGMA_LOG2_RANGE = (-27.0, 27.0)
"""PRR histograms ranked by a learned uncertainty bin ``h = c / 2 + (hi - log2 sigma) / (2 (hi - lo))``
with c = 1 / (1 + sigma) and the log part clamped to [0, 1] (sigma from about 7.5e-9 to 1.3e8):
half of the resolution is uniform in c, half uniform in log2(sigma)."""

FIXED_POINT_BITS = 26
"""Confidence sums are kept exactly, as two int64 words per bin: sum floor(c 2^26) and
sum (c 2^26 - floor(c 2^26)) 2^26, i.e. c in units of 2^-52. Every float32 confidence >= 2^-29 is an
exact multiple of 2^-52 (and confidences are >= 1/C here), so the sums are exact, and being integer
sums they are identical whatever the order, batch size, chunking, worker or device. Each word
grows by < 2^26 per voxel: a bin holds 2^37 (1.4e11) voxels before int64 could overflow."""

LIKELIHOOD_BITS = 24
"""Per-voxel NLL and Brier scores are rounded to multiples of 2^-24 (6e-8) and summed as int64, so the
sums are exact and identical whatever the order, batch, chunking, process or device; the rounding
moves a mean by less than 3e-8. A per-voxel NLL is at most -log(PROBABILITY_FLOOR) = 34.5 nats
(< 2^29.2 units), so a sum holds 1.6e10 voxels before int64 could overflow."""

PROBABILITY_FLOOR = 1e-15
"""NLL clips p(label) at this value (scikit-learn's former ``log_loss`` eps), so a probability of
exactly 0 (a float32 softmax underflow) costs 34.5 nats instead of infinity."""

CLASSWISE_BITS = 23
"""Class-wise ECE bins and sums every class probability rounded to a multiple of 2^-23 (the float32
spacing just below 1: it changes a probability by at most 6e-8, and a bin's confidence sum by less
than 6e-8 per voxel), held exactly as int64."""

RANGE_EDGES_M = (20.0, 35.0)
"""ECE by range: voxels at distance d < 20 m, 20 <= d < 35 m and d >= 35 m (voxel centre from the
velodyne origin, the range DeptS uses); a fourth slot holds voxels given without a range."""

RANGE_SLOTS = 4
"""Range slots of the ECE tallies: the three ranges and one for voxels given without a range."""

RANGE_NAMES = ("0_20", "20_35", "35_inf")
"""Key parts of the range bins: ``ece_by_range_0_20_sem``, ..."""

CURVE_POINTS = 101
"""Rejected fractions 0, 0.01, ..., 1 at which the rejection curves are reported."""

VIEWS = ("geo", "sem_free", "sem_occupied")
"""Internal tallies: geometry over valid voxels; semantics over valid voxels whose ground truth is
empty and over those whose ground truth is occupied. The reported ``sem`` view is the sum of the
last two."""

REPORTED_VIEWS = ("geo", "sem", "sem_occupied")


def sigma_confidence_description() -> str:
    """How a per-voxel uncertainty sigma becomes a confidence (one line for results and docs)."""
    return "confidence = 1 / (1 + sigma): larger sigma is rejected first"
