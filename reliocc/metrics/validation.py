"""Checks of metric inputs, each failing with one ``MetricInputError`` line that names the problem.

The checks are cheap reductions (no full-size temporaries): the per-voxel sum of probabilities
catches NaN and inf in any class, since they propagate into it, and the global minimum catches
negative values.
"""

from __future__ import annotations

import torch

from reliocc.classes import IGNORE
from reliocc.errors import MetricInputError

_INTEGER_DTYPES = (torch.uint8, torch.int8, torch.int16, torch.int32, torch.int64)


def check_shapes(
    probs: torch.Tensor, labels: torch.Tensor, uncertainty: torch.Tensor | None, num_classes: int
) -> torch.Tensor | None:
    """Validate shapes and dtypes; return ``uncertainty`` as (B, X, Y, Z) (a (B, 1, X, Y, Z) one is squeezed).

    Args:
        probs: (B, C, X, Y, Z) floating probabilities, C == num_classes.
        labels: (B, X, Y, Z) integer class ids, 255 = ignore.
        uncertainty: None, (B, X, Y, Z) or (B, 1, X, Y, Z) floating sigma > 0.
    """
    if not isinstance(probs, torch.Tensor) or not isinstance(labels, torch.Tensor):
        raise MetricInputError(
            f"probs and labels must be torch tensors; got {type(probs).__name__} and {type(labels).__name__}"
        )
    if probs.ndim != 5:
        raise MetricInputError(f"probs must have shape (B, C, X, Y, Z); got {tuple(probs.shape)}")
    if probs.shape[1] != num_classes:
        raise MetricInputError(f"probs has {probs.shape[1]} classes in dim 1; expected num_classes={num_classes}")
    if not probs.is_floating_point():
        raise MetricInputError(f"probs must be floating point; got {probs.dtype}")
    expected = (probs.shape[0], *probs.shape[2:])
    if tuple(labels.shape) != expected:
        raise MetricInputError(
            f"labels shape {tuple(labels.shape)} does not match probs {tuple(probs.shape)}: expected {expected}"
        )
    if labels.dtype not in _INTEGER_DTYPES:
        raise MetricInputError(f"labels must be an integer tensor (0..C-1, {IGNORE} = ignore); got {labels.dtype}")
    if labels.device != probs.device:
        raise MetricInputError(f"labels are on {labels.device} but probs on {probs.device}")
    if uncertainty is None:
        return None
    if not isinstance(uncertainty, torch.Tensor):
        raise MetricInputError(f"uncertainty must be a torch tensor or None; got {type(uncertainty).__name__}")
    if uncertainty.ndim == 5 and uncertainty.shape[1] == 1:
        uncertainty = uncertainty[:, 0]
    if tuple(uncertainty.shape) != expected:
        raise MetricInputError(
            f"uncertainty shape {tuple(uncertainty.shape)} does not match labels: expected {expected} or "
            f"{(expected[0], 1, *expected[1:])}"
        )
    if not uncertainty.is_floating_point():
        raise MetricInputError(f"uncertainty must be floating point; got {uncertainty.dtype}")
    if uncertainty.device != probs.device:
        raise MetricInputError(f"uncertainty is on {uncertainty.device} but probs on {probs.device}")
    return uncertainty


def check_range(
    voxel_range: torch.Tensor | None, batch: int, grid: tuple[int, ...], device: torch.device
) -> torch.Tensor | None:
    """Validate the per-voxel distance (metres); return it as (1, X, Y, Z) or (B, X, Y, Z).

    Args:
        voxel_range: None, (X, Y, Z) shared by every scan of the batch, or (B, X, Y, Z); floating,
            finite and >= 0, on the probabilities' device.
    """
    if voxel_range is None:
        return None
    if not isinstance(voxel_range, torch.Tensor) or not voxel_range.is_floating_point():
        raise MetricInputError(f"voxel_range must be a floating-point torch tensor or None; got "
                               f"{getattr(voxel_range, 'dtype', type(voxel_range).__name__)}")
    shape = tuple(voxel_range.shape)
    if shape == tuple(grid):
        voxel_range = voxel_range.unsqueeze(0)
    elif shape != (batch, *grid):
        raise MetricInputError(f"voxel_range shape {shape} does not match the grid: expected {tuple(grid)} or {(batch, *grid)}")
    if voxel_range.device != device:
        raise MetricInputError(f"voxel_range is on {voxel_range.device} but probs on {device}")
    ok = torch.isfinite(voxel_range) & (voxel_range >= 0)
    if not bool(ok.all()):
        bad = voxel_range[~ok]
        raise MetricInputError(f"voxel_range: {bad.numel()} values that are not finite and >= 0 (e.g. {bad[:3].tolist()})")
    return voxel_range


def _where(flat_index: int, batch: int, grid: tuple[int, ...]) -> str:
    voxel = tuple(int(i) for i in torch.unravel_index(torch.tensor(flat_index), grid))
    return f"batch {batch}, voxel {voxel}"


def check_probability_chunk(
    probs: torch.Tensor, sums: torch.Tensor, *, tolerance: float, batch: int, offset: int, grid: tuple[int, ...]
) -> None:
    """Check one chunk of probabilities (C, n) given its per-voxel class sums (n,).

    Args:
        offset: flat voxel index of the chunk's first voxel in its scan (for the message).
        grid: (X, Y, Z) of the scan.
    """
    finite = torch.isfinite(sums)
    if not bool(finite.all()):
        bad = torch.nonzero(~torch.isfinite(probs))
        if bad.numel():
            cls, col = int(bad[0, 0]), int(bad[0, 1])
            value = float(probs[cls, col])
            raise MetricInputError(
                f"probs: {bad.shape[0]} NaN or infinite values in this chunk; first {value} at "
                f"{_where(offset + col, batch, grid)}, class {cls}"
            )
        col = int(torch.nonzero(~finite)[0, 0])
        raise MetricInputError(f"probs: values too large (their sum overflows) at {_where(offset + col, batch, grid)}")
    low = probs.amin()
    if bool(low < 0):
        col = int(torch.nonzero((probs < 0).any(0))[0, 0])
        raise MetricInputError(
            f"probs: negative probability {float(low):.3g} at {_where(offset + col, batch, grid)}; "
            "pass logits through probabilities_from_logits() or update_logits()"
        )
    off = (sums - 1).abs_() > tolerance
    if bool(off.any()):
        cols = torch.nonzero(off)[:, 0]
        col = int(cols[0])
        raise MetricInputError(
            f"probs: {cols.numel()} voxels whose class probabilities do not sum to 1 within {tolerance:g} "
            f"(first at {_where(offset + col, batch, grid)}: sum {float(sums[col]):.6g}); "
            "pass logits through probabilities_from_logits() or update_logits()"
        )


def check_label_chunk(labels: torch.Tensor, *, num_classes: int) -> None:
    """Labels (n,) must lie in 0..num_classes-1 or be ``IGNORE``."""
    bad = (labels != IGNORE) & ((labels < 0) | (labels >= num_classes))
    if bool(bad.any()):
        values = torch.unique(labels[bad])[:5].tolist()
        raise MetricInputError(
            f"labels: {int(bad.sum())} values outside 0..{num_classes - 1} and {IGNORE} (e.g. {values})"
        )


def check_uncertainty_chunk(sigma: torch.Tensor) -> None:
    """Uncertainty (n,) must be finite and > 0."""
    ok = torch.isfinite(sigma) & (sigma > 0)
    if not bool(ok.all()):
        bad = sigma[~ok]
        raise MetricInputError(
            f"uncertainty: {bad.numel()} values that are not finite and > 0 (e.g. {bad[:3].tolist()})"
        )


def probabilities_from_logits(logits: torch.Tensor, dim: int = 1) -> torch.Tensor:
    """Softmax over ``dim`` in float32 (or float64 for float64 logits), rejecting NaN/inf logits.

    Args:
        logits: (B, C, X, Y, Z) unnormalised scores.
    Returns:
        probabilities of the same shape.
    """
    if not isinstance(logits, torch.Tensor) or not logits.is_floating_point():
        raise MetricInputError(f"logits must be a floating-point torch tensor; got {getattr(logits, 'dtype', type(logits))}")
    # A NaN or an infinity anywhere in a voxel's logits makes its class sum non-finite (cheap check);
    # only then is the exact per-value test run, so huge finite logits that overflow the sum pass.
    if not bool(torch.isfinite(logits.sum(dim)).all()):
        bad = int((~torch.isfinite(logits)).sum())
        if bad:
            raise MetricInputError(f"logits: {bad} NaN or infinite values")
    dtype = torch.float64 if logits.dtype == torch.float64 else torch.float32
    return torch.softmax(logits.to(dtype), dim=dim)
