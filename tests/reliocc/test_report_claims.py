"""The statistics a reviewer accepts, on a whole report built from specimen metrics and per-scan states: declared
families with Holm's adjustment, non-inferiority verdicts, the robustness claim as a paired difference of drops,
attribution of a drop by ablation runs, seeds as a level of the intervals, pairwise comparisons of Tables 4 and 5,
and MetaC's PRR kept out of the bold."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from reliocc.metrics.bootstrap import cluster_t_interval, street_jackknife
from reliocc.metrics.scan_states import read_states
from reliocc.report.build import ReportSettings, ReportSources, build_report
from reliocc.report.estimates import Difference
from reliocc.report.families import Families, holm
from tests.reliocc.report_specimen import (
    specimen_run,
    specimen_scans,
    write_specimen_run_with_states,
    write_specimen_train_log,
)

CONDITIONS = ("clean", "fog-strong", "rain-strong")
VARIANTS = ("fog-strong@clean-stereo", "fog-strong@clean-images")
SKILLS = {"baseline": 0.55, "reliocc": 0.7, "reliocc_abs": 0.6, "reliocc_rel": 0.65, "metac": 0.5}
SEEDS = {"baseline": (0, 1, 2), "reliocc": (0, 1, 2), "reliocc_abs": (0,), "reliocc_rel": (0,), "metac": (0,)}
STREETS, PER_STREET = 5, 2


def _strength(condition: str) -> float:
    from tests.reliocc.report_specimen import _strength as strength

    return 1.0 if condition == "clean" else strength(condition)


def settings() -> ReportSettings:
    return ReportSettings(figure_dpi=30, map_samples=0, map_condition="clean",
                          online_models=("baseline", "reliocc", "reliocc_abs", "reliocc_rel"), offline_methods=("metac",),
                          references=("prior",), conditions=CONDITIONS, seeds=(0,), extra_seeds=(1, 2),
                          extra_seed_models=("baseline", "reliocc"), attribution_models=("baseline", "reliocc"),
                          attribution_conditions=("fog-strong", "rain-strong"))


@pytest.fixture(scope="module")
def report(tmp_path_factory: pytest.TempPathFactory) -> dict:
    root = tmp_path_factory.mktemp("claims")
    rng = np.random.default_rng(22)
    scans, streets = specimen_scans(STREETS, PER_STREET)
    street_skill = rng.normal(0.0, 0.03, STREETS)  # streets differ, and so the intervals have a street part
    for model, skill in SKILLS.items():
        for seed in SEEDS[model]:
            seed_skill = skill + rng.normal(0.0, 0.02)
            names = CONDITIONS + (VARIANTS if model in ("baseline", "reliocc") else ())
            for condition in names:
                level = seed_skill * _strength(condition)
                skills = np.clip(level + np.repeat(street_skill, PER_STREET) + rng.normal(0, 0.02, len(scans)), 0.05, 0.98)
                metrics, states = specimen_run(rng, skills, scans, streets, sigma=model == "reliocc")
                if model == "metac":
                    metrics = dict(metrics, prr_sem=0.95, prr_geo=0.95)  # a PRR bought by sending voxels to uniform
                write_specimen_run_with_states(root / "metrics", root / "states", model, condition, metrics, states, seed)
            if model in ("baseline", "reliocc"):
                write_specimen_train_log(root / "train" / f"seed{seed}" / f"{model}.csv", ["ce"], 2, rng)
    metrics, states = specimen_run(rng, np.full(len(scans), 0.3), scans, streets)
    write_specimen_run_with_states(root / "metrics", root / "states", "prior", "clean", metrics, states)
    sources = ReportSources(metrics=root / "metrics", train=root / "train", samples=root / "samples", states=root / "states")
    result = build_report(sources, settings(), root / "out", repo=root, params_hash="h", params_path="p.yaml")
    return {"root": root, "result": result, "summary": json.loads(result.summary.read_text()),
            "readme": result.readme.read_text()}


def _left_out(root: Path, model: str, condition: str, metric: str) -> tuple[np.ndarray, list[float]]:
    """Seed-mean leave-one-street-out values and per-seed metrics-file values of one run."""
    loo, points = [], []
    for seed in SEEDS[model]:
        loo.append(street_jackknife(read_states(root / "states" / condition / f"seed{seed}" / f"{model}.npz"),
                                    names=[metric])[1][metric])
        doc = json.loads((root / "metrics" / condition / f"seed{seed}" / f"{model}.json").read_text())
        points.append(doc["metrics"][metric])
    return np.mean(loo, axis=0), points


def test_holm_against_a_hand_computed_case() -> None:
    # sorted 0.005, 0.01, 0.03, 0.04 -> 4 x 0.005, 3 x 0.01, 2 x 0.03, max(0.06, 1 x 0.04)
    assert holm([0.01, 0.04, 0.03, 0.005]) == pytest.approx([0.03, 0.06, 0.06, 0.02])
    assert holm([0.5, math.nan]) == [1.0, 1.0] and holm([0.2, 0.6]) == pytest.approx([0.4, 0.6]) and holm([]) == []

    def diff(metric: str, p: float, verdict: str = "better", kind: str = "difference") -> Difference:
        return Difference(candidate=("reliocc", "clean"), reference=("baseline", "clean"), metric=metric, kind=kind,
                          value=0.1, low=0.05, high=0.15, verdict=verdict, p=p)

    tests = [diff("prr_sem", 0.01), diff("ece_sem", 0.04), diff("prr_geo", 0.03), diff("ece_geo", 0.005),
             diff("iou", 0.02, "non-inferior", "non-inferiority")]
    families = Families({"primary": tests}, alpha=0.05)
    adjusted = [families.get(t) for t in tests]
    # sorted 0.005, 0.01, 0.02, 0.03, 0.04 -> 0.025, 0.04, 0.06, 0.06, 0.06
    assert [a.adjusted_p for a in adjusted] == pytest.approx([0.04, 0.06, 0.06, 0.025, 0.06])
    assert [a.adjusted_verdict for a in adjusted] == ["better", "not resolved", "not resolved", "better", "inconclusive"]
    assert families.family_of(diff("miou", 0.01)) == "exploratory"
    block = families.as_dict()["primary"]
    assert (block["tests"], block["resolved"], block["resolved_after_adjustment"]) == (5, 5, 2)


def test_summary_has_the_new_blocks_and_seeds_for_the_claims_models(report: dict) -> None:
    summary = report["summary"]
    assert summary["schema"] == "reliocc-report/4"
    for key in ("families", "non_inferiority", "robustness_claim", "attribution", "pairwise", "variants", "intervals"):
        assert summary[key], key
    seeds = summary["intervals"]["seeds"]
    assert seeds["baseline"] == [0, 1, 2] and seeds["reliocc"] == [0, 1, 2] and seeds["metac"] == [0]
    assert summary["metrics"]["reliocc"]["clean"]["iou"]["seeds"]["n"] == 3
    assert "seeds" not in summary["metrics"]["reliocc_abs"]["clean"]["iou"]
    primary = summary["families"]["primary"]
    assert primary["tests"] == 6
    kinds = {(m["metric"], m["kind"]) for m in primary["members"]}
    assert kinds == {("prr_sem", "difference"), ("ece_sem", "difference"), ("prr_geo", "difference"),
                     ("ece_geo", "difference"), ("miou", "non-inferiority"), ("iou", "non-inferiority")}
    for member in primary["members"]:
        assert member["family"] == "primary" and member["adjusted_p"] >= member["p"]
        assert member["seeds"] == {"n": 3}
    secondary = summary["families"]["secondary"]
    assert secondary["tests"] == 2 * 6 + 6 * (2 + 1)  # claim at 2 conditions + robustness at 2 conditions and the mean
    families = {d["family"] for d in summary["differences"]}
    assert families == {"primary", "secondary", "exploratory"}
    margins = summary["non_inferiority"]["margins"]
    assert margins == {"iou": {"margin": 0.007, "scale": "absolute"}, "miou": {"margin": 0.05, "scale": "relative"}}
    ni = summary["non_inferiority"]["tests"]
    assert {t["verdict"] for t in ni} <= {"non-inferior", "inferior", "inconclusive"}
    abs_iou = next(t for t in ni if t["candidate"]["model"] == "reliocc_abs" and t["metric"] == "iou")
    assert abs_iou["family"] == "exploratory" and abs_iou["one_seed"] == ["reliocc_abs"]


def test_the_difference_of_drops_is_paired_over_both_models_and_conditions(report: dict) -> None:
    root, block = report["root"], report["summary"]["robustness_claim"]
    assert (block["candidate"], block["reference"]) == ("reliocc", "baseline")
    entry = block["conditions"]["fog-strong"]["iou"]
    parts = {(m, c): _left_out(root, m, c, "iou") for m in ("reliocc", "baseline") for c in ("clean", "fog-strong")}
    loo = ((parts[("reliocc", "fog-strong")][0] - parts[("reliocc", "clean")][0])
           - (parts[("baseline", "fog-strong")][0] - parts[("baseline", "clean")][0]))
    per_seed = [(parts[("reliocc", "fog-strong")][1][k] - parts[("reliocc", "clean")][1][k])
                - (parts[("baseline", "fog-strong")][1][k] - parts[("baseline", "clean")][1][k]) for k in range(3)]
    expected = cluster_t_interval(float(np.mean(per_seed)), loo, seed_values=per_seed)
    assert entry["value"] == pytest.approx(np.mean(per_seed))
    assert (entry["low"], entry["high"]) == pytest.approx((expected.low, expected.high), rel=1e-9)
    assert entry["candidate_drop"] == pytest.approx(np.mean(parts[("reliocc", "fog-strong")][1])
                                                    - np.mean(parts[("reliocc", "clean")][1]))
    assert entry["verdict"] in ("degrades less", "degrades more", "not resolved")
    assert entry["family"] == "secondary" and "adjusted_verdict" in entry
    mean = block["mean"]["iou"]
    rain = block["conditions"]["rain-strong"]["iou"]
    assert mean["value"] == pytest.approx((entry["value"] + rain["value"]) / 2)
    assert "ece_sem" in block["mean"] and "precision" in block["mean"]  # every metric, not only the paper's six
    readme = report["readme"]
    section = readme.split("## Robustness claim (paper Fig. 4)")[1].split("\n## ")[0]
    assert "| **mean** |" in section and "| fog-strong |" in section


def test_attribution_parts_add_up_with_the_interaction_and_name_the_depth(report: dict) -> None:
    block = report["summary"]["attribution"]
    assert set(block) == {"baseline", "reliocc"} and set(block["baseline"]) == {"fog-strong"}  # rain has no variants
    entry = block["baseline"]["fog-strong"]["iou"]
    total = entry["images"]["value"] + entry["depth"]["value"] + entry["interaction"]["value"]
    assert entry["total"]["value"] == pytest.approx(total, abs=1e-12)
    assert entry["depth"]["value"] < entry["images"]["value"] < 0.02  # the specimen world loses mostly depth
    assert entry["depth"]["verdict"] == "worse" and entry["cause"].startswith("depth")
    assert entry["depth"]["low"] < entry["depth"]["value"] < entry["depth"]["high"]
    assert report["summary"]["variants"]["baseline"]["fog-strong@clean-stereo"]["iou"]["low"] is not None
    readme = report["readme"]
    assert "### What a drop is due to: images or stereo depth" in readme
    assert "| `baseline` | fog-strong | IoU |" in readme
    reading = report["summary"]["reading"]["corruption"]["conditions"]["fog-strong"]
    assert "attribution" in reading["reading"] and reading["causes"]["iou"] == entry["cause"]
    missing = report["result"].missing
    assert any("rain-strong@clean-stereo" in m for m in missing)  # expected, absent: listed
    assert not any("fog-strong@clean-images" in m and "data fingerprint" not in m for m in missing)


def test_pairwise_comparisons_of_the_ablation_rows(report: dict) -> None:
    pairs = report["summary"]["pairwise"]["ablation_online"]
    rows = ("baseline", "reliocc_abs", "reliocc_rel", "reliocc")
    assert len(pairs) == 6 * 4  # 4 rows: 6 pairs x 4 reliability columns
    found = {(d["reference"]["model"], d["candidate"]["model"], d["metric"]) for d in pairs}
    assert ("baseline", "reliocc", "prr_sem") in found and ("reliocc_abs", "reliocc_rel", "ece_geo") in found
    assert all(rows.index(r) < rows.index(c) for r, c, _ in found)
    assert all({"p", "verdict", "family", "low", "high"} <= set(d) for d in pairs)


def test_metac_prr_is_marked_and_never_bold(report: dict) -> None:
    table3 = report["readme"].split("## Offline calibration of the frozen baseline (paper Table 3)")[1].split("\n## ")[0]
    row = next(line for line in table3.splitlines() if "(`metac`)" in line)
    assert "95.00" in row and "\u2020" in row and "**95.00" not in row
    assert "\u2020 MetaC sends the voxels it rejects to the uniform distribution" in table3  # the catalog's reason
    assert "(measured: per-scan confusion of the states); never bold, ranked or compared." in table3
    assert report["summary"]["argmax"]["metac"]["clean"] == {
        "base": "baseline", "status": "changed", "evidence": "per-scan confusion of the states",
        "detail": report["summary"]["argmax"]["metac"]["clean"]["detail"]}
    table4 = report["readme"].split("## Ablation of online uncertainty learning (paper Table 4)")[1].split("\n## ")[0]
    assert ("Training seeds: 3 training seeds (0, 1, 2) for `baseline`, `reliocc`; one training seed (0) for "
            "`reliocc_abs`, `reliocc_rel`.") in table4  # the one-seed rows are named where they appear


def test_the_seeds_of_the_claim_are_a_level_of_its_interval(report: dict) -> None:
    root, summary = report["root"], report["summary"]
    member = next(m for m in summary["families"]["primary"]["members"] if m["metric"] == "prr_geo")
    loo_r, seeds_r = _left_out(root, "reliocc", "clean", "prr_geo")
    loo_b, seeds_b = _left_out(root, "baseline", "clean", "prr_geo")
    per_seed = [a - b for a, b in zip(seeds_r, seeds_b)]
    with_seeds = cluster_t_interval(float(np.mean(per_seed)), loo_r - loo_b, seed_values=per_seed)
    streets_only = cluster_t_interval(float(np.mean(per_seed)), loo_r - loo_b)
    assert (member["low"], member["high"]) == pytest.approx((with_seeds.low, with_seeds.high), rel=1e-9)
    assert member["high"] - member["low"] > streets_only.high - streets_only.low
    assert member["p"] == pytest.approx(with_seeds.p_value(), rel=1e-6)


def test_rebuild_is_byte_identical(report: dict) -> None:
    root, out = report["root"], report["root"] / "out"
    before = {name: (out / name).read_bytes() for name in ("README.md", "summary.json")}
    sources = ReportSources(metrics=root / "metrics", train=root / "train", samples=root / "samples", states=root / "states")
    build_report(sources, settings(), out, repo=root, params_hash="h", params_path="p.yaml")
    assert {name: (out / name).read_bytes() for name in ("README.md", "summary.json")} == before


def test_the_field_metrics_corruption_summary_and_recompute_facts_in_the_summary(report: dict) -> None:
    summary = report["summary"]
    base = summary["metrics"]["baseline"]["clean"]
    for key in ("nll_sem", "brier_geo", "ece_adaptive_sem_occupied", "auroc_sem", "fpr95_geo", "aurc_sem",
                "eaurc_sem_occupied", "ece_classwise_sem", "ece_by_range_35_inf_geo", "prr_relis_sem"):
        assert base[key]["low"] <= base[key]["value"] <= base[key]["high"], key  # every metric has an interval
    block = summary["corruption_summary"]
    assert block["corruptions"] == {"fog": ["fog-strong"], "rain": ["rain-strong"]}
    mce = block["models"]["baseline"]["mce"]["miou"]
    assert mce["value"] == 1.0 and mce["verdict"] == "not resolved"
    ours = block["models"]["reliocc"]
    assert ours["mce"]["iou"]["low"] < ours["mce"]["iou"]["value"] < ours["mce"]["iou"]["high"]
    assert set(ours["ce"]) == {"fog", "rain"} and set(ours["rr"]) == {"fog", "rain"}
    recompute = summary["intervals"]["states_recompute"]
    assert "prr_sem" in recompute["coarsened"] and "nll_sem" in recompute["exact"]
    assert recompute["prr_bins"] == [{"metrics_file": 200, "states": 100}]
    offsets = recompute["max_offset"]
    assert offsets["prr_geo"]["absolute"] > 0.5  # MetaC's file PRR is not its states' (set to 95 % above): it shows
    assert all(v["absolute"] < 0.05 for k, v in offsets.items() if k not in ("prr_sem", "prr_geo"))  # 200 -> 100 bins
    assert summary["argmax"]["reliocc"]["clean"]["status"] == "other network"
    prr = [d for d in summary["differences"] if d["metric"] == "prr_sem" and d["candidate"]["model"] == "metac"
           and d["reference"]["model"] == "baseline"]
    assert prr and all(d["error_sets"] == "differ" and d["comparable"] is False for d in prr)
