"""Sum-only sufficient statistics of a split, and how one batch adds to them.

Every metric is a function of these tallies, and tallies of disjoint voxel sets add: that is what
makes streaming over scans, DataLoader workers and processes exact. Their size depends only on the
number of classes and bins, never on the number of voxels or scans.

Views (first axis of the ECE and PRR tallies): ``geo`` (occupancy), ``sem_free`` (semantic top-1 on
voxels whose ground truth is empty) and ``sem_occupied`` (ground truth occupied). The last axis of
size 2 counts [wrong, right] voxels.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import torch

from reliocc.classes import EMPTY, IGNORE
from reliocc.errors import ConfigError
from reliocc.metrics import validation
from reliocc.metrics.binning import confidence_fine_index, ece_bin_index, sigma_fine_index
from reliocc.metrics.definitions import FIXED_POINT_BITS, VIEWS
from reliocc.metrics.voxel_views import geometric_view, top1

CHUNK_VOXELS = 1 << 18
"""Voxels processed at once: bounds the temporaries (about 30 MB) whatever the batch and grid size."""
HALF_CHUNK_VOXELS = 1 << 17
"""Smaller chunks for float16/bfloat16 inputs, which are copied to float32 chunk by chunk."""


@dataclass(slots=True, kw_only=True)
class Tallies:
    """The sufficient statistics (all tensors on one device).

    Attributes:
        confusion: (C, C) int64 voxel counts [ground truth, prediction] over valid voxels.
        ignored: () int64 voxels labelled IGNORE.
        ece_tally: (3, M, 2) int64 [view, ECE bin, wrong/right] voxel counts.
        ece_confidence: (3, M, 2) int64 exact sum of confidences per [view, ECE bin] as two
            fixed-point words (units 2^-26 and 2^-52, see ``definitions.FIXED_POINT_BITS``).
        prr_tally: (3, K, 2) int64 [view, fine bin, wrong/right], ranked by the top-1 confidence.
        prr_sigma_tally: (3, K, 2) int64 the same ranked by the learned uncertainty (zeros if none).
        scans_with_uncertainty: () int64 scans (batch elements) given with an uncertainty.
        scans_without_uncertainty: () int64 scans given without one.
    """

    confusion: torch.Tensor
    ignored: torch.Tensor
    ece_tally: torch.Tensor
    ece_confidence: torch.Tensor
    prr_tally: torch.Tensor
    prr_sigma_tally: torch.Tensor
    scans_with_uncertainty: torch.Tensor
    scans_without_uncertainty: torch.Tensor

    @classmethod
    def zeros(cls, num_classes: int, ece_bins: int, prr_bins: int, device: torch.device | str = "cpu") -> Tallies:
        views = len(VIEWS)
        i64 = {"dtype": torch.int64, "device": device}
        return cls(
            confusion=torch.zeros(num_classes, num_classes, **i64),
            ignored=torch.zeros((), **i64),
            ece_tally=torch.zeros(views, ece_bins, 2, **i64),
            ece_confidence=torch.zeros(views, ece_bins, 2, **i64),
            prr_tally=torch.zeros(views, prr_bins, 2, **i64),
            prr_sigma_tally=torch.zeros(views, prr_bins, 2, **i64),
            scans_with_uncertainty=torch.zeros((), **i64),
            scans_without_uncertainty=torch.zeros((), **i64),
        )

    def tensors(self) -> dict[str, torch.Tensor]:
        """Name -> tensor, in a fixed order (the order processes all-reduce them in)."""
        return {f.name: getattr(self, f.name) for f in fields(self)}

    @property
    def device(self) -> torch.device:
        return self.confusion.device

    def to(self, device: torch.device | str) -> Tallies:
        return Tallies(**{name: t.to(device) for name, t in self.tensors().items()})

    def add_(self, other: Tallies) -> Tallies:
        """Add ``other`` in place (other may live on another device)."""
        for name, t in self.tensors().items():
            t.add_(getattr(other, name).to(t.device))
        return self


def _bincount_pairs(
    index: torch.Tensor,
    right: torch.Tensor,
    group: torch.Tensor | None,
    num_bins: int,
    ignore: torch.Tensor,
    weights: tuple[torch.Tensor, ...] = (),
) -> tuple[torch.Tensor, list[torch.Tensor]]:
    """Counts (G, num_bins, 2) [wrong, right] of voxels per bin, and per-bin sums (G, num_bins) of each int64 weight.

    ``index`` (n,) int32 in 0..num_bins-1 is overwritten. ``group`` (n,) bool splits the voxels into
    G = 2 groups (else G = 1). Voxels where ``ignore`` is set are shifted past the kept bins and
    dropped (an addition, which is much faster on CPU than ``masked_fill_``).
    """
    groups = 1 if group is None else 2
    kept = groups * num_bins * 2
    key = index.mul_(2).add_(right)
    if group is not None:
        key.add_(group, alpha=2 * num_bins)
    key.add_(ignore, alpha=kept)
    counts = torch.bincount(key, minlength=2 * kept)[:kept].view(groups, num_bins, 2)
    sums = []
    for weight in weights:  # integer index_add_: exact and deterministic on every device
        total = torch.zeros(2 * kept, dtype=torch.int64, device=key.device).index_add_(0, key, weight)
        sums.append(total[:kept].view(groups, num_bins, 2).sum(-1))
    return counts, sums


def _fixed_point(confidence64: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(n,) float64 confidences -> the two int64 words floor(c 2^26) and frac(c 2^26) 2^26 (exact)."""
    scaled = confidence64 * float(1 << FIXED_POINT_BITS)
    high = torch.trunc(scaled)  # = floor for c >= 0, and faster on CPU
    low = scaled.sub_(high).mul_(float(1 << FIXED_POINT_BITS)).round_()
    return high.to(torch.int64), low.to(torch.int64)


def _tally_chunk(
    probs: torch.Tensor,
    labels: torch.Tensor,
    sigma: torch.Tensor | None,
    out: Tallies,
    *,
    num_classes: int,
    tolerance: float,
    batch: int,
    offset: int,
    grid: tuple[int, ...],
) -> None:
    """Add the statistics of n voxels: probs (C, n), labels (n,), sigma (n,) or None."""
    ece_bins = out.ece_tally.shape[1]
    prr_bins = out.prr_tally.shape[1]
    if probs.dtype in (torch.float16, torch.bfloat16):
        probs = probs.to(torch.float32)
    validation.check_probability_chunk(
        probs, probs.sum(0), tolerance=tolerance, batch=batch, offset=offset, grid=grid
    )
    validation.check_label_chunk(labels, num_classes=num_classes)
    if sigma is not None:
        validation.check_uncertainty_chunk(sigma)
    labels = labels.to(torch.uint8)  # lossless once checked: 0..C-1 (C <= 255) or 255
    confidence, prediction = top1(probs)

    # Confusion matrix; IGNORE rows (label 255) land past row C-1 and are counted apart.
    key = labels.to(torch.int32).mul_(num_classes).add_(prediction)
    confusion = torch.bincount(key, minlength=(IGNORE + 1) * num_classes)
    del key
    out.confusion.add_(confusion[: num_classes * num_classes].view(num_classes, num_classes))
    out.ignored.add_(confusion[IGNORE * num_classes :].sum())

    ignore = labels == IGNORE
    gt_occupied = labels != EMPTY
    predicted_occupied, geo_confidence = geometric_view(probs[EMPTY], prediction)
    geo_right = predicted_occupied == gt_occupied
    del predicted_occupied
    sem_right = prediction == labels
    del prediction, labels

    for view, conf, right, group in (
        (slice(0, 1), geo_confidence, geo_right, None),
        (slice(1, 3), confidence, sem_right, gt_occupied),
    ):
        conf64 = conf.to(torch.float64)
        counts, (high, low) = _bincount_pairs(
            ece_bin_index(conf64, ece_bins), right, group, ece_bins, ignore, _fixed_point(conf64)
        )
        out.ece_tally[view].add_(counts)
        out.ece_confidence[view].add_(torch.stack((high, low), -1))
        del conf64
        counts, _ = _bincount_pairs(confidence_fine_index(conf, prr_bins), right, group, prr_bins, ignore)
        out.prr_tally[view].add_(counts)
    if sigma is not None:
        index = sigma_fine_index(sigma, prr_bins)
        counts, _ = _bincount_pairs(index.clone(), geo_right, None, prr_bins, ignore)
        out.prr_sigma_tally[0:1].add_(counts)
        counts, _ = _bincount_pairs(index, sem_right, gt_occupied, prr_bins, ignore)
        out.prr_sigma_tally[1:3].add_(counts)


def tally_batch(
    probs: torch.Tensor,
    labels: torch.Tensor,
    uncertainty: torch.Tensor | None,
    out: Tallies,
    *,
    tolerance: float,
    chunk_voxels: int = CHUNK_VOXELS,
) -> None:
    """Validate one batch and add its statistics to ``out`` (on out's device).

    Args:
        probs: (B, C, X, Y, Z) probabilities summing to 1 over C (within ``tolerance``).
        labels: (B, X, Y, Z) integer, 0..C-1 or 255 = ignore.
        uncertainty: None or (B, X, Y, Z) / (B, 1, X, Y, Z) sigma > 0.
    """
    num_classes = out.confusion.shape[0]
    if num_classes > IGNORE:
        raise ConfigError(f"num_classes must be at most {IGNORE} (label {IGNORE} means ignore); got {num_classes}")
    sigma = validation.check_shapes(probs, labels, uncertainty, num_classes)
    batch, grid = probs.shape[0], tuple(probs.shape[2:])
    n = math.prod(grid)
    flat_probs = probs.reshape(batch, num_classes, n)
    flat_labels = labels.reshape(batch, n)
    flat_sigma = None if sigma is None else sigma.reshape(batch, n)
    if probs.dtype in (torch.float16, torch.bfloat16):
        chunk_voxels = min(chunk_voxels, HALF_CHUNK_VOXELS)
    staged = Tallies.zeros(num_classes, out.ece_tally.shape[1], out.prr_tally.shape[1], device=probs.device)
    for b in range(batch):
        for start in range(0, n, chunk_voxels):
            stop = min(start + chunk_voxels, n)
            _tally_chunk(
                flat_probs[b, :, start:stop],
                flat_labels[b, start:stop],
                None if flat_sigma is None else flat_sigma[b, start:stop],
                staged,
                num_classes=num_classes,
                tolerance=tolerance,
                batch=b,
                offset=start,
                grid=grid,
            )
    if sigma is None:
        staged.scans_without_uncertainty.add_(batch)
    else:
        staged.scans_with_uncertainty.add_(batch)
    out.add_(staged)  # only a batch that passed every check is counted
