"""Two-stage bootstrap: closed-form intervals, paired comparisons, exact recombination, determinism."""

from __future__ import annotations

import math
import zipfile
from pathlib import Path

import numpy as np
import pytest
import torch

from reliocc.errors import ConfigError, DataFormatError, MetricInputError
from reliocc.metrics import bootstrap as B
from reliocc.metrics import scan_states as S
from reliocc.metrics import functional as F
from reliocc.metrics import results
from reliocc.metrics.statistics import Tallies, tally_batch

try:
    from test_metrics_naive import random_inputs, to_tensors
except ModuleNotFoundError:  # tests/reliocc became a package
    from tests.reliocc.test_metrics_naive import random_inputs, to_tensors

GRID = (6, 5, 4)
C, M = 6, 15


def _tally(probs: torch.Tensor, labels: torch.Tensor, sigma: torch.Tensor | None, ece_bins: int, prr_bins: int):
    out = Tallies.zeros(probs.shape[1], ece_bins, prr_bins)
    tally_batch(probs, labels, sigma, out, tolerance=1e-3)
    return results.as_arrays(out.tensors())


def _random_scans(seed: int, count: int, *, sigma: bool = True, prr_bins: int = 200, noise: float = 1.0):
    """Per-scan tallies of random scans of GRID. Class 5 occurs in the ground truth of scan 0 only and
    class 4 in scans 0-2 only, so replicates differ in their present classes."""
    rng = np.random.default_rng(seed)
    tallies, scans, streets = [], [], []
    for i in range(count):
        probs, labels = random_inputs(rng, int(np.prod(GRID)), C, sharpness=noise)
        labels[(labels == 5) & (i > 0)] = 0
        labels[(labels == 4) & (i > 2)] = 0
        p, y = to_tensors(probs, labels, GRID)
        s = torch.from_numpy(rng.lognormal(size=(1, *GRID)).astype(np.float32)) if sigma else None
        tallies.append(_tally(p, y, s, M, prr_bins))
        scans.append(f"{i % 4:02d}/{i:06d}")
        streets.append(f"{i % 4:02d}")
    return tallies, scans, streets


@pytest.fixture(scope="module")
def states() -> S.ScanStates:
    tallies, scans, streets = _random_scans(0, 12)
    return S.ScanStates.from_tallies(tallies, scans, streets, prr_bins=100)


def _summarise(tensors: dict, states: S.ScanStates) -> dict:
    return results.summarise(
        tensors, class_names=[f"c{i}" for i in range(states.num_classes)],
        ece_bins=states.ece_bins, prr_bins=states.prr_bins, curve_points=11,
    )


def _one_voxel_scan(right: bool) -> dict:
    """A scan of one voxel predicted occupied (p = 0.8): right (a TP) when its label is occupied."""
    probs = torch.tensor([0.2, 0.8], dtype=torch.float32).view(1, 2, 1, 1, 1)
    labels = torch.tensor([1 if right else 0], dtype=torch.uint8).view(1, 1, 1, 1)
    return _tally(probs, labels, None, 1, 2)


# ------------------------------------------------------------------------- (a) closed form
def _tolerance(p: float, n: int, replicates: int) -> float:
    """Allowed |bootstrap bound - normal bound| where the bootstrap law is Binomial(n, p) / n.

    One lattice step 1/n (the replicates take values k / n), the skewness of the binomial
    (Cornish-Fisher shift |1 - 2p| / sqrt(n p (1 - p)) * (1.96^2 - 1) / 6 sigma, doubled), and 3 Monte
    Carlo standard deviations of a 2.5 % sample percentile, sqrt(q (1 - q) / R) / phi(1.96) sigma.
    """
    sigma = math.sqrt(p * (1 - p) / n)
    skew = abs(1 - 2 * p) / math.sqrt(n * p * (1 - p)) * (1.96**2 - 1) / 6 * sigma
    monte_carlo = math.sqrt(0.025 * 0.975 / replicates) / 0.05844 * sigma
    return 1.0 / n + 2 * skew + 3 * monte_carlo


def _bernoulli_states(outcomes: np.ndarray, streets: list[str]) -> S.ScanStates:
    right, wrong = _one_voxel_scan(True), _one_voxel_scan(False)
    tallies = [right if o else wrong for o in outcomes]
    return S.ScanStates.from_tallies(tallies, [f"{s}/{i:06d}" for i, s in enumerate(streets)], streets)


def test_iid_scans_of_one_street_give_the_binomial_interval() -> None:
    # One street: stage 1 is trivial and stage 2 resamples the n scans, so precision* ~ Bin(n, p^) / n.
    n, replicates = 400, 4000
    outcomes = np.random.default_rng(1).random(n) < 0.7
    states = _bernoulli_states(outcomes, ["08"] * n)
    counts = B.bootstrap_counts(states.scans, states.streets, replicates, seed=3)
    assert (counts.sum(1) == n).all()
    got = B.intervals(states, counts, names=["precision"])["precision"]
    p = outcomes.mean()
    assert got.point == p and got.undefined == 0 and got.replicates == replicates
    half = 1.96 * math.sqrt(p * (1 - p) / n)
    tol = _tolerance(p, n, replicates)
    assert got.low == pytest.approx(p - half, abs=tol)
    assert got.high == pytest.approx(p + half, abs=tol)


def test_streets_are_the_resampling_unit_when_their_scans_agree() -> None:
    # 100 streets of 4 scans with one outcome per street: the interval is that of 100 Bernoulli draws,
    # twice as wide as 400 independent scans would give.
    streets_n, per, replicates = 100, 4, 4000
    per_street = np.random.default_rng(2).random(streets_n) < 0.6
    outcomes = np.repeat(per_street, per)
    states = _bernoulli_states(outcomes, [f"{k:02d}" for k in range(streets_n) for _ in range(per)])
    counts = B.bootstrap_counts(states.scans, states.streets, replicates, seed=4)
    assert (counts.sum(1) == streets_n * per).all()  # equal street sizes: rows sum to S exactly
    got = B.intervals(states, counts, names=["precision"])["precision"]
    p = per_street.mean()
    half = 1.96 * math.sqrt(p * (1 - p) / streets_n)
    tol = _tolerance(p, streets_n, replicates)
    assert got.low == pytest.approx(p - half, abs=tol)
    assert got.high == pytest.approx(p + half, abs=tol)
    assert got.high - got.low > 1.7 * 2 * 1.96 * math.sqrt(p * (1 - p) / (streets_n * per))


def test_row_sums_average_to_the_scan_count_with_unequal_streets() -> None:
    streets = ["a"] * 1 + ["b"] * 3 + ["c"] * 8
    scans = [f"{s}/{i}" for i, s in enumerate(streets)]
    counts = B.bootstrap_counts(scans, streets, 20000, seed=0)
    assert counts.dtype == np.int64 and counts.shape == (20000, 12)
    sums = counts.sum(1)
    assert len(np.unique(sums)) > 1  # not S every time
    # sum = 1 m_a + 3 m_b + 8 m_c with m ~ Multinomial(3, (1/3, 1/3, 1/3)): mean 12, variance
    # 74 * 2/3 - 2/3 * (3 + 8 + 24) = 26; allow 5 standard errors of the mean.
    assert abs(sums.mean() - 12) < 5 * math.sqrt(26 / 20000)
    assert abs(sums.var() - 26) < 2
    assert abs(counts.mean(0) - 1).max() < 0.05  # every scan is drawn once on average


# ------------------------------------------------------------------------------- (b) paired
def test_paired_difference_of_identical_models_is_exactly_zero(states: S.ScanStates, tmp_path: Path) -> None:
    S.write_states(tmp_path / "a.npz", states)
    copy = S.read_states(tmp_path / "a.npz")
    shuffled = copy.take(np.random.default_rng(0).permutation(states.num_scans))  # aligned by scan id
    counts = B.bootstrap_counts(states.scans, states.streets, 200, seed=5)
    for reference in (copy, shuffled):
        for metric in B.metric_names(states):
            got = B.paired_difference(states, reference, counts, metric)
            assert (got.point, got.low, got.high) == (0.0, 0.0, 0.0), metric
            assert B.verdict(got, B.is_higher_better(metric)) == "not resolved"
            ratio = B.paired_ratio(states, reference, counts, metric)
            zeros = int((B.replicate_metrics(states, counts, names=[metric])[metric] == 0).sum())
            assert ratio.point == 1.0 and ratio.undefined == zeros, metric  # x / 0 is undefined
            if zeros:
                assert math.isnan(ratio.low) and math.isnan(ratio.high)
            else:
                assert (ratio.low, ratio.high) == (1.0, 1.0), metric
            assert B.verdict(ratio, B.is_higher_better(metric), null=1.0) == "not resolved"


def test_a_clearly_better_model_is_resolved_both_ways() -> None:
    good = S.ScanStates.from_tallies(*_random_scans(7, 12, noise=6.0), prr_bins=100)
    bad = S.ScanStates.from_tallies(*_random_scans(7, 12, noise=0.05), prr_bins=100)
    counts = B.bootstrap_counts(good.scans, good.streets, 300, seed=6)
    diff = B.paired_difference(good, bad, counts, "miou")
    assert diff.low > 0 and B.verdict(diff, True) == "better"
    assert B.verdict(B.paired_difference(bad, good, counts, "miou"), True) == "worse"
    assert B.verdict(Interval_(-0.2, -0.1), False) == "better"  # lower ECE is better
    assert B.verdict(Interval_(float("nan"), float("nan")), True) == "not resolved"
    # the paired replicates are the per-model replicates of the same rows
    a = B.replicate_metrics(good, counts, names=["miou"])["miou"]
    b = B.replicate_metrics(bad, counts, names=["miou"])["miou"]
    expected = np.percentile(a / b, [2.5, 97.5])
    ratio = B.paired_ratio(good, bad, counts, "miou")
    assert (ratio.low, ratio.high) == tuple(expected)


def test_a_ratio_over_a_zero_reference_is_undefined() -> None:
    # Reference: only scan 0 is a TP, so its precision is 0 in the replicates that miss scan 0.
    scans, streets = [f"s/{i}" for i in range(6)], ["s"] * 6
    candidate = S.ScanStates.from_tallies([_one_voxel_scan(True)] * 6, scans, streets)
    reference = S.ScanStates.from_tallies([_one_voxel_scan(True)] + [_one_voxel_scan(False)] * 5, scans, streets)
    counts = B.bootstrap_counts(scans, streets, 400, seed=8)
    ratio = B.paired_ratio(candidate, reference, counts, "precision")
    missing = int((counts[:, 0] == 0).sum())
    assert ratio.point == 6.0 and 0 < missing == ratio.undefined
    assert math.isnan(ratio.low) and math.isnan(ratio.high)
    kept = counts[counts[:, 0] > 0]
    assert B.paired_ratio(candidate, reference, kept, "precision").undefined == 0


def Interval_(low: float, high: float) -> B.Interval:
    return B.Interval(point=(low + high) / 2, low=low, high=high)


# ------------------------------------------------------------------------- (c) recombination
def _same(a: float, b: float) -> bool:
    return a == b or (math.isnan(a) and math.isnan(b))


def test_ones_reproduce_summarise_on_the_summed_tallies(states: S.ScanStates) -> None:
    tallies, scans, streets = _random_scans(0, 12)
    pooled = S.coarsen_fine_bins({k: sum(t[k] for t in tallies) for k in tallies[0]}, 100)
    expected = _summarise(pooled, states)
    got = B.point_metrics(states)
    assert set(got) == set(B.METRICS + B.SIGMA_METRICS) and set(got) <= set(expected)
    for key, value in got.items():
        assert _same(value, expected[key]), (key, value, expected[key])


def test_random_count_rows_reproduce_summarise_bit_for_bit(states: S.ScanStates) -> None:
    rng = np.random.default_rng(11)
    counts = rng.integers(0, 4, size=(40, states.num_scans))
    counts[:, 0] = np.where(np.arange(40) % 2, 0, counts[:, 0])  # half the rows lack scan 0 (class 5)
    counts[counts.sum(1) == 0, 1] = 1
    got = B.replicate_metrics(states, counts, chunk=7)
    differs = 0
    for r in range(len(counts)):
        expected = _summarise(states.summed(counts[r]), states)
        for key, values in got.items():
            assert _same(values[r], expected[key]), (r, key, values[r], expected[key])
        differs += got["miou_present"][r] != got["miou"][r]
    assert differs > 0  # some replicates have fewer present classes than the whole split


def test_chunking_and_scan_order_do_not_change_a_bit(states: S.ScanStates) -> None:
    counts = B.bootstrap_counts(states.scans, states.streets, 50, seed=2)
    whole = B.replicate_metrics(states, counts, chunk=1000)
    single = B.replicate_metrics(states, counts, chunk=1)
    perm = np.random.default_rng(3).permutation(states.num_scans)
    permuted = B.replicate_metrics(states.take(perm), counts[:, perm])
    for key in whole:
        assert whole[key].tobytes() == single[key].tobytes() == permuted[key].tobytes(), key


def test_undefined_replicates_make_the_interval_nan() -> None:
    # Only scan 0 predicts anything occupied: a replicate without it has no precision.
    empty = _tally(torch.tensor([0.9, 0.1]).view(1, 2, 1, 1, 1), torch.zeros(1, 1, 1, 1, dtype=torch.uint8), None, 1, 2)
    tallies = [_one_voxel_scan(True)] + [empty] * 5
    states = S.ScanStates.from_tallies(tallies, [f"s/{i}" for i in range(6)], ["s"] * 6)
    counts = B.bootstrap_counts(states.scans, states.streets, 500, seed=1)
    values = B.replicate_metrics(states, counts, names=["precision"])["precision"]
    got = B.intervals(states, counts, names=["precision"])["precision"]
    missing = int((counts[:, 0] == 0).sum())
    assert 0 < missing < 500 and got.undefined == missing == int(np.isnan(values).sum())
    assert got.point == 1.0 and math.isnan(got.low) and math.isnan(got.high)
    assert B.verdict(got, True) == "not resolved"


# --------------------------------------------------------------------------- (d) determinism
def test_counts_are_deterministic_and_ignore_the_input_order(states: S.ScanStates) -> None:
    first = B.bootstrap_counts(states.scans, states.streets, 300, seed=9)
    again = B.bootstrap_counts(list(states.scans), list(states.streets), 300, seed=9)
    assert first.tobytes() == again.tobytes()
    perm = np.random.default_rng(4).permutation(states.num_scans)
    permuted = B.bootstrap_counts([states.scans[i] for i in perm], [states.streets[i] for i in perm], 300, seed=9)
    assert np.array_equal(permuted, first[:, perm])
    assert not np.array_equal(B.bootstrap_counts(states.scans, states.streets, 300, seed=9, stream=("other",)), first)
    assert not np.array_equal(B.bootstrap_counts(states.scans, states.streets, 300, seed=10), first)
    a = B.intervals(states, first)
    b = B.intervals(states.take(perm), permuted)
    assert a.keys() == b.keys()
    for key in a:
        assert (a[key].point, a[key].low, a[key].high) == (b[key].point, b[key].low, b[key].high), key


def test_files_round_trip_byte_identically(states: S.ScanStates, tmp_path: Path) -> None:
    S.write_states(tmp_path / "one.npz", states)
    S.write_states(tmp_path / "two.npz", S.read_states(tmp_path / "one.npz"))
    assert (tmp_path / "one.npz").read_bytes() == (tmp_path / "two.npz").read_bytes()
    with zipfile.ZipFile(tmp_path / "one.npz") as archive:
        assert {info.date_time for info in archive.infolist()} == {(1980, 1, 1, 0, 0, 0)}
    back = S.read_states(tmp_path / "one.npz")
    assert back.scans == states.scans and back.streets == states.streets
    for key in ("confusion", "ignored", "ece_tally", "ece_confidence", "prr_tally", "prr_sigma_tally", "with_uncertainty"):
        assert getattr(back, key).dtype == getattr(states, key).dtype
        assert np.array_equal(getattr(back, key), getattr(states, key)), key
    assert sorted(p.name for p in tmp_path.iterdir()) == ["one.npz", "two.npz"]  # no temporaries left


# ------------------------------------------------------------------------------- (e) coarsen
def test_coarsen_keeps_totals_and_moves_prr_within_its_bound() -> None:
    tallies, scans, streets = _random_scans(5, 4, prr_bins=1000)
    fine = sum(t["prr_tally"] for t in tallies)
    coarse = S.coarsen_prr(fine, 50)
    assert coarse.shape == (3, 50, 2) and coarse.dtype == np.int64
    assert np.array_equal(coarse.sum(1), fine.sum(1))
    assert np.array_equal(coarse[:, 1], fine[:, 20:40].sum(1))  # consecutive groups, order kept
    for view in range(3):
        n, e = int(fine[view].sum()), int(fine[view, :, 0].sum())
        bound = float((coarse[view].sum(1) * coarse[view, :, 0]).sum()) / (e * (n - e))  # sum_b n_b e_b / (E (N - E))
        delta = F.prediction_rejection_ratio(coarse[view])[0] - F.prediction_rejection_ratio(fine[view])[0]
        assert abs(delta) <= bound + 1e-12


def test_coarsen_of_evenly_spread_voxels_moves_prr_by_at_most_one_over_bins() -> None:
    fine = np.zeros((1000, 2), dtype=np.int64)
    fine[:, 0] = np.linspace(9, 1, 1000).round().astype(np.int64)  # errors fall with confidence
    fine[:, 1] = 10 - fine[:, 0]
    n, e = int(fine.sum()), int(fine[:, 0].sum())
    for bins in (10, 100, 500):
        delta = F.prediction_rejection_ratio(S.coarsen_prr(fine, bins))[0] - F.prediction_rejection_ratio(fine)[0]
        assert 0 < abs(delta) <= 1 / (bins * (1 - e / n))


# ---------------------------------------------------------------------------- (f) bad inputs
def test_bad_states_are_one_line_errors(states: S.ScanStates) -> None:
    fields = {k: getattr(states, k) for k in (*S.TALLY_KEYS, "with_uncertainty")}
    cases = [
        ({"confusion": fields["confusion"].astype(np.float64)}, "int64"),
        ({"ece_tally": fields["ece_tally"][:, :2]}, "ece_tally must have shape"),
        ({"prr_sigma_tally": fields["prr_sigma_tally"][:, :, :50]}, "prr_sigma_tally must have shape"),
        ({"with_uncertainty": np.arange(12) % 2 == 0}, "mixes scans"),
        ({"ignored": -fields["ignored"] - 1}, "negative"),
    ]
    for change, fragment in cases:
        with pytest.raises(MetricInputError, match=fragment) as info:
            S.ScanStates(states.scans, states.streets, **{**fields, **change})
        assert "\n" not in str(info.value)
    with pytest.raises(MetricInputError, match="unique"):
        S.ScanStates(("a",) * 12, states.streets, **fields)
    with pytest.raises(MetricInputError, match="streets"):
        S.ScanStates(states.scans, states.streets[:-1], **fields)
    assert not states.confusion.flags.writeable


def test_bad_parameters_are_errors(states: S.ScanStates) -> None:
    with pytest.raises(ConfigError, match="dividing"):
        S.coarsen_prr(states.prr_tally, 30)
    with pytest.raises(ConfigError, match="replicates"):
        B.bootstrap_counts(states.scans, states.streets, 0, seed=0)
    with pytest.raises(ConfigError, match="unique scan ids"):
        B.bootstrap_counts(states.scans, states.streets[:-1], 10, seed=0)
    with pytest.raises(ConfigError, match="counts must be"):
        B.replicate_metrics(states, np.ones((3, 5), np.int64))
    with pytest.raises(ConfigError, match="non-negative"):
        B.replicate_metrics(states, -np.ones((3, 12), np.int64))
    with pytest.raises(ConfigError, match="not available"):
        B.replicate_metrics(states, np.ones((1, 12), np.int64), names=["accuracy"])
    with pytest.raises(ConfigError, match="level"):
        B.percentile_interval(0.5, np.zeros(10), level=95)
    no_sigma = S.ScanStates.from_tallies(*_random_scans(1, 12, sigma=False), prr_bins=100)
    assert "prr_geo_sigma" not in B.point_metrics(no_sigma)
    counts = np.ones((2, 12), np.int64)
    with pytest.raises(ConfigError, match="prr_sem_sigma"):
        B.paired_difference(states, no_sigma, counts, "prr_sem_sigma")
    other = S.ScanStates.from_tallies(*_random_scans(1, 11), prr_bins=100)
    with pytest.raises(ConfigError, match="same scan ids"):
        B.paired_difference(states, other, np.ones((2, 12), np.int64), "iou")
    with pytest.raises(ConfigError, match="prr_bins"):
        B.paired_difference(states, S.ScanStates.from_tallies(*_random_scans(0, 12), prr_bins=50), counts, "iou")


def test_bad_files_name_the_file(states: S.ScanStates, tmp_path: Path) -> None:
    good = tmp_path / "good.npz"
    S.write_states(good, states)
    with np.load(good) as data:
        arrays = {k: data[k] for k in data.files}
    cases = {
        "missing.npz": (None, "not a readable"),
        "nokey.npz": ({k: v for k, v in arrays.items() if k != "prr_tally"}, "lack key 'prr_tally'"),
        "shape.npz": ({**arrays, "ece_confidence": arrays["ece_confidence"][:, :, :3]}, "ece_confidence must have shape"),
        "version.npz": ({**arrays, "format_version": np.array("other-1")}, "format_version"),
    }
    for name, (content, fragment) in cases.items():
        if content is not None:
            np.savez_compressed(tmp_path / name, **content)
        with pytest.raises(DataFormatError, match=fragment) as info:
            S.read_states(tmp_path / name)
        assert name in str(info.value) and "\n" not in str(info.value)
    (tmp_path / "junk.npz").write_bytes(b"not a zip")
    with pytest.raises(DataFormatError, match="junk.npz"):
        S.read_states(tmp_path / "junk.npz")
    with pytest.raises(MetricInputError, match="exactly 1"):
        two = _random_scans(0, 2)[0]
        merged = {k: two[0][k] + two[1][k] for k in two[0]}
        S.ScanStates.from_tallies([merged], ["a"], ["s"])


def test_module_does_not_import_torch() -> None:
    import subprocess
    import sys

    code = "import sys, reliocc.metrics.bootstrap; print('torch' in sys.modules)"
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "False"


# ------------------------------------------------------------------------- (e) the street jackknife t interval
def test_jackknife_rows_leave_out_one_street_each_in_sorted_order(states: S.ScanStates) -> None:
    rows = B.street_jackknife_counts(states.scans, states.streets)
    names = sorted(set(states.streets))
    assert rows.shape == (len(names), states.num_scans) and rows.dtype == np.int64
    for g, name in enumerate(names):
        assert [bool(w) for w in rows[g]] == [s != name for s in states.streets]
    order = np.random.default_rng(1).permutation(states.num_scans)
    shuffled = B.street_jackknife_counts([states.scans[i] for i in order], [states.streets[i] for i in order])
    assert (shuffled == rows[:, order]).all()  # columns follow the input, rows the sorted streets


def test_jackknife_of_a_mean_is_the_t_interval_on_street_means() -> None:
    rng = np.random.default_rng(3)
    values = rng.normal(size=(6, 4)) + rng.normal(size=(6, 1))  # 6 streets of 4 scans
    means = values.mean(1)
    left_out = np.array([np.delete(values, g, 0).mean() for g in range(6)])
    got = B.cluster_t_interval(values.mean(), left_out)
    half = 2.5706 * means.std(ddof=1) / math.sqrt(6)  # t_{0.975, 5}
    assert got.method == B.JACKKNIFE_T and got.street_df == 5 and got.seed_df == 0
    assert got.low == pytest.approx(values.mean() - half, abs=1e-4) and got.high == pytest.approx(values.mean() + half, abs=1e-4)
    assert B.jackknife_variance(left_out) == pytest.approx(means.var(ddof=1) / 6)
    # the p-value matches the interval: below 0.05 exactly where it excludes the null
    for null in (got.low - 1e-6, got.low + 1e-6, got.high + 1e-6, values.mean()):
        assert (got.p_value(null) < 0.05) == got.excludes(null), null
    assert got.p_value(values.mean()) == 1.0
    assert math.isnan(B.cluster_t_interval(0.5, np.array([0.5])).low)  # one street: no between-street variance


def test_disagreeing_seeds_widen_the_interval_by_banerjees_rule() -> None:
    left_out = np.array([0.50, 0.52, 0.49, 0.51, 0.50, 0.48])
    street = B.cluster_t_interval(0.5, left_out)
    agree = B.cluster_t_interval(0.5, left_out, seed_values=[0.5, 0.5, 0.5])
    disagree = B.cluster_t_interval(0.5, left_out, seed_values=[0.45, 0.5, 0.55])
    assert (agree.low, agree.high) == pytest.approx((street.low, street.high))
    seed_var = np.var([0.45, 0.5, 0.55], ddof=1) / 3
    half = math.sqrt(2.5706**2 * street.street_var + 4.3027**2 * seed_var)  # t_5 and t_2
    assert disagree.high - disagree.point == pytest.approx(half, abs=1e-4) and disagree.seed_df == 2
    assert disagree.high - disagree.low > street.high - street.low
    for null in (disagree.low - 1e-5, disagree.low + 1e-5, disagree.high + 1e-5):
        assert (disagree.p_value(null) < 0.05) == disagree.excludes(null), null
    assert math.isnan(B.cluster_t_interval(0.5, left_out, seed_values=[0.4, math.nan, 0.5]).low)


def test_paired_jackknife_of_identical_states_is_zero_and_of_a_better_model_resolved(states: S.ScanStates) -> None:
    shuffled = states.take(np.random.default_rng(2).permutation(states.num_scans))
    for metric in ("iou", "miou", "prr_sem", "ece_geo"):
        got = B.jackknife_difference(states, shuffled, metric)
        assert (got.point, got.low, got.high, got.p_value()) == (0.0, 0.0, 0.0, 1.0), metric
    good = S.ScanStates.from_tallies(*_random_scans(7, 12, noise=6.0), prr_bins=100)
    bad = S.ScanStates.from_tallies(*_random_scans(7, 12, noise=0.05), prr_bins=100)
    diff = B.jackknife_difference(good, bad, "miou")
    assert diff.low > 0 and B.verdict(diff, True) == "better" and diff.p_value() < 0.05
    points, left_out = B.street_jackknife(good, names=["miou"])
    assert points["miou"] == B.point_metrics(good, names=["miou"])["miou"]
    rows = B.street_jackknife_counts(good.scans, good.streets)
    assert (left_out["miou"] == B.replicate_metrics(good, rows, names=["miou"])["miou"]).all()
    assert B.jackknife_intervals(good, names=["miou"])["miou"].street_df == 3  # 4 streets


def test_student_t_quantiles_and_p_values() -> None:
    from reliocc.metrics.student_t import t_quantile, two_sided_p

    for df, expected in ((1, 12.7062), (2, 4.3027), (3, 3.1824), (5, 2.5706), (9, 2.2622), (30, 2.0423)):
        assert t_quantile(0.95, df) == pytest.approx(expected, abs=1e-4)
        assert two_sided_p(expected, df) == pytest.approx(0.05, abs=1e-5)
    assert two_sided_p(0.0, 4) == 1.0 and math.isnan(two_sided_p(math.nan, 4))
    assert two_sided_p(math.inf, 4) == 0.0


def test_coverage_of_the_chosen_interval_at_the_review_design() -> None:
    """G = 6 streets of 6 scans, ICC 0.7 (the review's y_ij = a_i + e_ij): the jackknife t covers 95 % within
    Monte Carlo error (1500 splits: se 0.56 %, band 3.5 se), the two-stage percentile bootstrap clearly less."""
    from reliocc.metrics.coverage import Design, simulate_coverage

    found = simulate_coverage(Design(streets=6, scans=6, icc=0.7, statistic="mean"), simulations=1500, seed=1,
                              methods=("jackknife-t", "percentile"), replicates=300)
    assert 0.93 <= found["jackknife-t"].coverage <= 0.97
    assert found["percentile"].coverage < 0.91 and found["percentile"].width < found["jackknife-t"].width
    seeded = simulate_coverage(Design(streets=6, scans=6, seeds=3, icc=0.7, statistic="difference"), simulations=1000,
                               seed=1, methods=("jackknife-t",))
    assert seeded["jackknife-t"].coverage >= 0.94  # Banerjee's rule is conservative


def test_one_way_icc_recovers_the_street_share() -> None:
    from reliocc.metrics.coverage import one_way_icc

    rng = np.random.default_rng(0)
    streets = [f"{i:02d}" for i in range(200) for _ in range(5)]
    values = np.repeat(rng.normal(0, math.sqrt(0.7), 200), 5) + rng.normal(0, math.sqrt(0.3), 1000)
    assert one_way_icc(values, streets) == pytest.approx(0.7, abs=0.06)
    assert math.isnan(one_way_icc(np.ones(3), ["a", "a", "a"]))
