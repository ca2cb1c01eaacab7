"""Pure math of the report: resilience rates and the top-view reductions, against naive references."""

from __future__ import annotations

import itertools
import math

import numpy as np
import pytest

from reliocc.classes import IGNORE
from reliocc.report.resilience import mean_resilience, resilience_rate, resilience_table
from reliocc.report.topview import auroc, column_error, column_max, column_top_class


def test_resilience_rate_cases() -> None:
    assert resilience_rate(0.3, 0.4) == pytest.approx(0.75)
    assert resilience_rate(0.6, 0.4) == pytest.approx(1.5)  # above 100 % is allowed
    assert math.isnan(resilience_rate(0.3, 0.0))
    assert math.isnan(resilience_rate(math.nan, 0.4)) and math.isnan(resilience_rate(0.3, math.nan))
    assert mean_resilience([0.5, math.nan, 1.0]) == pytest.approx(0.75)
    assert math.isnan(mean_resilience([math.nan]))


def test_resilience_table_against_loop() -> None:
    values = {"clean": {"a": 0.5, "b": 0.1}, "fog-weak": {"a": 0.4, "b": 0.2}, "rain-strong": {"a": 0.25, "b": 0.3}}
    rates, mrr = resilience_table(values, ["a", "b"])
    assert set(rates) == {"fog-weak", "rain-strong"}
    for metric in ("a", "b"):
        expected = [values[c][metric] / values["clean"][metric] for c in rates]
        assert [rates[c][metric] for c in rates] == pytest.approx(expected)
        assert mrr[metric] == pytest.approx(sum(expected) / 2)  # one severity per type: the plain mean


def random_grid(rng, shape=(6, 5, 4)):
    labels = rng.integers(0, 4, shape).astype(np.uint8)
    labels[rng.uniform(size=shape) < 0.3] = IGNORE
    labels[0, 0, :] = IGNORE  # a column without any valid voxel
    pred = np.where(rng.uniform(size=shape) < 0.2, rng.integers(0, 4, shape), labels).astype(np.uint8)
    return labels, pred


def test_column_reductions_against_loops() -> None:
    rng = np.random.default_rng(3)
    labels, pred = random_grid(rng)
    values = rng.uniform(size=labels.shape).astype(np.float32)
    err, mx, top = column_error(labels, pred), column_max(values, labels), column_top_class(labels)
    for x, y in itertools.product(range(labels.shape[0]), range(labels.shape[1])):
        valid = [z for z in range(labels.shape[2]) if labels[x, y, z] != IGNORE]
        if not valid:
            assert math.isnan(err[x, y]) and math.isnan(mx[x, y]) and top[x, y] == -1
            continue
        assert err[x, y] == float(any(pred[x, y, z] != labels[x, y, z] for z in valid))
        assert mx[x, y] == pytest.approx(max(values[x, y, z] for z in valid))
        solid = [z for z in valid if labels[x, y, z] != 0]
        assert top[x, y] == (labels[x, y, max(solid)] if solid else 0)


def test_auroc_against_pairwise_count() -> None:
    rng = np.random.default_rng(0)
    score = rng.integers(0, 5, 60).astype(float)  # many ties
    positive = rng.uniform(size=60) < 0.4
    pairs = [(p, n) for p in score[positive] for n in score[~positive]]
    expected = sum(1.0 if p > n else 0.5 if p == n else 0.0 for p, n in pairs) / len(pairs)
    assert auroc(score, positive) == pytest.approx(expected)
    assert auroc(np.array([0.1, 0.9]), np.array([False, True])) == 1.0
    assert math.isnan(auroc(np.array([0.1, 0.2]), np.array([True, True])))


def test_corruption_error_and_robobev_means_by_hand() -> None:
    from reliocc.report.resilience import (
        by_corruption,
        corruption_error,
        mean_corruption_error,
        mean_resilience_by_corruption,
    )

    assert by_corruption(["fog-weak", "rain-strong", "fog-strong"]) == {"fog": ["fog-weak", "fog-strong"],
                                                                        "rain": ["rain-strong"]}
    # CE of an accuracy: sum of (1 - metric) over the severities, model over baseline
    assert corruption_error([0.6, 0.4], [0.5, 0.3]) == pytest.approx((0.4 + 0.6) / (0.5 + 0.7))
    assert corruption_error([0.1, 0.2], [0.2, 0.2], higher_is_better=False) == pytest.approx(0.3 / 0.4)
    assert math.isnan(corruption_error([0.6], [0.5, 0.3])) and math.isnan(corruption_error([1.0], [1.0]))
    baseline = {"fog-weak": 0.5, "fog-strong": 0.3, "rain-strong": 0.4}
    model = {"fog-weak": 0.6, "fog-strong": 0.4, "rain-strong": 0.4}
    expected = ((0.4 + 0.6) / (0.5 + 0.7) + 0.6 / 0.6) / 2  # the mean over the two types, not the three conditions
    assert mean_corruption_error(model, baseline) == pytest.approx(expected)
    assert mean_corruption_error(baseline, baseline) == pytest.approx(1.0)
    assert math.isnan(mean_corruption_error({"fog-weak": 0.6, "fog-strong": 0.4}, baseline))  # rain lacking
    rates = {"fog-weak": 0.9, "fog-strong": 0.5, "rain-strong": 0.8}
    assert mean_resilience_by_corruption(rates) == pytest.approx(((0.9 + 0.5) / 2 + 0.8) / 2)
    assert mean_resilience_by_corruption({**rates, "rain-strong": math.nan}) == pytest.approx(0.7)
