"""Class-wise calibration tallies: every class probability p_c of every voxel, binned against 1[label == c].

Kull et al. (2019) class-wise ECE bins, for each class c, the probability p_c of all voxels (not only
the top-1) into the M equal-width ECE bins, (lo, hi] edges, and compares the mean p_c of a bin with
the fraction of its voxels labelled c. Kept per (group, class, bin): the voxel count, how many are
labelled c, and the sum of p_c; groups are the valid voxels whose ground truth is empty and those
whose ground truth is occupied (the ``sem`` view is their sum, ``sem_occupied`` the second).

Probabilities are rounded to k = round(p 2^23) (``definitions.CLASSWISE_BITS``) and every sum is an
int64 sum of k: exact, so the order of voxels, chunks and scans never changes a bit. Bin m holds
m / M < k 2^-23 <= (m + 1) / M, k = 0 in bin 0.

Cost: bin 0 (p_c <= 1 / M) holds almost every entry, so it is never visited entry by entry: its
count, label count and sum are the totals minus those of bins 1..M-1 (exact integer row sums of k
over the C x n probabilities). Entries above 1 / M are at most M - 1 per voxel: the top-1 of each
voxel (known from ``voxel_views.top1``) is binned per voxel, and the others (none for most voxels
of a trained model: when fewer than half of the voxels have one, only those voxels' columns are
searched) are gathered and binned one by one.
"""

from __future__ import annotations

import numpy as np
import torch

from reliocc.metrics.definitions import CLASSWISE_BITS

_ONE_BITS = 0x3F800000  # float32 bits of 1.0
_ROW_BLOCK = 128  # int32 partial sums of 128 values <= 2^23 stay below 2^31
_UNIT = 1 << CLASSWISE_BITS
TORCH_ENTRIES = False
"""Use the torch path for the entries above 1 / M on the CPU too (tests compare the two paths)."""


class Workspace:
    """Reusable dense buffers of one ``tally_batch`` call (chunks of equal width share them)."""

    def __init__(self) -> None:
        self._buffers: dict[str, torch.Tensor] = {}

    def get(self, name: str, shape: tuple[int, ...], dtype: torch.dtype, device: torch.device) -> torch.Tensor:
        buffer = self._buffers.get(name)
        if buffer is None or tuple(buffer.shape) != shape or buffer.dtype != dtype or buffer.device != device:
            buffer = self._buffers[name] = torch.empty(shape, dtype=dtype, device=device)
        return buffer


def rounded(values: torch.Tensor) -> torch.Tensor:
    """Probabilities in [0, 1] (float32) -> int32 k = round(p 2^23) (half to even), a new tensor."""
    return torch.add(values, 1.0).view(torch.int32).sub_(_ONE_BITS)


def _rounded_probabilities(probs: torch.Tensor, valid: torch.Tensor | None, work: Workspace) -> torch.Tensor:
    """(C, n) float32 probabilities -> (C, n) int32 k = round(p 2^23), 0 where ``valid`` (n,) is False.

    k is the bit pattern of 1 + p (whose spacing on [1, 2) is 2^-23) minus that of 1: for 0 <= p <= 1
    the addition rounds p to the nearest multiple of 2^-23, exactly. One fused pass and one integer pass.
    """
    shifted = work.get("shifted", tuple(probs.shape), torch.float32, probs.device)
    if valid is None:
        torch.add(probs, 1.0, out=shifted)
    else:
        ones = work.get("ones", (1, probs.shape[1]), torch.float32, probs.device).fill_(1.0)
        torch.addcmul(ones, probs, valid.to(torch.float32)[None], out=shifted)
    return shifted.view(torch.int32).sub_(_ONE_BITS)


def row_sums(k: torch.Tensor) -> torch.Tensor:
    """(C, n) int32 values in [0, 2^23] -> (C,) int64 exact row sums (int32 blocks, then int64)."""
    n = k.shape[1]
    whole = n - n % _ROW_BLOCK
    total = torch.zeros(k.shape[0], dtype=torch.int64, device=k.device)
    if whole:
        blocks = k[:, :whole].reshape(k.shape[0], whole // _ROW_BLOCK, _ROW_BLOCK).sum(-1, dtype=torch.int32)
        total += blocks.sum(1, dtype=torch.int64)
    if whole < n:
        total += k[:, whole:].sum(1, dtype=torch.int64)
    return total


def _entries_numpy(
    above: torch.Tensor, k: torch.Tensor, labels: torch.Tensor, group: torch.Tensor, num_bins: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """Counts and sums (2 C M 2,) int64 by key ((group C + class) M + bin) 2 + labelled of the entries set in
    ``above`` (C, n): numpy on the CPU (about twice as fast as the same steps in torch there)."""
    num_classes, n = above.shape
    flat = np.flatnonzero(above.numpy())
    if n & (n - 1) == 0:  # a power of two: shifts instead of a division
        cls, voxel = flat >> (n.bit_length() - 1), flat & (n - 1)
    else:
        cls, voxel = np.divmod(flat, n)
    value = k.numpy().reshape(-1)[flat].astype(np.int64)
    base = (group.numpy() * (num_classes * num_bins * 2))[voxel]
    hit = labels.numpy()[voxel] == cls
    bins = ((value * num_bins + (_UNIT - 1)) >> CLASSWISE_BITS) - 1
    key = base + cls * (num_bins * 2) + bins * 2 + hit
    size = 2 * num_classes * num_bins * 2
    counts = np.bincount(key, minlength=size)
    sums = np.bincount(key, weights=value, minlength=size)  # integers below 2^53: exact
    return torch.from_numpy(counts), torch.from_numpy(sums.astype(np.int64))


def _entries_torch(
    above: torch.Tensor, k: torch.Tensor, labels: torch.Tensor, group: torch.Tensor, num_bins: int
) -> tuple[torch.Tensor, torch.Tensor]:
    """``_entries_numpy`` in torch, for any device."""
    num_classes, n = above.shape
    flat = torch.nonzero(above.view(-1))[:, 0]
    cls = torch.div(flat, n, rounding_mode="floor")
    voxel = flat - cls * n
    value = k.view(-1)[flat].to(torch.int64)
    hit = (labels[voxel].to(torch.int64) == cls).to(torch.int64)
    key = ((group[voxel] * num_classes + cls) * num_bins + _bins(value, num_bins)) * 2 + hit
    size = 2 * num_classes * num_bins * 2
    counts = torch.bincount(key, minlength=size)
    sums = torch.zeros(size, dtype=torch.int64, device=k.device).index_add_(0, key, value)
    return counts, sums


def _bins(k: torch.Tensor, num_bins: int) -> torch.Tensor:
    """int64 k -> bin ceil(k M / 2^23) - 1, clamped at 0 (k = 0 in bin 0)."""
    return (k * num_bins + (_UNIT - 1)).bitwise_right_shift_(CLASSWISE_BITS).sub_(1).clamp_(min=0)


def classwise_tallies(
    probs: torch.Tensor,
    labels: torch.Tensor,
    prediction: torch.Tensor,
    group: torch.Tensor,
    label_counts: torch.Tensor,
    num_bins: int,
    work: Workspace,
) -> tuple[torch.Tensor, torch.Tensor]:
    """Class-wise tallies of one chunk.

    Args:
        probs: (C, n) float probabilities (float32 or float64).
        labels: (n,) uint8 labels (255 = ignore).
        prediction: (n,) uint8 top-1 class (the first maximum).
        group: (n,) int64: 0 = ground truth empty, 1 = occupied, 2 = ignored.
        label_counts: (2, C) int64 valid voxels per group labelled c.
        num_bins: M.
    Returns:
        counts (2, C, M, 2) int64 [group, class, bin, (not labelled c, labelled c)] and
        sums (2, C, M) int64 sums of k = round(p_c 2^23).
    """
    num_classes, n = probs.shape
    device = probs.device
    probs32 = probs if probs.dtype == torch.float32 else probs.float()
    ignored = group == 2
    k = _rounded_probabilities(probs32, ~ignored if bool(ignored.any()) else None, work)
    totals_valid = row_sums(k)
    masked = work.get("masked", tuple(k.shape), torch.int32, device)
    totals_occupied = row_sums(torch.mul(k, (group == 1).to(torch.int32), out=masked))
    totals = torch.stack((totals_valid - totals_occupied, totals_occupied))  # (2, C)

    size = 2 * num_classes * num_bins * 2
    # Top-1 entries, one per voxel (ignored voxels dropped past the kept keys).
    pred = prediction.to(torch.int64)
    top = k.view(-1).index_select(0, torch.arange(n, device=device).add_(pred, alpha=n)).to(torch.int64)
    hit = (labels == prediction).to(torch.int64)
    key = ((group * num_classes + pred) * num_bins + _bins(top, num_bins)) * 2 + hit
    counts = torch.bincount(key, minlength=size + 2 * num_classes * num_bins * 2)[:size]
    sums = torch.zeros(2 * size, dtype=torch.int64, device=device).index_add_(0, key, top)[:size]

    # Other entries above 1 / M (k M > 2^23), gathered one by one.
    k.scatter_(0, pred[None], 0)
    threshold = _UNIT // num_bins
    entries = _entries_numpy if device.type == "cpu" and not TORCH_ENTRIES else _entries_torch
    second = k.amax(0) > threshold  # voxels with another entry above 1 / M (few for a trained model)
    if 2 * int(second.sum()) <= n:
        voxels = torch.nonzero(second)[:, 0]
        labels, group = labels[voxels], group[voxels]
        if device.type == "cpu":  # numpy's column take is several times faster than torch's index here
            k = torch.from_numpy(np.take(k.numpy(), voxels.numpy(), axis=1))
        else:
            k = k.index_select(1, voxels)
    above = work.get("above", tuple(k.shape), torch.bool, device)
    torch.gt(k, threshold, out=above)
    more_counts, more_sums = entries(above, k, labels, group, num_bins)
    counts += more_counts
    sums += more_sums
    counts = counts.view(2, num_classes, num_bins, 2).clone()
    sums = sums.view(2, num_classes, num_bins, 2).sum(-1)

    # Bin 0 is the rest: totals per group minus bins 1..M-1.
    above_counts = counts[:, :, 1:].sum(2)  # (2, C, 2)
    group_counts = label_counts.sum(1)  # (2,)
    counts[:, :, 0, 1] = label_counts - above_counts[..., 1]
    counts[:, :, 0, 0] = group_counts[:, None] - label_counts - above_counts[..., 0]
    sums[:, :, 0] = totals - sums[:, :, 1:].sum(-1)
    return counts, sums
