"""Sum-only sufficient statistics of a split, and how one batch adds to them.

Every metric is a function of these tallies, and tallies of disjoint voxel sets add: that is what
makes streaming over scans, DataLoader workers and processes exact. Their size depends only on the
number of classes and bins, never on the number of voxels or scans.

Views (first axis of the ECE, PRR, NLL and Brier tallies): ``geo`` (occupancy), ``sem_free``
(semantic top-1 on voxels whose ground truth is empty) and ``sem_occupied`` (ground truth
occupied). The last axis of size 2 counts [wrong, right] voxels. Every tally is an integer sum of
per-voxel integers (counts, fixed-point confidences, rounded scores), so the result is the same
whatever the order of voxels, chunks, batches, workers, processes or devices.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields

import torch

from reliocc.classes import EMPTY, IGNORE
from reliocc.errors import ConfigError
from reliocc.metrics import validation
from reliocc.metrics.binning import confidence_fine_index, ece_bin_index, sigma_fine_index
from reliocc.metrics.classwise import Workspace, classwise_tallies
from reliocc.metrics.definitions import (
    FIXED_POINT_BITS,
    LIKELIHOOD_BITS,
    PROBABILITY_FLOOR,
    RANGE_EDGES_M,
    RANGE_SLOTS,
    VIEWS,
)
from reliocc.metrics.voxel_views import geometric_view, top1

CHUNK_VOXELS = 1 << 16
"""Voxels processed at once: bounds the temporaries (about 12 MB with C = 20) whatever the batch and grid
size; a chunk's dense buffers then stay in the CPU cache across the passes (2.5 times faster than 2^18)."""
HALF_CHUNK_VOXELS = 1 << 16
"""Smaller chunks for float16/bfloat16 inputs, which are copied to float32 chunk by chunk."""


@dataclass(slots=True, kw_only=True)
class Tallies:
    """The sufficient statistics (all tensors on one device). V = 3 views, D = 4 range slots.

    Attributes:
        confusion: (C, C) int64 voxel counts [ground truth, prediction] over valid voxels.
        ignored: () int64 voxels labelled IGNORE.
        ece_tally: (V, D, M, 2) int64 [view, range slot, ECE bin, wrong/right] voxel counts; range
            slots 0-20 m, 20-35 m, >= 35 m and "no range given" (``definitions.RANGE_EDGES_M``).
        ece_confidence: (V, D, M, 2) int64 exact sum of confidences per [view, range slot, ECE bin]
            as two fixed-point words (units 2^-26 and 2^-52, see ``definitions.FIXED_POINT_BITS``).
        prr_tally: (V, K, 2) int64 [view, fine bin, wrong/right], ranked by the top-1 confidence.
        prr_sigma_tally: (V, K, 2) int64 the same ranked by the learned uncertainty (zeros if none).
        nll_sum: (V,) int64 sum of round(-log max(p_true, floor) 2^24) per view.
        brier_sum: (V,) int64 sum of round(Brier score 2^24) per view.
        classwise_tally: (2, C, M, 2) int64 [gt empty / occupied, class c, bin of p_c, (label != c,
            label == c)] voxel counts (``reliocc.metrics.classwise``).
        classwise_confidence: (2, C, M) int64 sum of round(p_c 2^23) per [group, class, bin].
        scans_with_uncertainty: () int64 scans (batch elements) given with an uncertainty.
        scans_without_uncertainty: () int64 scans given without one.
    """

    confusion: torch.Tensor
    ignored: torch.Tensor
    ece_tally: torch.Tensor
    ece_confidence: torch.Tensor
    prr_tally: torch.Tensor
    prr_sigma_tally: torch.Tensor
    nll_sum: torch.Tensor
    brier_sum: torch.Tensor
    classwise_tally: torch.Tensor
    classwise_confidence: torch.Tensor
    scans_with_uncertainty: torch.Tensor
    scans_without_uncertainty: torch.Tensor

    @classmethod
    def zeros(cls, num_classes: int, ece_bins: int, prr_bins: int, device: torch.device | str = "cpu") -> Tallies:
        views, slots = len(VIEWS), RANGE_SLOTS
        i64 = {"dtype": torch.int64, "device": device}
        return cls(
            confusion=torch.zeros(num_classes, num_classes, **i64),
            ignored=torch.zeros((), **i64),
            ece_tally=torch.zeros(views, slots, ece_bins, 2, **i64),
            ece_confidence=torch.zeros(views, slots, ece_bins, 2, **i64),
            prr_tally=torch.zeros(views, prr_bins, 2, **i64),
            prr_sigma_tally=torch.zeros(views, prr_bins, 2, **i64),
            nll_sum=torch.zeros(views, **i64),
            brier_sum=torch.zeros(views, **i64),
            classwise_tally=torch.zeros(2, num_classes, ece_bins, 2, **i64),
            classwise_confidence=torch.zeros(2, num_classes, ece_bins, **i64),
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
    groups: int,
    num_bins: int,
    ignore: torch.Tensor,
    weights: tuple[torch.Tensor, ...] = (),
) -> tuple[torch.Tensor, list[torch.Tensor]]:
    """Counts (G, num_bins, 2) [wrong, right] of voxels per bin, and per-bin sums (G, num_bins) of each int64 weight.

    ``index`` (n,) int32 in 0..num_bins-1 is overwritten. ``group`` (n,) integer in 0..G-1 splits
    the voxels into G = ``groups`` groups (None: one group). Voxels where ``ignore`` is set are
    shifted past the kept bins and dropped (an addition, which is much faster on CPU than
    ``masked_fill_``).
    """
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
    """(n,) float64 confidences in [0, 1] -> the two int64 words floor(c 2^26) and frac(c 2^26) 2^26.

    u = round(c 2^52) is exact for float32 confidences >= 2^-29 (multiples of 2^-52) and below 2^53,
    so the words are its top and bottom 26 bits."""
    units = torch.mul(confidence64, float(1 << (2 * FIXED_POINT_BITS))).round_().to(torch.int64)
    return units >> FIXED_POINT_BITS, units.bitwise_and_((1 << FIXED_POINT_BITS) - 1)


def pick_rows(values: torch.Tensor, rows: torch.Tensor) -> torch.Tensor:
    """values[rows[i], i] of a (C, n) tensor whose rows are contiguous (a column slice of a row-major
    matrix), (n,) int64 rows -> (n,). An ``index_select`` on the flat storage: several times faster on
    CPU than ``gather`` along dim 0."""
    num_rows, n = values.shape
    if values.stride(1) != 1:
        return values.gather(0, rows[None])[0]
    row_stride = values.stride(0) if num_rows > 1 else n
    flat = values.as_strided(((num_rows - 1) * row_stride + n,), (1,))
    positions = torch.arange(n, device=values.device).add_(rows, alpha=row_stride)
    return flat.index_select(0, positions)


def _likelihood_scores(
    probs: torch.Tensor, label_index: torch.Tensor, gt_occupied: torch.Tensor, work: Workspace
) -> torch.Tensor:
    """(4, n) float64 per-voxel scores: semantic NLL and Brier score, geometric NLL and Brier score.

    Semantic over the C classes: -log max(p_y, floor) and sum_c (p_c - 1[c = y])^2 = sum_c p_c^2 -
    2 p_y + 1. Geometric over {empty, occupied} with p_occ = 1 - p_empty: -log max(p of the true
    side, floor) and 2 (p of the wrong side)^2. Everything is elementwise (the squares summed over the
    classes in class order, one rounding per operation), so a voxel's scores do not depend on the
    chunking; they are returned in float64 for the exact sums.
    """
    scores = torch.empty(4, probs.shape[1], dtype=torch.float64, device=probs.device)
    p_label = pick_rows(probs, label_index)
    scores[0].copy_(torch.clamp_min(p_label, PROBABILITY_FLOOR).log_().neg_())
    squares = torch.mul(probs, probs, out=work.get("squares", tuple(probs.shape), probs.dtype, probs.device))
    brier = squares[0].clone()
    for cls in range(1, probs.shape[0]):  # elementwise, in class order: the same bits whatever the chunking
        brier.add_(squares[cls])
    scores[1].copy_(brier.sub_(p_label, alpha=2.0).add_(1.0).clamp_min_(0.0))
    p_empty = probs[EMPTY]
    occupied = gt_occupied.to(probs.dtype)
    # |1[occupied] - p_empty| is 1 - p_empty (occupied) or p_empty (empty), exactly as the branches
    scores[2].copy_(torch.sub(occupied, p_empty).abs_().clamp_min_(PROBABILITY_FLOOR).log_().neg_())
    wrong = torch.rsub(occupied, 1.0).sub_(p_empty).abs_()
    scores[3].copy_(wrong.mul_(wrong).mul_(2.0))
    return scores


def _sums_by_view(scores: torch.Tensor, group: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
    """(4, n) scores (``_likelihood_scores``) -> the (3,) int64 NLL and Brier sums of round(x 2^24) over
    the views (geo, sem_free, sem_occupied); ``group`` is 0 (gt empty), 1 (gt occupied) or 2 (ignored).

    The rounded scores are integers below 2^30 and a chunk's sums stay below 2^53, so the float64
    product with the 0/1 group indicators is exact whatever the order of its additions."""
    units = torch.mul(scores, float(1 << LIKELIHOOD_BITS)).round_()
    indicators = torch.stack((group == 0, group == 1), 1).to(torch.float64)
    sums = (units @ indicators).to(torch.int64)  # (4, 2)
    nll = torch.stack((sums[2].sum(), sums[0, 0], sums[0, 1]))
    brier = torch.stack((sums[3].sum(), sums[1, 0], sums[1, 1]))
    return nll, brier


def _tally_chunk(
    probs: torch.Tensor,
    labels: torch.Tensor,
    sigma: torch.Tensor | None,
    slot: torch.Tensor | None,
    out: Tallies,
    work: Workspace,
    *,
    num_classes: int,
    tolerance: float,
    batch: int,
    offset: int,
    grid: tuple[int, ...],
) -> None:
    """Add the statistics of n voxels: probs (C, n), labels (n,), sigma (n,) or None, range slot (n,) or None."""
    ece_bins = out.ece_tally.shape[2]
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
    chunk_confusion = confusion[: num_classes * num_classes].view(num_classes, num_classes)
    out.confusion.add_(chunk_confusion)
    out.ignored.add_(confusion[IGNORE * num_classes :].sum())

    ignore = labels == IGNORE
    gt_occupied = labels != EMPTY
    group = gt_occupied.to(torch.int64).add_(ignore)  # 0 gt empty, 1 gt occupied, 2 ignored
    predicted_occupied, geo_confidence = geometric_view(probs[EMPTY], prediction)
    geo_right = predicted_occupied == gt_occupied
    del predicted_occupied
    sem_right = prediction == labels
    label_index = torch.where(ignore, torch.zeros_like(labels), labels).to(torch.int64)

    no_range = slot is None
    ece_group = torch.full_like(labels, RANGE_SLOTS - 1) if no_range else slot
    for view, conf, right, occupied in (
        (slice(0, 1), geo_confidence, geo_right, None),
        (slice(1, 3), confidence, sem_right, gt_occupied),
    ):
        conf64 = conf.to(torch.float64)
        high, low = _fixed_point(conf64)
        slots = ece_group if occupied is None else torch.add(ece_group, occupied, alpha=RANGE_SLOTS)
        counts, (high_sums, low_sums) = _bincount_pairs(
            ece_bin_index(conf64, ece_bins), right, slots, RANGE_SLOTS * (1 if occupied is None else 2),
            ece_bins, ignore, (high, low),
        )
        out.ece_tally[view].add_(counts.view(-1, RANGE_SLOTS, ece_bins, 2))
        out.ece_confidence[view].add_(torch.stack((high_sums, low_sums), -1).view(-1, RANGE_SLOTS, ece_bins, 2))
        del conf64, high, low
        counts, _ = _bincount_pairs(
            confidence_fine_index(conf, prr_bins), right, occupied, 1 if occupied is None else 2, prr_bins, ignore
        )
        out.prr_tally[view].add_(counts)
    if sigma is not None:
        index = sigma_fine_index(sigma, prr_bins)
        counts, _ = _bincount_pairs(index.clone(), geo_right, None, 1, prr_bins, ignore)
        out.prr_sigma_tally[0:1].add_(counts)
        counts, _ = _bincount_pairs(index, sem_right, gt_occupied, 2, prr_bins, ignore)
        out.prr_sigma_tally[1:3].add_(counts)
    del geo_right, sem_right, geo_confidence, confidence

    nll, brier = _sums_by_view(_likelihood_scores(probs, label_index, gt_occupied, work), group)
    out.nll_sum.add_(nll)
    out.brier_sum.add_(brier)

    support = chunk_confusion.sum(1)  # valid voxels per label
    label_counts = torch.zeros(2, num_classes, dtype=torch.int64, device=probs.device)
    label_counts[0, EMPTY] = support[EMPTY]
    label_counts[1, 1:] = support[1:]
    counts, sums = classwise_tallies(probs, labels, prediction, group, label_counts, ece_bins, work)
    out.classwise_tally.add_(counts)
    out.classwise_confidence.add_(sums)


def range_slots(voxel_range: torch.Tensor) -> torch.Tensor:
    """Voxel distances (metres, finite, >= 0) -> uint8 range slot 0 (< 20 m), 1 (< 35 m) or 2."""
    near, far = RANGE_EDGES_M
    return (voxel_range >= near).to(torch.uint8).add_(voxel_range >= far)


def tally_batch(
    probs: torch.Tensor,
    labels: torch.Tensor,
    uncertainty: torch.Tensor | None,
    out: Tallies,
    *,
    tolerance: float,
    chunk_voxels: int = CHUNK_VOXELS,
    voxel_range: torch.Tensor | None = None,
) -> None:
    """Validate one batch and add its statistics to ``out`` (on out's device).

    Args:
        probs: (B, C, X, Y, Z) probabilities summing to 1 over C (within ``tolerance``).
        labels: (B, X, Y, Z) integer, 0..C-1 or 255 = ignore.
        uncertainty: None or (B, X, Y, Z) / (B, 1, X, Y, Z) sigma > 0.
        voxel_range: None or the distance in metres of each voxel, (X, Y, Z) (shared by the batch)
            or (B, X, Y, Z); it splits the ECE tallies into range slots (``ece_by_range_*``).
    """
    num_classes = out.confusion.shape[0]
    if num_classes > IGNORE:
        raise ConfigError(f"num_classes must be at most {IGNORE} (label {IGNORE} means ignore); got {num_classes}")
    sigma = validation.check_shapes(probs, labels, uncertainty, num_classes)
    batch, grid = probs.shape[0], tuple(probs.shape[2:])
    distance = validation.check_range(voxel_range, batch, grid, probs.device)
    n = math.prod(grid)
    flat_probs = probs.reshape(batch, num_classes, n)
    flat_labels = labels.reshape(batch, n)
    flat_sigma = None if sigma is None else sigma.reshape(batch, n)
    flat_slots = None if distance is None else range_slots(distance).reshape(distance.shape[0], n)
    if probs.dtype in (torch.float16, torch.bfloat16):
        chunk_voxels = min(chunk_voxels, HALF_CHUNK_VOXELS)
    staged = Tallies.zeros(num_classes, out.ece_tally.shape[2], out.prr_tally.shape[1], device=probs.device)
    work = Workspace()
    for b in range(batch):
        for start in range(0, n, chunk_voxels):
            stop = min(start + chunk_voxels, n)
            _tally_chunk(
                flat_probs[b, :, start:stop],
                flat_labels[b, start:stop],
                None if flat_sigma is None else flat_sigma[b, start:stop],
                None if flat_slots is None else flat_slots[b if flat_slots.shape[0] > 1 else 0, start:stop],
                staged,
                work,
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
