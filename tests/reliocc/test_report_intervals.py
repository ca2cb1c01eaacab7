"""Bootstrap intervals in the report, on states built from real ``tally_batch`` tallies: every number gets an
interval, paired differences agree with ``metrics.bootstrap``, verdicts say "better" only where resolved,
missing or stale states are listed, and several training seeds combine the bootstrap with a t-interval."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from reliocc.metrics.bootstrap import bootstrap_counts, paired_difference, paired_ratio, percentile_interval
from reliocc.metrics.bootstrap import replicate_metrics
from reliocc.report.catalog import ONLINE_TABLE, SCALAR_METRICS
from reliocc.report.estimates import BETTER, NOT_RESOLVED, WORSE, Estimate
from reliocc.report.inputs import ReportInputs, RunRecord
from reliocc.report.intervals import STREAM, BootstrapSettings, Stats
from reliocc.report.seeds import mean_record, t_interval, t_quantile
from reliocc.report.tables import method_table
from reliocc.report.verdicts import BootstrapJudge, Comparison
from tests.reliocc.report_specimen import SPECIMEN_ROLES, specimen_run, specimen_scans

SETTINGS = BootstrapSettings(replicates=300, seed=3, level=0.95)
SCANS, STREETS = specimen_scans(2, 3)


def run_of(rng: np.random.Generator, skills, sigma: bool = False, grid: tuple[int, int, int] = (8, 8, 4)):
    skills = np.full(len(SCANS), skills) if np.isscalar(skills) else np.asarray(skills)
    return specimen_run(rng, skills, SCANS, STREETS, sigma=sigma, grid=grid)


def inputs_with(runs: dict, seeds: tuple[int, ...] = (0,)) -> tuple[ReportInputs, dict]:
    """Inputs and states from {(model, condition): {seed: (metrics, states)}} (seed None: a reference)."""
    inputs = ReportInputs(roles=SPECIMEN_ROLES, seeds=seeds)
    states = {}
    for (model, condition), by_seed in runs.items():
        records = {k: RunRecord(model=model, condition=condition, metrics=m, run={}, path=Path("x.json"))
                   for k, (m, _) in by_seed.items()}
        inputs.seed_runs[(model, condition)] = records
        inputs.runs[(model, condition)] = mean_record(records, SCALAR_METRICS)
        states[(model, condition)] = {k: s for k, (_, s) in by_seed.items()}
    return inputs, states


@pytest.fixture(scope="module")
def two_heads() -> dict:
    rng = np.random.default_rng(11)
    weak, strong, same = run_of(rng, 0.4), run_of(rng, 0.9, sigma=True), None
    same = weak  # an identical copy of the weak head under another name
    clean_fog = run_of(rng, 0.35)
    runs = {("baseline", "clean"): {0: weak}, ("hau", "clean"): {0: same}, ("reliocc", "clean"): {0: strong},
            ("baseline", "fog-strong"): {0: clean_fog}}
    inputs, states = inputs_with(runs)
    return {"inputs": inputs, "states": states, "stats": Stats(inputs, states, SETTINGS)}


def test_identical_heads_differ_by_exactly_zero_and_are_not_resolved(two_heads: dict) -> None:
    stats = two_heads["stats"]
    for metric in ("iou", "miou", "prr_sem", "ece_sem"):
        d = stats.difference(("hau", "clean"), ("baseline", "clean"), metric)
        assert (d.value, d.low, d.high, d.verdict) == (0.0, 0.0, 0.0, NOT_RESOLVED)


def test_a_clearly_better_head_is_better_and_matches_paired_difference(two_heads: dict) -> None:
    stats, states = two_heads["stats"], two_heads["states"]
    a, b = states[("reliocc", "clean")][0], states[("baseline", "clean")][0]
    counts = bootstrap_counts(a.scans, a.streets, SETTINGS.replicates, SETTINGS.seed, stream=STREAM)
    for metric in ("iou", "miou", "prr_sem", "ece_sem"):
        d = stats.difference(("reliocc", "clean"), ("baseline", "clean"), metric)
        reference = paired_difference(a, b, counts, metric, level=SETTINGS.level)
        assert (d.low, d.high) == (reference.low, reference.high)  # the difference of cached replicate arrays
    for metric in ("iou", "miou"):
        d = stats.difference(("reliocc", "clean"), ("baseline", "clean"), metric)
        assert d.verdict == BETTER and d.low > 0
        assert stats.difference(("baseline", "clean"), ("reliocc", "clean"), metric).verdict == WORSE
    judge = BootstrapJudge(stats=stats)
    c = Comparison(metric="iou", reference=("baseline", "clean"), candidate=("reliocc", "clean"),
                   reference_value=stats.quantity(("baseline", "clean"), "iou").point,
                   candidate_value=stats.quantity(("reliocc", "clean"), "iou").point)
    assert judge.verdict(c) == BETTER and judge.accuracy_held(c) is True
    assert judge.differences()[0]["verdict"] == BETTER and judge.differences()[0]["low"] > 0


def test_every_metric_has_an_interval_and_rates_match_paired_ratio(two_heads: dict) -> None:
    stats, states, inputs = two_heads["stats"], two_heads["states"], two_heads["inputs"]
    for metric in SCALAR_METRICS:
        value = stats.value(("reliocc", "clean"), metric)
        assert value.has_interval, metric
        assert value.value == pytest.approx(inputs.runs[("reliocc", "clean")].value(metric))
        assert value.value - value.half_width <= value.low and value.high <= value.value + value.half_width
    assert not stats.value(("baseline", "clean"), "prr_sem_sigma").has_interval  # no sigma: not a metric of it
    fog, clean = states[("baseline", "fog-strong")][0], states[("baseline", "clean")][0]
    counts = bootstrap_counts(fog.scans, fog.streets, SETTINGS.replicates, SETTINGS.seed, stream=STREAM)
    rate = stats.ratio(("baseline", "fog-strong"), ("baseline", "clean"), "iou")
    reference = paired_ratio(fog, clean, counts, "iou")
    assert rate.kind == "ratio" and (rate.low, rate.high) == (reference.low, reference.high)
    assert stats.estimate(stats.rate("baseline", "fog-strong", "iou")).low == reference.low
    mrr = stats.estimate(stats.mean_rate("baseline", ["fog-strong"], "iou"))
    assert (mrr.low, mrr.high) == (reference.low, reference.high)


def test_tables_print_intervals_and_bold_only_the_resolved_best(two_heads: dict) -> None:
    table = method_table(ONLINE_TABLE, two_heads["inputs"], stats=two_heads["stats"]).render()
    rows = {line.split("`")[1]: line for line in table.splitlines()[2:]}
    iou = two_heads["stats"].value(("reliocc", "clean"), "iou")
    assert f"**{100 * iou.value:.2f} \u00b1 {100 * iou.half_width:.2f}**" in rows["reliocc"]
    assert "**" not in rows["baseline"] and "\u00b1" in rows["baseline"]
    tied = dict(two_heads["inputs"].runs)
    inputs = ReportInputs(roles=SPECIMEN_ROLES, runs={k: v for k, v in tied.items() if k[0] != "reliocc"},
                          seed_runs=dict(two_heads["inputs"].seed_runs))
    table = method_table(ONLINE_TABLE, inputs, stats=Stats(inputs, two_heads["states"], SETTINGS)).render()
    assert "**" not in table and "\u00b1" in table  # baseline and its identical copy: a tie, nothing resolved


def test_missing_and_stale_states_give_numbers_without_intervals(two_heads: dict) -> None:
    inputs, states = two_heads["inputs"], dict(two_heads["states"])
    states.pop(("hau", "clean"))
    states[("reliocc", "clean")] = states[("baseline", "clean")]  # another head's states: they do not match
    stats = Stats(inputs, states, SETTINGS)
    value = stats.value(("hau", "clean"), "miou")
    assert value.value == pytest.approx(inputs.runs[("hau", "clean")].value("miou")) and not value.has_interval
    assert value.text() == f"{100 * value.value:.2f}"
    d = stats.difference(("hau", "clean"), ("baseline", "clean"), "miou")
    assert d.verdict == NOT_RESOLVED and math.isnan(d.low) and d.as_dict()["low"] is None
    assert not stats.value(("reliocc", "clean"), "iou").has_interval
    assert stats.absent == [{"model": "hau", "condition": "clean", "seeds": [0]}]
    assert len(stats.problems) == 1 and "`reliocc` under `clean`: states do not match the metrics file" in stats.problems[0]


def test_t_quantiles_and_interval() -> None:
    for df, expected in ((1, 12.7062), (2, 4.3027), (3, 3.1824), (4, 2.7764), (9, 2.2622), (30, 2.0423)):
        assert t_quantile(0.95, df) == pytest.approx(expected, abs=1e-4)
    assert t_quantile(0.90, 5) == pytest.approx(2.0150, abs=1e-4)
    low, high = t_interval([1.0, 2.0, 3.0], 0.95)
    assert (low + high) / 2 == pytest.approx(2.0) and (high - low) / 2 == pytest.approx(4.3027 / math.sqrt(3), abs=1e-4)
    assert all(math.isnan(x) for x in t_interval([1.0], 0.95))


def _seeded(rng, candidate_skills, reference_skill=0.6, grid=(8, 8, 4)):
    """Three seeds: the reference at ``reference_skill`` everywhere, the candidate at ``candidate_skills[k]``."""
    runs = {("baseline", "clean"): {}, ("reliocc", "clean"): {}}
    for seed, skills in enumerate(candidate_skills):
        runs[("baseline", "clean")][seed] = run_of(rng, reference_skill, grid=grid)
        runs[("reliocc", "clean")][seed] = run_of(rng, skills, grid=grid)
    inputs, states = inputs_with(runs, seeds=(0, 1, 2))
    return inputs, states, Stats(inputs, states, SETTINGS)


def test_three_seeds_give_the_mean_its_spread_and_the_interval_of_the_seed_mean() -> None:
    inputs, states, stats = _seeded(np.random.default_rng(5), [0.9, 0.85, 0.8])
    values = [inputs.seed_runs[("reliocc", "clean")][k].value("miou") for k in range(3)]
    estimate = stats.value(("reliocc", "clean"), "miou")
    assert estimate.value == pytest.approx(np.mean(values))
    spread = estimate.spread.as_dict()
    assert spread["sd"] == pytest.approx(np.std(values, ddof=1)) and spread["n"] == 3
    assert (spread["min"], spread["max"]) == (min(values), max(values))
    scans, streets = states[("reliocc", "clean")][0].scans, states[("reliocc", "clean")][0].streets
    counts = bootstrap_counts(scans, streets, SETTINGS.replicates, SETTINGS.seed, stream=STREAM)
    per_seed = [replicate_metrics(states[("reliocc", "clean")][k], counts, names=["miou"])["miou"] for k in range(3)]
    expected = percentile_interval(estimate.value, np.mean(per_seed, axis=0), SETTINGS.level)
    assert (estimate.low, estimate.high) == (expected.low, expected.high)
    assert f"(sd {100 * spread['sd']:.2f})" in estimate.text()
    assert stats.difference(("reliocc", "clean"), ("baseline", "clean"), "miou").verdict == BETTER  # both agree


def test_consistent_seeds_but_a_bootstrap_crossing_zero_is_not_resolved() -> None:
    """Better on one street, worse on the other, the same in every seed: the seeds agree, the streets do not."""
    mixed = [0.95] * 3 + [0.4] * 3
    inputs, _, stats = _seeded(np.random.default_rng(8), [mixed, mixed, mixed], grid=(16, 16, 8))
    d = stats.difference(("reliocc", "clean"), ("baseline", "clean"), "iou")
    assert d.seeds == 3 and d.t_low > 0  # every seed's difference is positive and close to the others
    assert d.low < 0 < d.high  # resampling the streets: sometimes only the one where it is worse
    assert d.verdict == NOT_RESOLVED


def test_a_resolved_bootstrap_with_inconsistent_seeds_is_not_resolved() -> None:
    """One seed far better everywhere, two slightly worse: the seed mean is resolved, the seeds are not."""
    inputs, _, stats = _seeded(np.random.default_rng(9), [0.97, 0.55, 0.55])
    d = stats.difference(("reliocc", "clean"), ("baseline", "clean"), "iou")
    per_seed = [inputs.seed_runs[("reliocc", "clean")][k].value("iou") - inputs.seed_runs[("baseline", "clean")][k].value("iou")
                for k in range(3)]
    assert per_seed[0] > 0 > max(per_seed[1:])
    assert d.low > 0 and d.t_low < 0 < d.t_high
    assert d.verdict == NOT_RESOLVED
    assert d.as_dict()["seeds"]["n"] == 3


def test_estimate_text_and_half_width() -> None:
    assert Estimate(value=0.4472, low=0.43, high=0.46).text() == "44.72 \u00b1 1.72"  # the larger side
    assert Estimate(value=0.4472).text() == "44.72"
    assert Estimate(value=math.nan, low=0.1, high=0.2).text() == "\u2013"


def test_per_class_ious_equal_functional_class_iou(two_heads: dict) -> None:
    from reliocc.classes import CLASS_NAMES
    from reliocc.metrics.functional import class_iou
    from reliocc.report.intervals import _class_ious, class_iou_key

    states = two_heads["states"][("reliocc", "clean")][0]
    rows = bootstrap_counts(states.scans, states.streets, 50, 0)
    found = _class_ious(states, rows)
    for r in range(rows.shape[0]):
        expected = class_iou(np.tensordot(rows[r], states.confusion, axes=1))[0]
        assert [found[class_iou_key(n)][r] for n in CLASS_NAMES[1:]] == list(expected[1:])
    value = two_heads["stats"].value(("reliocc", "clean"), class_iou_key("car"))
    assert value.has_interval and value.value == two_heads["inputs"].runs[("reliocc", "clean")].metrics["per_class_iou"]["car"]
