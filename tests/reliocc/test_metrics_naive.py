"""Naive numpy references for the metrics (loops, counting, explicit sorts), and checks of the references.

Other metric tests import these; they follow REFERENCES.md section 2 literally and share no code
with ``reliocc.metrics``.
"""

from __future__ import annotations

import itertools

import numpy as np
import pytest

IGNORE = 255


# ------------------------------------------------------------------------------- per-voxel views
def naive_views(probs: np.ndarray, labels: np.ndarray) -> dict[str, np.ndarray]:
    """probs (N, C) float, labels (N,) -> per-voxel quantities over the valid voxels.

    Confidences are computed in the probabilities' dtype, as the library does.
    """
    valid = labels != IGNORE
    p, y = probs[valid], labels[valid].astype(np.int64)
    pred = np.argmax(p, axis=1)  # first maximum on ties
    sem_conf = p.max(axis=1)
    p_empty = p[:, 0]
    pred_occ = pred != 0
    geo_conf = np.where(pred_occ, p.dtype.type(1) - p_empty, p_empty)
    return {
        "labels": y,
        "pred": pred,
        "sem_conf": sem_conf,
        "sem_right": pred == y,
        "geo_conf": geo_conf,
        "geo_right": pred_occ == (y != 0),
        "gt_occupied": y != 0,
    }


def naive_confusion(pred: np.ndarray, labels: np.ndarray, num_classes: int) -> np.ndarray:
    """Count every (ground truth, prediction) pair with a double loop."""
    cm = np.zeros((num_classes, num_classes), dtype=np.int64)
    for g in range(num_classes):
        for q in range(num_classes):
            cm[g, q] = int(np.sum((labels == g) & (pred == q)))
    return cm


# ------------------------------------------------------------------------------------------ ECE
def naive_ece(conf: np.ndarray, right: np.ndarray, bins: int = 15) -> float:
    """Loop over bins lo < c <= hi (c = 0 counted in the first bin)."""
    edges = np.linspace(0.0, 1.0, bins + 1)
    conf = conf.astype(np.float64)
    total = 0.0
    for m in range(bins):
        inside = (conf > edges[m]) & (conf <= edges[m + 1])
        if m == 0:
            inside |= conf == 0
        if inside.any():
            total += inside.sum() / conf.size * abs(right[inside].mean() - conf[inside].mean())
    return total


def naive_reliability(conf: np.ndarray, right: np.ndarray, bins: int = 15) -> tuple[list, list, list]:
    edges = np.linspace(0.0, 1.0, bins + 1)
    conf = conf.astype(np.float64)
    counts, mean_conf, acc = [], [], []
    for m in range(bins):
        inside = (conf > edges[m]) & (conf <= edges[m + 1])
        if m == 0:
            inside |= conf == 0
        counts.append(int(inside.sum()))
        mean_conf.append(conf[inside].mean() if inside.any() else float("nan"))
        acc.append(right[inside].mean() if inside.any() else float("nan"))
    return counts, mean_conf, acc


# ------------------------------------------------------------------------------------------ PRR
def naive_rejection_curve(conf: np.ndarray, error: np.ndarray) -> np.ndarray:
    """Expected kept errors / N after rejecting k = 0..N least confident voxels (N + 1 values).

    Sorted by confidence; inside a group of equal confidences the expected number of errors among
    the first j rejected is j * e / n (random tie-breaking).
    """
    order = np.argsort(conf, kind="stable")
    c, e = conf[order], error[order].astype(np.float64)
    n = c.size
    starts = np.flatnonzero(np.r_[True, c[1:] != c[:-1]])  # first index of each tie group
    sizes = np.diff(np.r_[starts, n])
    group_errors = np.add.reduceat(e, starts)
    before = np.r_[0.0, np.cumsum(group_errors)[:-1]]
    group = np.repeat(np.arange(starts.size), sizes)
    within = np.arange(n) - starts[group] + 1  # position 1..size inside its group
    removed = np.r_[0.0, before[group] + group_errors[group] * within / sizes[group]]
    return (e.sum() - removed) / n


def naive_prr(conf: np.ndarray, error: np.ndarray) -> float:
    """PRR from the explicit sorted curve, trapezoid rule, random and oracle curves drawn point by point."""
    n = conf.size
    x = np.arange(n + 1) / n
    eps = error.sum() / n
    model = np.trapezoid(naive_rejection_curve(conf, error), x)
    random = np.trapezoid(eps * (1 - x), x)
    oracle = np.trapezoid(np.maximum(error.sum() - np.arange(n + 1), 0) / n, x)
    return float((random - model) / (random - oracle))


def naive_prr_by_permutations(conf: np.ndarray, error: np.ndarray) -> float:
    """Average of the sort-based PRR over every ordering of the tied voxels (tiny inputs only)."""
    values = np.unique(conf)
    groups = [np.flatnonzero(conf == v) for v in values]
    n = conf.size
    x = np.arange(n + 1) / n
    eps = error.sum() / n
    prrs = []
    for orders in itertools.product(*[list(itertools.permutations(g)) for g in groups]):
        ranked = np.concatenate([np.array(o) for o in orders])
        kept = (error.sum() - np.concatenate(([0], np.cumsum(error[ranked])))) / n
        model = np.trapezoid(kept, x)
        prrs.append((eps / 2 - model) / (eps / 2 - eps**2 / 2))
    return float(np.mean(prrs))


def naive_relis_prr(conf: np.ndarray, error: np.ndarray) -> float:
    """naver/relis's recipe rewritten from its description (REFERENCES.md 2), valid voxels only, as a fraction.

    Curve = kept errors / N at rejected fractions (i + 1) / N, oracle reaching zero after
    int(eps / 100 * N) points, areas by the trapezoid rule.
    """
    order = np.argsort(-conf, kind="stable")
    e = error[order].astype(np.float64)
    n = e.size
    rev_cum = np.cumsum(e)[::-1] / n  # kept errors after rejecting i least confident, i = 0..n-1
    x = (np.arange(n) + 1) / n
    eps = rev_cum[0]
    model = np.trapezoid(rev_cum, x)
    random = np.trapezoid(eps * (1 - np.arange(n) / n), x)
    k = int(eps / 100 * n)
    oracle_curve = np.zeros(n)
    oracle_curve[:k] = np.linspace(eps, 0, k) if k else []
    oracle = np.trapezoid(oracle_curve, x)
    return float((random - model) / (random - oracle))


# --------------------------------------------------------------------------- checks of the references
def test_reference_prr_hand_values() -> None:
    conf = np.array([0.1, 0.2, 0.3, 0.4])
    assert naive_prr(conf, np.array([1, 0, 0, 0])) == pytest.approx(1.0)  # error least confident
    assert naive_prr(conf, np.array([0, 0, 0, 1])) == pytest.approx(-1.0)  # error most confident
    assert naive_prr(np.full(4, 0.5), np.array([0, 1, 0, 1])) == pytest.approx(0.0)  # all tied


def test_reference_ties_equal_average_over_orderings() -> None:
    conf = np.array([0.2, 0.2, 0.2, 0.5, 0.5, 0.9])
    error = np.array([1, 0, 1, 0, 1, 0])
    assert naive_prr(conf, error) == pytest.approx(naive_prr_by_permutations(conf, error), abs=1e-12)


def test_reference_ece_hand_value() -> None:
    # Two voxels at 0.9 (one right) and one at 0.3 (right): (2/3)|0.5-0.9| + (1/3)|1-0.3|.
    conf = np.array([0.9, 0.9, 0.3])
    right = np.array([True, False, True])
    assert naive_ece(conf, right) == pytest.approx(2 / 3 * 0.4 + 1 / 3 * 0.7)


# ----------------------------------------------------------------------------------- test inputs
def random_inputs(
    rng: np.random.Generator,
    n: int,
    num_classes: int = 20,
    *,
    ignore_fraction: float = 0.1,
    dtype: type = np.float32,
    sharpness: float = 3.0,
) -> tuple[np.ndarray, np.ndarray]:
    """Probabilities (n, C) with many near-certain voxels and labels (n,) that agree with them 80% of the time."""
    y = rng.choice(num_classes, size=n, p=np.r_[0.6, np.full(num_classes - 1, 0.4 / (num_classes - 1))])
    logits = rng.normal(size=(n, num_classes))
    noisy = np.where(rng.random(n) < 0.8, y, rng.integers(0, num_classes, n))
    logits[np.arange(n), noisy] += rng.gamma(2.0, sharpness, size=n)
    logits = logits - logits.max(1, keepdims=True)
    probs = np.exp(logits)
    probs = (probs / probs.sum(1, keepdims=True)).astype(dtype)
    y = np.where(rng.random(n) < ignore_fraction, IGNORE, y)
    return probs, y.astype(np.uint8)


def to_tensors(probs: np.ndarray, labels: np.ndarray, grid: tuple[int, int, int] | None = None):
    """(n, C) and (n,) numpy -> (1, C, X, Y, Z) and (1, X, Y, Z) torch (grid defaults to (n, 1, 1))."""
    import torch

    n, c = probs.shape
    grid = grid or (n, 1, 1)
    return (
        torch.from_numpy(np.ascontiguousarray(probs.T)).reshape(1, c, *grid),
        torch.from_numpy(np.ascontiguousarray(labels)).reshape(1, *grid),
    )
