"""Top views of voxel grids: reduce each (x, y) column over z, for error and uncertainty maps.

Reductions (documented in ``docs/report.md``), over the valid voxels of a column (label != 255):

- error: 1 when any valid voxel of the column is predicted wrong (argmax != label), else 0;
- uncertainty: the maximum over the column (of 1 - confidence, or of sigma);
- ground truth: the class of the highest non-empty valid voxel (what is seen from above), 0 if none;

each NaN (or -1 for classes) where the column has no valid voxel. ``max`` pairs with ``any``: a
column is uncertain when some voxel in it is, and wrong when some voxel in it is.
Arrays are (X, Y, Z), x forward, y left, z up; results are (X, Y).
"""

from __future__ import annotations

import numpy as np

from reliocc.classes import EMPTY, IGNORE


def column_error(labels: np.ndarray, pred: np.ndarray) -> np.ndarray:
    """(X, Y) float32: 1 where a valid voxel of the column is wrong, 0 where none is, NaN if no valid voxel."""
    valid = labels != IGNORE
    wrong = (pred != labels) & valid
    out = wrong.any(axis=-1).astype(np.float32)
    out[~valid.any(axis=-1)] = np.nan
    return out


def column_max(values: np.ndarray, labels: np.ndarray) -> np.ndarray:
    """(X, Y) float32: max of ``values`` over the valid voxels of each column, NaN if none."""
    valid = labels != IGNORE
    masked = np.where(valid, values.astype(np.float32), -np.inf)
    out = masked.max(axis=-1)
    out[~valid.any(axis=-1)] = np.nan
    return out.astype(np.float32)


def column_top_class(labels: np.ndarray) -> np.ndarray:
    """(X, Y) int16: class of the highest non-empty valid voxel, EMPTY if none, -1 if no valid voxel."""
    solid = (labels != IGNORE) & (labels != EMPTY)
    z_count = labels.shape[-1]
    top = z_count - 1 - np.argmax(solid[..., ::-1], axis=-1)
    classes = np.take_along_axis(labels, top[..., None], axis=-1)[..., 0].astype(np.int16)
    classes[~solid.any(axis=-1)] = EMPTY
    classes[~(labels != IGNORE).any(axis=-1)] = -1
    return classes


def auroc(score: np.ndarray, positive: np.ndarray) -> float:
    """Area under the ROC curve of ``score`` separating ``positive`` (bool) from the rest; ties count half.

    NaN when either class is empty. Mann-Whitney U with average ranks, O(N log N).
    """
    score = np.asarray(score, dtype=np.float64).ravel()
    positive = np.asarray(positive, dtype=bool).ravel()
    n_pos, n_neg = int(positive.sum()), int((~positive).sum())
    if n_pos == 0 or n_neg == 0:
        return float("nan")
    order = np.argsort(score, kind="stable")
    sorted_scores = score[order]
    ranks = np.empty(score.size, dtype=np.float64)
    _, first, counts = np.unique(sorted_scores, return_index=True, return_counts=True)
    average = first + (counts + 1) / 2.0  # 1-based average rank of each tie group
    ranks[order] = np.repeat(average, counts)
    u = ranks[positive].sum() - n_pos * (n_pos + 1) / 2.0
    return float(u / (n_pos * n_neg))
