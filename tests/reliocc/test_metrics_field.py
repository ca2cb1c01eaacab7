"""The metrics the field expects (NLL, Brier, AUROC, FPR95, AURC, E-AURC, adaptive, class-wise and
by-range ECE), each against an independent reference: a closed form, a naive numpy sort or loop, or
scikit-learn's ``roc_auc_score`` / ``roc_curve``. The references share no code with ``reliocc.metrics``."""

from __future__ import annotations

import io
import itertools
import math
import zipfile

import numpy as np
import pytest
import torch
from scipy.special import digamma
from sklearn.metrics import roc_auc_score, roc_curve

from reliocc.errors import DataFormatError, MetricInputError
from reliocc.metrics import bootstrap as B
from reliocc.metrics import formulas
from reliocc.metrics import scan_states as S
from reliocc.metrics.accumulators import OccupancyMetrics
from reliocc.metrics.specs import METRIC_SPECS

try:
    from test_metrics_naive import naive_ece, naive_views, random_inputs, to_tensors
except ModuleNotFoundError:  # tests/reliocc became a package
    from tests.reliocc.test_metrics_naive import naive_ece, naive_views, random_inputs, to_tensors

IGNORE = 255
GRID = (10, 20, 25)
VIEWS = ("geo", "sem", "sem_occupied")


def _evaluate(probs: np.ndarray, labels: np.ndarray, *, prr_bins: int = 10000, voxel_range=None, grid=None,
              chunk_voxels: int = 1 << 16) -> dict:
    metrics = OccupancyMetrics(probs.shape[1], 15, prr_bins, chunk_voxels=chunk_voxels)
    p, y = to_tensors(probs, labels, grid)
    metrics.update(p, y, voxel_range=None if voxel_range is None else torch.from_numpy(voxel_range).reshape(y.shape[1:]))
    return metrics.compute()


def _view_arrays(probs: np.ndarray, labels: np.ndarray) -> dict[str, dict[str, np.ndarray]]:
    """Per view: confidence, right, and the voxel mask (over valid voxels)."""
    v = naive_views(probs, labels)
    occupied = v["gt_occupied"]
    return {
        "geo": {"conf": v["geo_conf"], "right": v["geo_right"], "mask": np.ones_like(occupied)},
        "sem": {"conf": v["sem_conf"], "right": v["sem_right"], "mask": np.ones_like(occupied)},
        "sem_occupied": {"conf": v["sem_conf"], "right": v["sem_right"], "mask": occupied},
    }


@pytest.fixture(scope="module")
def sample() -> tuple[np.ndarray, np.ndarray, dict]:
    rng = np.random.default_rng(5)
    probs, labels = random_inputs(rng, int(np.prod(GRID)), sharpness=2.0)
    return probs, labels, _evaluate(probs, labels, grid=GRID)


# ------------------------------------------------------------------------------- NLL and Brier
def naive_scores(probs: np.ndarray, labels: np.ndarray) -> dict[str, float]:
    valid = labels != IGNORE
    p, y = probs[valid].astype(np.float64), labels[valid].astype(np.int64)
    onehot = np.eye(p.shape[1])[y]
    nll = -np.log(np.maximum(p[np.arange(len(y)), y], 1e-15))
    brier = ((p - onehot) ** 2).sum(1)
    occupied = y != 0
    p_true_geo = np.where(occupied, 1 - p[:, 0], p[:, 0])
    nll_geo = -np.log(np.maximum(p_true_geo, 1e-15))
    brier_geo = (p[:, 0] - (~occupied)) ** 2 + ((1 - p[:, 0]) - occupied) ** 2
    return {"nll_sem": nll.mean(), "brier_sem": brier.mean(), "nll_sem_occupied": nll[occupied].mean(),
            "brier_sem_occupied": brier[occupied].mean(), "nll_geo": nll_geo.mean(), "brier_geo": brier_geo.mean()}


def test_nll_and_brier_closed_form() -> None:
    probs = np.tile(np.array([[0.7, 0.2, 0.1]], np.float32), (6, 1))
    labels = np.array([0, 0, 1, 1, 2, IGNORE], np.uint8)
    result = _evaluate(probs, labels)
    nll = [-math.log(0.7)] * 2 + [-math.log(0.2)] * 2 + [-math.log(0.1)]
    brier = [0.3**2 + 0.2**2 + 0.1**2] * 2 + [0.7**2 + 0.8**2 + 0.1**2] * 2 + [0.7**2 + 0.2**2 + 0.9**2]
    assert result["nll_sem"] == pytest.approx(np.mean(nll), abs=1e-6)
    assert result["brier_sem"] == pytest.approx(np.mean(brier), abs=1e-6)
    assert result["nll_sem_occupied"] == pytest.approx(np.mean(nll[2:]), abs=1e-6)
    # geometric: p_empty = 0.7; true side p = 0.7 for the two empty voxels, 0.3 for the three occupied
    assert result["nll_geo"] == pytest.approx((2 * -math.log(0.7) + 3 * -math.log(0.3)) / 5, abs=1e-6)
    assert result["brier_geo"] == pytest.approx((2 * 2 * 0.3**2 + 3 * 2 * 0.7**2) / 5, abs=1e-6)


def test_nll_of_a_zero_probability_is_finite() -> None:
    probs = np.array([[1.0, 0.0], [0.0, 1.0]], np.float32)
    result = _evaluate(probs, np.array([1, 1], np.uint8))
    assert result["nll_sem"] == pytest.approx(-math.log(1e-15) / 2, rel=1e-6)


def test_nll_and_brier_match_a_naive_loop(sample) -> None:
    probs, labels, result = sample
    for key, value in naive_scores(probs, labels).items():
        assert result[key] == pytest.approx(value, abs=1e-7), key  # measured 5e-12 to 7e-9


# ------------------------------------------------------------------------------- AUROC, FPR95
def naive_fpr_at_tpr(conf: np.ndarray, right: np.ndarray, target: float = 0.95) -> float:
    """ROC by thresholds from the most confident down, tied confidences entering together (a straight
    segment), FPR read where TPR reaches ``target`` by linear interpolation."""
    order = np.argsort(-conf, kind="stable")
    c, r = conf[order], right[order].astype(np.float64)
    ends = np.r_[np.flatnonzero(c[1:] != c[:-1]), c.size - 1]
    tpr = np.r_[0.0, np.cumsum(r)[ends] / r.sum()]
    fpr = np.r_[0.0, np.cumsum(1 - r)[ends] / (1 - r).sum()]
    j = int(np.argmax(tpr >= target))
    t = (target - tpr[j - 1]) / (tpr[j] - tpr[j - 1])
    return float(fpr[j - 1] + t * (fpr[j] - fpr[j - 1]))


def test_auroc_and_fpr95_equal_sklearn_when_bins_hold_one_value() -> None:
    rng = np.random.default_rng(1)
    values = np.array([0.1, 0.25, 0.4, 0.55, 0.7, 0.85, 0.95, 0.99])
    conf = rng.choice(values, size=3000)
    right = rng.random(3000) < conf  # better calibrated at high confidence: ties inside every value
    tally = np.zeros((1, 10000, 2), np.int64)
    index = np.searchsorted(values, conf) * 1000  # each value in a bin of its own, increasing
    np.add.at(tally[0], (index, right.astype(int)), 1)
    assert formulas.auroc(tally)[0] == pytest.approx(roc_auc_score(right, conf), abs=1e-12)
    fpr, tpr, _ = roc_curve(right, conf)
    expected = float(np.interp(0.95, tpr, fpr))
    assert naive_fpr_at_tpr(conf, right) == pytest.approx(expected, abs=1e-12)
    assert formulas.fpr_at_tpr(tally)[0] == pytest.approx(expected, abs=1e-12)


def test_auroc_and_fpr95_match_sklearn_on_continuous_confidences(sample) -> None:
    probs, labels, result = sample
    for view, arrays in _view_arrays(probs, labels).items():
        conf, right = arrays["conf"][arrays["mask"]], arrays["right"][arrays["mask"]]
        # 10^4 fine bins, voxels sharing a bin counted as tied. Measured (5e3 to 2e5 random voxels):
        # AUROC within 2e-6; FPR95, read at one threshold, within e_b / E (e_b errors of the bin where
        # TPR crosses 95 %): 2e-5 to 8e-4
        assert result[f"auroc_{view}"] == pytest.approx(roc_auc_score(right, conf), abs=2e-5), view
        assert result[f"fpr95_{view}"] == pytest.approx(naive_fpr_at_tpr(conf, right), abs=2e-3), view


def test_auroc_extremes() -> None:
    perfect = np.array([[[5, 0], [0, 7]]])
    worst = np.array([[[0, 7], [5, 0]]])
    tied = np.array([[[5, 7]]])
    assert formulas.auroc(perfect)[0] == 1.0 and formulas.auroc(worst)[0] == 0.0 and formulas.auroc(tied)[0] == 0.5
    assert formulas.fpr_at_tpr(perfect)[0] == 0.0 and formulas.fpr_at_tpr(tied)[0] == pytest.approx(0.95)
    assert math.isnan(formulas.auroc(np.array([[[0, 3]]]))[0])


# -------------------------------------------------------------------------------- AURC, E-AURC
def naive_aurc(conf: np.ndarray, error: np.ndarray) -> float:
    """Mean over k of (errors among the k most confident) / k; inside a tie group the expected errors
    among the first j accepted are j e / n."""
    order = np.argsort(-conf, kind="stable")
    c, e = conf[order], error[order].astype(np.float64)
    n = c.size
    starts = np.flatnonzero(np.r_[True, c[1:] != c[:-1]])
    sizes = np.diff(np.r_[starts, n])
    group_errors = np.add.reduceat(e, starts)
    before = np.r_[0.0, np.cumsum(group_errors)[:-1]]
    group = np.repeat(np.arange(starts.size), sizes)
    within = np.arange(n) - starts[group] + 1
    accepted_errors = before[group] + group_errors[group] * within / sizes[group]
    return float(np.mean(accepted_errors / np.arange(1, n + 1)))


def aurc_by_permutations(conf: np.ndarray, error: np.ndarray) -> float:
    values = np.unique(conf)[::-1]
    groups = [np.flatnonzero(conf == v) for v in values]
    areas = []
    for orders in itertools.product(*[list(itertools.permutations(g)) for g in groups]):
        ranked = np.concatenate([np.array(o) for o in orders])
        areas.append(np.mean(np.cumsum(error[ranked]) / np.arange(1, conf.size + 1)))
    return float(np.mean(areas))


def _tally_of(conf: np.ndarray, error: np.ndarray) -> np.ndarray:
    values = np.unique(conf)
    tally = np.zeros((1, values.size, 2), np.int64)
    np.add.at(tally[0], (np.searchsorted(values, conf), 1 - error), 1)
    return tally


def test_aurc_expected_over_tie_orders() -> None:
    conf = np.array([0.9, 0.9, 0.9, 0.6, 0.6, 0.3, 0.3])
    error = np.array([0, 1, 0, 1, 0, 1, 1])
    expected = aurc_by_permutations(conf, error)
    assert naive_aurc(conf, error) == pytest.approx(expected, abs=1e-12)
    assert formulas.aurc(_tally_of(conf, error))[0] == pytest.approx(expected, abs=1e-12)


def test_aurc_closed_forms() -> None:
    rng = np.random.default_rng(2)
    n, e = 5000, 600
    error = np.r_[np.ones(e, np.int64), np.zeros(n - e, np.int64)]
    constant = np.array([[[e, n - e]]])
    assert formulas.aurc(constant)[0] == pytest.approx(e / n, abs=1e-12)  # random ranking: AURC = error rate
    perfect = np.array([[[e, 0], [0, n - e]]])
    assert formulas.eaurc(perfect)[0] == pytest.approx(0.0, abs=1e-12)
    r = e / n  # Geifman et al.'s continuous oracle
    assert formulas.aurc(perfect)[0] == pytest.approx(r + (1 - r) * math.log(1 - r), abs=2 / n)
    oracle = naive_aurc(np.r_[np.zeros(e), rng.random(n - e) + 1], error)  # errors least confident
    assert formulas.aurc(perfect)[0] == pytest.approx(oracle, abs=1e-12)


def test_aurc_and_eaurc_match_a_naive_sort(sample) -> None:
    probs, labels, result = sample
    for view, arrays in _view_arrays(probs, labels).items():
        conf, error = arrays["conf"][arrays["mask"]], ~arrays["right"][arrays["mask"]]
        expected = naive_aurc(conf, error)
        oracle = naive_aurc(np.where(error, 0.0, 1.0), error)
        # 10^4 fine bins: measured differences 2e-8 to 1.3e-6
        assert result[f"aurc_{view}"] == pytest.approx(expected, abs=1e-5), view
        assert result[f"eaurc_{view}"] == pytest.approx(expected - oracle, abs=1e-5), view


def test_harmonic_difference_against_digamma_and_direct_sums() -> None:
    starts = np.array([0, 0, 1, 5, 63, 64, 100, 10**4, 10**6, 10**9, 3 * 10**9, 7])
    counts = np.array([1, 100, 5, 80, 1, 1, 10**5, 3, 10**6, 1, 10**4, 0])
    got = formulas.harmonic_difference(starts, counts)
    for a, n, value in zip(starts, counts, got):
        if n <= 10**5:
            expected = math.fsum(1.0 / (a + j) for j in range(1, n + 1))
        else:
            expected = float(digamma(a + n + 1.0) - digamma(a + 1.0))
        assert value == pytest.approx(expected, rel=1e-12, abs=1e-15), (a, n)


# ------------------------------------------------------------------------------- adaptive ECE
def naive_adaptive_ece(conf: np.ndarray, right: np.ndarray, bins: int = 15) -> float:
    """Sort, split into ``bins`` groups of equal count (np.array_split), sum |sum right - sum conf| / N."""
    order = np.argsort(conf, kind="stable")
    total = 0.0
    for part in np.array_split(order, bins):
        total += abs(right[part].sum() - conf[part].astype(np.float64).sum())
    return total / conf.size


def test_adaptive_ece_is_equal_mass_bins_when_each_voxel_has_its_bin() -> None:
    rng = np.random.default_rng(3)
    n = 300  # 20 voxels per equal-mass bin
    conf = (0.2 + 0.79 * (np.arange(n) + rng.random(n) * 0.5) / n).astype(np.float32)  # 2.6e-3 apart
    probs = np.column_stack([conf, 1 - conf]).astype(np.float32)
    labels = np.where(rng.random(n) < conf, 0, 1).astype(np.uint8)
    result = _evaluate(probs, labels)
    views = _view_arrays(probs, labels)
    expected = naive_adaptive_ece(views["sem"]["conf"], views["sem"]["right"])
    # the bins are the same; each confidence is replaced by its fine bin's centre, at most half a bin
    # width (1.9e-4 / 2) away: a bound of 1e-4 on the ECE (measured 9e-7)
    assert result["ece_adaptive_sem"] == pytest.approx(expected, abs=1e-4)


def test_adaptive_ece_close_to_equal_mass_bins(sample) -> None:
    probs, labels, result = sample
    for view, arrays in _view_arrays(probs, labels).items():
        conf, right = arrays["conf"][arrays["mask"]], arrays["right"][arrays["mask"]]
        # whole fine bins go to one equal-mass bin: measured differences 5e-6 to 1.3e-4
        assert result[f"ece_adaptive_{view}"] == pytest.approx(naive_adaptive_ece(conf, right), abs=5e-4), view


# ------------------------------------------------------------------------------ class-wise ECE
def naive_classwise_ece(probs: np.ndarray, labels: np.ndarray, mask: np.ndarray, bins: int = 15) -> float:
    """For each class c present: ECE of p_c against 1[label == c] over the voxels of ``mask``, bins
    lo < p <= hi (p = 0 in the first); the mean over the classes present in those voxels' labels."""
    valid = (labels != IGNORE) & mask
    p, y = probs[valid].astype(np.float64), labels[valid]
    edges = np.linspace(0.0, 1.0, bins + 1)
    values = []
    for c in np.unique(y):
        conf, hit = p[:, c], y == c
        total = 0.0
        for m in range(bins):
            inside = (conf > edges[m]) & (conf <= edges[m + 1])
            if m == 0:
                inside |= conf == 0
            total += abs(hit[inside].sum() - conf[inside].sum())
        values.append(total / y.size)
    return float(np.mean(values))


def test_classwise_ece_matches_a_naive_loop(sample) -> None:
    probs, labels, result = sample
    everywhere = np.ones(labels.shape, bool)  # probabilities rounded to 2^-23: measured differences < 2e-9
    assert result["ece_classwise_sem"] == pytest.approx(naive_classwise_ece(probs, labels, everywhere), abs=1e-6)
    occupied = labels != 0
    assert result["ece_classwise_sem_occupied"] == pytest.approx(naive_classwise_ece(probs, labels, occupied), abs=1e-6)


def test_classwise_ece_hand_value() -> None:
    # two classes, p_1 = 0.2 (bin 3 of 15) for all four voxels, one labelled 1; p_0 = 0.8 (bin 11)
    probs = np.tile(np.array([[0.8, 0.2]], np.float32), (4, 1))
    labels = np.array([0, 0, 0, 1], np.uint8)
    result = _evaluate(probs, labels)
    assert result["ece_classwise_sem"] == pytest.approx(abs(3 - 3.2) / 4, abs=1e-6)  # equal for both classes


@pytest.mark.parametrize("dtype", [np.float16, np.float64])
def test_classwise_ece_other_dtypes_and_chunkings_agree(dtype) -> None:
    rng = np.random.default_rng(4)
    probs, labels = random_inputs(rng, 3000, 6, dtype=dtype, sharpness=1.0)
    whole = _evaluate(probs, labels, chunk_voxels=1 << 16)
    chunked = _evaluate(probs, labels, chunk_voxels=97)
    for key in ("ece_classwise_sem", "ece_classwise_sem_occupied", "nll_sem", "brier_geo", "ece_adaptive_sem"):
        assert whole[key] == chunked[key], key
    reference = naive_classwise_ece(probs.astype(np.float32), labels, np.ones(labels.shape, bool))
    assert whole["ece_classwise_sem"] == pytest.approx(reference, abs=1e-6)


# -------------------------------------------------------------------------------- ECE by range
def test_ece_by_range_is_the_ece_of_each_range(sample) -> None:
    probs, labels, _ = sample
    rng = np.random.default_rng(6)
    distance = (rng.random(labels.shape) * 60).astype(np.float32)
    distance[:10] = [0, 19.999, 20, 34.999, 35, 35.001, 59, 20, 0.5, 100]
    result = _evaluate(probs, labels, voxel_range=distance, grid=GRID)
    valid = labels != IGNORE
    views = _view_arrays(probs, labels)
    d = distance[valid]
    for name, inside in (("0_20", d < 20), ("20_35", (d >= 20) & (d < 35)), ("35_inf", d >= 35)):
        for view, arrays in views.items():
            keep = inside & arrays["mask"]
            expected = naive_ece(arrays["conf"][keep], arrays["right"][keep])
            assert result[f"ece_by_range_{name}_{view}"] == pytest.approx(expected, abs=1e-12), (name, view)
    assert result["range_voxels"] == {"0_20": int((d < 20).sum()), "20_35": int(((d >= 20) & (d < 35)).sum()),
                                      "35_inf": int((d >= 35).sum()), "unranged": 0}
    assert result["ece_sem"] == _evaluate(probs, labels, grid=GRID)["ece_sem"]  # the range changes no other number


def test_ece_by_range_without_range_is_undefined_with_a_reason(sample) -> None:
    _, _, result = sample
    for key in (s.key for s in METRIC_SPECS if s.needs == "range"):
        assert math.isnan(result[key]) and "no voxel range was given" in result["undefined"][key]


def test_bad_ranges_are_rejected() -> None:
    metrics = OccupancyMetrics(3, prr_bins=10)
    probs = torch.full((1, 3, 2, 2, 1), 1 / 3)
    labels = torch.zeros(1, 2, 2, 1, dtype=torch.uint8)
    for bad, fragment in ((torch.full((2, 2, 1), -1.0), "not finite and >= 0"), (torch.zeros(3, 2, 1), "shape"),
                          (torch.tensor([[[float("nan")], [1.0]], [[1.0], [1.0]]]), "not finite"),
                          (torch.zeros(2, 2, 1, dtype=torch.int64), "floating")):
        with pytest.raises(MetricInputError, match=fragment):
            metrics.update(probs, labels, voxel_range=bad)
    assert metrics.num_voxels == 0


def test_range_streaming_and_batch_forms_agree() -> None:
    rng = np.random.default_rng(7)
    grid = (5, 4, 3)
    distance = torch.from_numpy((rng.random(grid) * 50).astype(np.float32))
    scans = [to_tensors(*random_inputs(rng, 60, 5, sharpness=1.0), grid) for _ in range(3)]
    streamed = OccupancyMetrics(5, prr_bins=100)
    for p, y in scans:
        streamed.update(p, y, voxel_range=distance)
    batched = OccupancyMetrics(5, prr_bins=100)
    batched.update(torch.cat([p for p, _ in scans]), torch.cat([y for _, y in scans]),
                   voxel_range=distance.expand(3, *grid).contiguous())
    for key, value in streamed.state_dict().items():
        if isinstance(value, torch.Tensor):
            assert torch.equal(value, batched.state_dict()[key]), key


# ------------------------------------------------------------------------- states and bootstrap
def _range_states(seed: int = 8, count: int = 6) -> S.ScanStates:
    rng = np.random.default_rng(seed)
    grid = (6, 5, 4)
    distance = torch.from_numpy((rng.random(grid) * 50).astype(np.float32))
    tallies, scans, streets = [], [], []
    for i in range(count):
        p, y = to_tensors(*random_inputs(rng, 120, 6, sharpness=1.0), grid)
        metrics = OccupancyMetrics(6, 15, 200)
        metrics.update(p, y, voxel_range=distance)
        tallies.append({k: v.numpy() for k, v in metrics.state_dict().items() if isinstance(v, torch.Tensor)})
        scans.append(f"{i % 2:02d}/{i:06d}")
        streets.append(f"{i % 2:02d}")
    return S.ScanStates.from_tallies(tallies, scans, streets, prr_bins=100)


def test_bootstrap_point_equals_compute_for_every_metric(tmp_path) -> None:
    states = _range_states()
    assert states.has_range and set(B.RANGE_METRICS) <= set(B.metric_names(states))
    pooled = OccupancyMetrics(6, 15, 100)
    pooled.load_state_dict({**pooled.state_dict(), **{k: torch.as_tensor(v) for k, v in states.summed().items()}})
    expected = pooled.compute()
    got = B.point_metrics(states)
    for key, value in got.items():
        assert value == expected[key] or (math.isnan(value) and math.isnan(expected[key])), key
    S.write_states(tmp_path / "s.npz", states)
    again = B.point_metrics(S.read_states(tmp_path / "s.npz"))
    assert all(again[k] == v or math.isnan(v) for k, v in got.items())


def test_replicates_equal_compute_on_the_resampled_sums() -> None:
    states = _range_states()
    counts = B.bootstrap_counts(states.scans, states.streets, 5, 0)
    values = B.replicate_metrics(states, counts)
    for r in range(counts.shape[0]):
        pooled = OccupancyMetrics(6, 15, 100)
        pooled.load_state_dict({**pooled.state_dict(), **{k: torch.as_tensor(v) for k, v in states.summed(counts[r]).items()}})
        expected = pooled.compute()
        for key, column in values.items():
            assert column[r] == expected[key] or (math.isnan(column[r]) and math.isnan(expected[key])), (r, key)


def test_old_states_files_are_refused_with_their_version(tmp_path) -> None:
    states = _range_states(count=2)
    path = tmp_path / "old.npz"
    S.write_states(path, states)
    with zipfile.ZipFile(path) as archive:
        entries = {name: archive.read(name) for name in archive.namelist()}
    buffer = io.BytesIO()
    np.lib.format.write_array(buffer, np.array("reliocc-scan-states-1"), version=(1, 0))
    entries["format_version.npy"] = buffer.getvalue()
    with zipfile.ZipFile(path, "w") as archive:
        for name, data in entries.items():
            archive.writestr(name, data)
    with pytest.raises(DataFormatError, match="format_version is reliocc-scan-states-1; expected reliocc-scan-states-2"):
        S.read_states(path)


def test_every_spec_is_in_compute_and_directions_are_sane(sample) -> None:
    _, _, result = sample
    for spec in METRIC_SPECS:
        if spec.needs != "uncertainty":
            assert spec.key in result, spec.key
            assert spec.key in result["undefined"] or math.isfinite(result[spec.key]), spec.key
    lower = {s.key for s in METRIC_SPECS if not s.higher_is_better}
    assert {"nll_sem", "brier_geo", "aurc_sem", "eaurc_geo", "fpr95_sem", "ece_classwise_sem"} <= lower
    assert not {"auroc_sem", "prr_relis_sem"} & lower
    assert result["prr_relis_sem"] == result["relis_comparable"]["prr_sem"]


@pytest.mark.parametrize("sharpness", [0.5, 12.0])  # many voxels with a second entry above 1/15, and few
def test_classwise_entry_paths_agree_and_match_the_naive_loop(sharpness, monkeypatch) -> None:
    from reliocc.metrics import classwise

    rng = np.random.default_rng(9)
    probs, labels = random_inputs(rng, 4000, 20, sharpness=sharpness)
    numpy_path = _evaluate(probs, labels, prr_bins=100)
    monkeypatch.setattr(classwise, "TORCH_ENTRIES", True)
    torch_path = _evaluate(probs, labels, prr_bins=100)
    for key in ("ece_classwise_sem", "ece_classwise_sem_occupied"):
        assert numpy_path[key] == torch_path[key], key
    reference = naive_classwise_ece(probs, labels, np.ones(labels.shape, bool))
    assert numpy_path["ece_classwise_sem"] == pytest.approx(reference, abs=1e-8)
