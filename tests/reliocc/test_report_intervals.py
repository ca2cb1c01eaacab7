"""Street-jackknife t intervals in the report, on states built from real ``tally_batch`` tallies: every number gets
an interval, paired differences agree with ``metrics.bootstrap``, verdicts say "better" only where resolved,
missing or stale states are listed, and several training seeds add their variance to the interval."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from reliocc.metrics.bootstrap import cluster_t_interval, jackknife_difference, street_jackknife
from reliocc.report.catalog import ONLINE_TABLE, SCALAR_METRICS
from reliocc.report.estimates import BETTER, NOT_RESOLVED, WORSE, Estimate
from reliocc.report.inputs import ReportInputs, RunRecord
from reliocc.report.intervals import IntervalSettings, Stats
from reliocc.report.seeds import mean_record
from reliocc.report.tables import method_table
from reliocc.report.verdicts import BootstrapJudge, Comparison
from tests.reliocc.report_specimen import SPECIMEN_ROLES, specimen_run, specimen_scans

SETTINGS = IntervalSettings(level=0.95)
SCANS, STREETS = specimen_scans(4, 2)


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
    stats, states, inputs = two_heads["stats"], two_heads["states"], two_heads["inputs"]
    a, b = states[("reliocc", "clean")][0], states[("baseline", "clean")][0]
    for metric in ("iou", "miou", "prr_sem", "ece_sem"):
        d = stats.difference(("reliocc", "clean"), ("baseline", "clean"), metric)
        reference = jackknife_difference(a, b, metric, level=SETTINGS.level)
        point = inputs.runs[("reliocc", "clean")].value(metric) - inputs.runs[("baseline", "clean")].value(metric)
        assert d.value == pytest.approx(point)  # the metrics files' values, the states' spread
        assert (d.high - d.low) / 2 == pytest.approx((reference.high - reference.low) / 2, rel=1e-12)
        if metric in ("iou", "miou"):  # exact in states and files alike (the PRRs differ by the bin coarsening)
            assert d.p == pytest.approx(reference.p_value(), rel=1e-9)
    for metric in ("iou", "miou"):
        d = stats.difference(("reliocc", "clean"), ("baseline", "clean"), metric)
        assert d.verdict == BETTER and d.low > 0 and d.p < 0.05
        assert stats.difference(("baseline", "clean"), ("reliocc", "clean"), metric).verdict == WORSE
    judge = BootstrapJudge(stats=stats)
    c = Comparison(metric="iou", reference=("baseline", "clean"), candidate=("reliocc", "clean"),
                   reference_value=stats.quantity(("baseline", "clean"), "iou").point,
                   candidate_value=stats.quantity(("reliocc", "clean"), "iou").point)
    assert judge.verdict(c) == BETTER and judge.accuracy_held(c) is True
    assert judge.non_inferiority(c).verdict == "non-inferior"
    found = [d for d in judge.differences() if d["kind"] == "difference" and d["metric"] == "iou"]
    assert found[0]["verdict"] == BETTER and found[0]["low"] > 0


def test_every_metric_has_an_interval_and_rates_match_the_paired_ratio(two_heads: dict) -> None:
    stats, states, inputs = two_heads["stats"], two_heads["states"], two_heads["inputs"]
    for metric in SCALAR_METRICS:
        value = stats.value(("reliocc", "clean"), metric)
        assert value.has_interval, metric
        assert value.value == pytest.approx(inputs.runs[("reliocc", "clean")].value(metric))
        assert value.value - value.half_width <= value.low and value.high <= value.value + value.half_width
    assert not stats.value(("baseline", "clean"), "prr_sem_sigma").has_interval  # no sigma: not a metric of it
    fog, clean = states[("baseline", "fog-strong")][0], states[("baseline", "clean")][0]
    _, a = street_jackknife(fog, names=["iou"])
    _, b = street_jackknife(clean, names=["iou"])
    point = inputs.runs[("baseline", "fog-strong")].value("iou") / inputs.runs[("baseline", "clean")].value("iou")
    reference = cluster_t_interval(point, a["iou"] / b["iou"])
    rate = stats.ratio(("baseline", "fog-strong"), ("baseline", "clean"), "iou")
    assert rate.kind == "ratio" and (rate.low, rate.high) == pytest.approx((reference.low, reference.high), rel=1e-12)
    assert stats.estimate(stats.rate("baseline", "fog-strong", "iou")).low == pytest.approx(reference.low, rel=1e-12)
    mrr = stats.estimate(stats.mean_rate("baseline", ["fog-strong"], "iou"))
    assert (mrr.low, mrr.high) == pytest.approx((reference.low, reference.high), rel=1e-12)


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


def _seeded(rng, candidate_skills, reference_skill=0.6, grid=(8, 8, 4)):
    """Three seeds: the reference at ``reference_skill`` everywhere, the candidate at ``candidate_skills[k]``."""
    runs = {("baseline", "clean"): {}, ("reliocc", "clean"): {}}
    for seed, skills in enumerate(candidate_skills):
        runs[("baseline", "clean")][seed] = run_of(rng, reference_skill, grid=grid)
        runs[("reliocc", "clean")][seed] = run_of(rng, skills, grid=grid)
    inputs, states = inputs_with(runs, seeds=(0, 1, 2))
    return inputs, states, Stats(inputs, states, SETTINGS)


def test_three_seeds_give_the_mean_its_spread_and_an_interval_with_the_seed_variance() -> None:
    inputs, states, stats = _seeded(np.random.default_rng(5), [0.9, 0.85, 0.8])
    values = [inputs.seed_runs[("reliocc", "clean")][k].value("miou") for k in range(3)]
    estimate = stats.value(("reliocc", "clean"), "miou")
    assert estimate.value == pytest.approx(np.mean(values))
    spread = estimate.spread.as_dict()
    assert spread["sd"] == pytest.approx(np.std(values, ddof=1)) and spread["n"] == 3
    assert (spread["min"], spread["max"]) == (min(values), max(values))
    left_out = np.mean([street_jackknife(states[("reliocc", "clean")][k], names=["miou"])[1]["miou"] for k in range(3)],
                       axis=0)
    expected = cluster_t_interval(estimate.value, left_out, seed_values=values)
    assert (estimate.low, estimate.high) == pytest.approx((expected.low, expected.high), rel=1e-12)
    assert expected.seed_df == 2 and expected.seed_var == pytest.approx(np.var(values, ddof=1) / 3)
    assert f"(sd {100 * spread['sd']:.2f})" in estimate.text()
    d = stats.difference(("reliocc", "clean"), ("baseline", "clean"), "miou")
    assert d.verdict == BETTER and d.seeds == 3


def test_consistent_seeds_but_streets_that_disagree_are_not_resolved() -> None:
    """Better on two streets, worse on the two others, the same in every seed: the seeds agree, the streets do not."""
    mixed = [0.95] * 4 + [0.4] * 4
    inputs, _, stats = _seeded(np.random.default_rng(8), [mixed, mixed, mixed], grid=(16, 16, 8))
    d = stats.difference(("reliocc", "clean"), ("baseline", "clean"), "iou")
    per_seed = [inputs.seed_runs[("reliocc", "clean")][k].value("iou") - inputs.seed_runs[("baseline", "clean")][k].value("iou")
                for k in range(3)]
    assert d.seeds == 3 and min(per_seed) > 0  # every seed's difference is positive
    assert d.low < 0 < d.high and d.verdict == NOT_RESOLVED


def test_disagreeing_seeds_widen_the_interval_until_it_is_not_resolved() -> None:
    """One seed far better everywhere, two slightly worse: the seed mean is resolved on the streets alone, not once the
    seed variance is in."""
    inputs, states, stats = _seeded(np.random.default_rng(9), [0.97, 0.55, 0.55])
    d = stats.difference(("reliocc", "clean"), ("baseline", "clean"), "iou")
    per_seed = [inputs.seed_runs[("reliocc", "clean")][k].value("iou") - inputs.seed_runs[("baseline", "clean")][k].value("iou")
                for k in range(3)]
    assert per_seed[0] > 0 > max(per_seed[1:])
    left_out = [street_jackknife(states[(m, "clean")][k], names=["iou"])[1]["iou"] for m in ("reliocc", "baseline")
                for k in range(3)]
    streets_only = cluster_t_interval(d.value, np.mean(left_out[:3], axis=0) - np.mean(left_out[3:], axis=0))
    assert streets_only.low > 0  # the streets alone would resolve it
    assert d.low < 0 < d.high and d.verdict == NOT_RESOLVED and d.high - d.low > streets_only.high - streets_only.low
    assert d.as_dict()["seeds"]["n"] == 3


def test_a_one_seed_model_is_named_in_its_comparisons() -> None:
    rng = np.random.default_rng(4)
    runs = {("baseline", "clean"): {k: run_of(rng, 0.5) for k in range(3)}, ("hau", "clean"): {0: run_of(rng, 0.6)}}
    inputs, states = inputs_with(runs, seeds=(0,))
    stats = Stats(inputs, states, SETTINGS)
    d = stats.difference(("hau", "clean"), ("baseline", "clean"), "iou")
    assert d.one_seed == ("hau",) and d.seeds == 3 and d.as_dict()["one_seed"] == ["hau"]
    assert stats.difference(("baseline", "clean"), ("baseline", "clean"), "iou").one_seed == ()


def test_estimate_text_and_half_width() -> None:
    assert Estimate(value=0.4472, low=0.43, high=0.46).text() == "44.72 \u00b1 1.72"  # the larger side
    assert Estimate(value=0.4472).text() == "44.72"
    assert Estimate(value=math.nan, low=0.1, high=0.2).text() == "\u2013"


def test_per_class_ious_equal_functional_class_iou(two_heads: dict) -> None:
    from reliocc.classes import CLASS_NAMES
    from reliocc.metrics.bootstrap import bootstrap_counts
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
