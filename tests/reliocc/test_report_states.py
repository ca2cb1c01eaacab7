"""The whole report from metrics files with per-scan states on disk: intervals in the tables, the summary and
the robustness figure, byte-identical rebuilds, missing states listed, and the seed layout (seed<k>/ folders,
references without seed) read with mean and spread over seeds."""

from __future__ import annotations

import json
import math
from pathlib import Path

import matplotlib.pyplot as plt
import numpy as np
import pytest

from reliocc.report.build import ReportSettings, ReportSources, build_report
from reliocc.report.figures import robustness
from reliocc.report.inputs import gather_inputs
from reliocc.report.intervals import IntervalSettings, Stats
from tests.reliocc.report_specimen import (
    SPECIMEN_ROLES,
    write_specimen_train_log,
    write_specimen_tree_with_states,
)

CONDITIONS = ("clean", "fog-strong")
SKILLS = {"baseline": 0.5, "reliocc": 0.8, "reliocc_cal": 0.5}


def settings(seeds=(0,)) -> ReportSettings:
    return ReportSettings(figure_dpi=30, map_samples=0, map_condition="clean", online_models=("baseline", "reliocc"),
                          offline_methods=("reliocc_cal",), references=("prior",), conditions=CONDITIONS,
                          seeds=seeds)


def write_tree(root: Path, seeds=None) -> dict:
    rng = np.random.default_rng(4)
    written = write_specimen_tree_with_states(root / "metrics", root / "states", SKILLS, CONDITIONS, rng, seeds=seeds,
                                              references=("prior",), sigma=("reliocc",), streets=4, per_street=2)
    for seed in seeds or [None]:
        folder = root / "train" / (f"seed{seed}" if seed is not None else "")
        for model in ("baseline", "reliocc"):
            write_specimen_train_log(folder / f"{model}.csv", ["ce"], 2 + (seed or 0), rng)
    return written


def build(root: Path, seeds=(0,)):
    sources = ReportSources(metrics=root / "metrics", train=root / "train", samples=root / "samples",
                            states=root / "states")
    return build_report(sources, settings(seeds), root / "out", repo=root, params_hash="h", params_path="p.yaml")


@pytest.fixture(scope="module")
def flat(tmp_path_factory: pytest.TempPathFactory) -> dict:
    root = tmp_path_factory.mktemp("flat")
    written = write_tree(root)
    result = build(root)
    return {"root": root, "written": written, "result": result,
            "summary": json.loads(result.summary.read_text()), "readme": result.readme.read_text()}


def test_summary_holds_an_interval_for_every_metric_and_the_readings_differences(flat: dict) -> None:
    summary, written = flat["summary"], flat["written"]
    for (model, condition, _), metrics in written.items():
        entry = summary["metrics"][model][condition]
        for key in ("iou", "miou", "prr_sem", "ece_sem", "prr_geo", "ece_geo", "precision", "recall"):
            assert entry[key]["value"] == pytest.approx(metrics[key])
            assert entry[key]["low"] is not None and entry[key]["low"] <= entry[key]["high"], (model, condition, key)
        assert entry["per_class_iou"]["car"]["low"] is not None
    assert summary["metrics"]["reliocc"]["clean"]["prr_sem_sigma"]["high"] is not None
    rate = summary["resilience"]["baseline"]["rates"]["fog-strong"]["iou"]
    assert rate["low"] <= rate["high"] and rate["verdict"] in ("better", "worse", "not resolved")
    assert summary["resilience"]["baseline"]["mrr"]["iou"]["low"] is not None
    facts = summary["intervals"]
    assert (facts["method"], facts["level"]) == ("street jackknife t", 0.95)
    assert facts["scan_sets"] == [{"streets": 4, "scans": 8}] and facts["without_states"] == []
    differences = summary["differences"]
    claim = [d for d in differences if d["candidate"] == {"model": "reliocc", "condition": "clean"}
             and d["reference"] == {"model": "baseline", "condition": "clean"}]
    assert {d["metric"] for d in claim} >= {"prr_sem", "ece_sem", "prr_geo", "ece_geo", "miou", "iou"}
    for d in differences:
        assert set(d) >= {"candidate", "reference", "metric", "value", "low", "high", "p", "verdict", "family"}
        assert d["family"] in ("primary", "secondary", "exploratory")
    iou = next(d for d in claim if d["metric"] == "iou" and d["kind"] == "difference")
    assert iou["verdict"] == "better" and iou["low"] > 0  # skill 0.8 against 0.5 on every scan
    assert iou["family"] == "exploratory"  # the claim tests accuracy by non-inferiority
    ni = next(d for d in claim if d["metric"] == "iou" and d["kind"] == "non-inferiority")
    assert ni["family"] == "primary" and ni["verdict"] == "non-inferior" and ni["null"] == -0.007
    assert summary["reading"]["conditions"]["clean"]["verdicts"]["iou"] == "non-inferior"


def test_readme_shows_intervals_and_says_what_they_rest_on(flat: dict) -> None:
    readme, summary = flat["readme"], flat["summary"]
    table2 = readme.split("## Online uncertainty learning (paper Table 2)")[1].split("\n## ")[0]
    iou = summary["metrics"]["reliocc"]["clean"]["iou"]
    half = max(iou["high"] - iou["value"], iou["value"] - iou["low"])
    assert f"**{100 * iou['value']:.2f} \u00b1 {100 * half:.2f}**" in table2  # resolved best: bold
    assert "4 val streets and 8 scans" in readme.split("## Honest reading")[1].split("\n## ")[0]
    assert "## Families of tests and multiplicity" in readme and "## Robustness claim (paper Fig. 4)" in readme
    assert "\u00b1" in readme.split("### mIoU (%)")[1].split("###")[0]
    assert "(+" in readme and "pp [" in readme  # differences with their paired interval
    assert " unchanged" not in readme.split("### Human reading")[0]


def test_rebuild_is_byte_identical(flat: dict) -> None:
    out = flat["root"] / "out"
    names = ["README.md", "summary.json", *(f"figures/{p.name}" for p in flat["result"].figures)]
    before = {name: (out / name).read_bytes() for name in names}
    build(flat["root"])
    assert {name: (out / name).read_bytes() for name in names} == before


def test_robustness_figure_has_paired_error_bars(flat: dict) -> None:
    inputs = gather_inputs(flat["root"] / "metrics", (), None, SPECIMEN_ROLES, None, flat["root"] / "states")
    stats = Stats(inputs)
    panels = robustness.robustness_data(inputs, "geo", stats=stats)
    low, high = panels[0].intervals["baseline"][0]
    d = stats.difference(("baseline", "fog-strong"), ("baseline", "clean"), "iou")
    assert (low, high) == (100 * d.low, 100 * d.high) and low <= high
    fig = robustness.draw_robustness(panels, "geo")
    try:
        bars = [segment for c in fig.axes[0].collections for segment in c.get_segments()]
        assert len(bars) == 2  # one error bar per model (baseline, ReliOcc) for the one corruption
        assert sorted(round(float(y), 6) for b in bars[:1] for y in b[:, 1]) == [round(low, 6), round(high, 6)]
    finally:
        plt.close(fig)


def test_missing_states_are_listed_and_their_numbers_shown_alone(tmp_path: Path) -> None:
    write_tree(tmp_path)
    (tmp_path / "states" / "fog-strong" / "reliocc.npz").unlink()
    result = build(tmp_path)
    summary = json.loads(result.summary.read_text())
    assert f"`{tmp_path / 'states' / 'fog-strong' / 'seed0' / 'reliocc.npz'}`" in result.missing
    entry = summary["metrics"]["reliocc"]["fog-strong"]["iou"]
    assert entry["value"] is not None and entry["low"] is None and entry["high"] is None
    assert {"model": "reliocc", "condition": "fog-strong", "seeds": [0]} in summary["intervals"]["without_states"]


@pytest.fixture(scope="module")
def seeded(tmp_path_factory: pytest.TempPathFactory) -> dict:
    root = tmp_path_factory.mktemp("seeded")
    written = write_tree(root, seeds=[0, 1, 2])
    result = build(root, seeds=(0, 1, 2))
    return {"root": root, "written": written, "result": result,
            "summary": json.loads(result.summary.read_text()), "readme": result.readme.read_text()}


def test_seed_layout_is_read_with_mean_and_spread(seeded: dict) -> None:
    root, written = seeded["root"], seeded["written"]
    inputs = gather_inputs(root / "metrics", [root / "train"], None, SPECIMEN_ROLES, None, root / "states", seeds=(0, 1, 2))
    assert set(inputs.seed_runs[("reliocc", "clean")]) == {0, 1, 2}
    assert set(inputs.seed_runs[("prior", "clean")]) == {None} and set(inputs.state_paths[("prior", "clean")]) == {None}
    assert inputs.train_logs["baseline"].path == root / "train" / "seed0" / "baseline.csv"  # curves: the first seed
    values = [written[("reliocc", "clean", k)]["miou"] for k in range(3)]
    assert inputs.runs[("reliocc", "clean")].value("miou") == pytest.approx(np.mean(values))
    entry = seeded["summary"]["metrics"]["reliocc"]["clean"]["miou"]
    assert entry["value"] == pytest.approx(np.mean(values)) and entry["low"] is not None
    assert entry["seeds"]["sd"] == pytest.approx(np.std(values, ddof=1))
    assert (entry["seeds"]["min"], entry["seeds"]["max"], entry["seeds"]["n"]) == (min(values), max(values), 3)
    assert "seeds" not in seeded["summary"]["metrics"]["prior"]["clean"]["miou"]  # a reference has no seed
    claim = [d for d in seeded["summary"]["differences"] if d["candidate"]["model"] == "reliocc"
             and d["reference"]["model"] == "baseline"]
    assert claim and all(d["seeds"]["n"] == 3 for d in claim)
    assert seeded["summary"]["intervals"]["seeds"] == {"baseline": [0, 1, 2], "reliocc": [0, 1, 2], "reliocc_cal": [0, 1, 2]}


def test_seed_readme_shows_spread_beside_intervals(seeded: dict) -> None:
    readme = seeded["readme"]
    table2 = readme.split("## Online uncertainty learning (paper Table 2)")[1].split("\n## ")[0]
    assert "(sd " in table2 and "Range over the training seeds" in table2 and " (3) |" in table2
    assert "3 training seeds" in readme and "variation between seeds" in readme
    assert "Training seed 0, the first of 3." in readme.split("## Training curves")[1]


def test_flat_file_of_a_seeded_model_stands_for_the_first_seed_unless_seeded_files_exist(tmp_path: Path) -> None:
    write_tree(tmp_path)  # flat layout
    inputs = gather_inputs(tmp_path / "metrics", (), None, SPECIMEN_ROLES, None, tmp_path / "states", seeds=(3, 4))
    assert set(inputs.seed_runs[("baseline", "clean")]) == {3} and set(inputs.seed_runs[("prior", "clean")]) == {None}
    (tmp_path / "metrics" / "clean" / "seed4").mkdir()
    (tmp_path / "metrics" / "clean" / "baseline.json").rename(tmp_path / "metrics" / "clean" / "seed4" / "baseline.json")
    inputs = gather_inputs(tmp_path / "metrics", (), None, SPECIMEN_ROLES, None, tmp_path / "states", seeds=(3, 4))
    assert set(inputs.seed_runs[("baseline", "clean")]) == {4}
    assert math.isfinite(inputs.runs[("baseline", "clean")].value("iou"))


def test_command_line_reads_states_interval_params_and_train_seeds(tmp_path: Path) -> None:
    from typer.testing import CliRunner

    from pipeline.cli import app
    from pipeline.params import ParamsError
    from pipeline.report import training_seeds

    write_tree(tmp_path)
    params = Path(__file__).resolve().parents[2] / "configs" / "tiny.yaml"
    args = ["report", "--params", str(params), "--metrics", str(tmp_path / "metrics"), "--states", str(tmp_path / "states"),
            "--train-logs", str(tmp_path / "train"), "--samples", str(tmp_path / "samples"), "--out", str(tmp_path / "out"), "--external", str(tmp_path / "external"),
            "--set", "report.intervals.level=0.9", "--set", "report.figure_dpi=30", "--set", "report.map_samples=0",
            "--set", "report.non_inferiority.iou.margin=0.02"]
    result = CliRunner().invoke(app, args)
    assert result.exit_code == 0, result.output
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["intervals"]["level"] == 0.9 and summary["metrics"]["baseline"]["clean"]["iou"]["low"] is not None
    assert summary["non_inferiority"]["margins"] == {"iou": {"margin": 0.02, "scale": "absolute"},
                                                     "miou": {"margin": 0.05, "scale": "relative"}}
    assert summary["families"]["alpha"] == pytest.approx(0.1)
    seeds = tmp_path / "seeds.yaml"
    for text, expected in (("train: {epochs: 1}\n", (0,)), ("train: {seeds: [2, 0]}\n", (0, 2))):
        seeds.write_text(text)
        assert training_seeds(seeds, None) == expected
    for bad in ("[]", "[0, 0]", "[-1]", "[true]", "0"):
        seeds.write_text(f"train: {{seeds: {bad}}}\n")
        with pytest.raises(ParamsError, match="train.seeds"):
            training_seeds(seeds, None)


def test_extra_seeds_of_the_claims_models_are_read_from_the_params_and_checked(tmp_path: Path) -> None:
    from pipeline.params import ParamsError, load_params
    from pipeline.params.evaluation import EvaluateParams
    from pipeline.report import seed_design
    from reliocc.engine.settings import TrainSettings

    from tests.params_sections import default_profile_text

    text = default_profile_text().replace("extra_seeds: {models: [baseline, reliocc], seeds: [1, 2]}",
                                          "extra_seeds: {models: [baseline, reliocc], seeds: [2, 1]}", 1)
    assert "seeds: [2, 1]" in text  # the default profile's own line, rewritten
    path = tmp_path / "params.yaml"
    path.write_text(text)
    assert seed_design(path, None) == ((0,), (1, 2), ("baseline", "reliocc"))
    train = load_params(path, [], train=TrainSettings, evaluate=EvaluateParams).train
    assert train.seeds_of("reliocc") == (0, 1, 2) and train.seeds_of("hau") == (0,)
    for bad, where in (("seeds: [0, 1]", "already in train.seeds"), ("seeds: [1, 1]", "train.extra_seeds.seeds"),
                       ("models: [baselin, reliocc]", "baselin")):
        key = bad.split(":")[0]
        old = "seeds: [2, 1]" if key == "seeds" else "models: [baseline, reliocc]"
        path.write_text(text.replace(old, bad.split(": ", 1)[0] + ": " + bad.split(": ", 1)[1], 1))
        with pytest.raises(ParamsError, match=where):
            seed_design(path, None)
    path.write_text(text.replace("models: [baseline, reliocc]", "models: [baselin, reliocc]"))
    with pytest.raises(ParamsError, match="evaluate.models"):
        load_params(path, [], evaluate=EvaluateParams)


def test_external_models_are_read_without_seed_marked_and_shown_beside_ours(tmp_path: Path) -> None:
    import dataclasses
    import shutil

    write_tree(tmp_path, seeds=[0, 1])
    for condition in CONDITIONS:  # another codebase's prediction: baseline seed 0's files, under its own name
        folder = tmp_path / "external" / condition
        folder.mkdir(parents=True)
        doc = json.loads((tmp_path / "metrics" / condition / "seed0" / "baseline.json").read_text())
        (folder / "foreign.json").write_text(json.dumps({**doc, "model": "foreign"}))
        if condition == "clean":
            shutil.copy(tmp_path / "states" / condition / "seed0" / "baseline.npz", folder / "foreign.npz")
    sources = ReportSources(metrics=tmp_path / "metrics", train=tmp_path / "train", samples=tmp_path / "samples",
                            states=tmp_path / "states", external=tmp_path / "external")
    result = build_report(sources, dataclasses.replace(settings((0, 1)), external_models=("foreign",)), tmp_path / "out",
                          repo=tmp_path, params_hash="h", params_path="p.yaml")
    readme = result.readme.read_text()
    section = readme.split("## External models beside ours", 1)[1].split("\n## ", 1)[0]
    assert "### `clean`" in section and "### `fog-strong`" in section
    assert section.count("foreign (external) (`foreign`)") == 2 and section.count("(`baseline`)") == 2
    summary = json.loads(result.summary.read_text())
    clean, baseline = summary["metrics"]["foreign"]["clean"]["iou"], summary["metrics"]["baseline"]["clean"]["iou"]
    assert clean["low"] is not None and clean["low"] < clean["value"] < clean["high"]
    assert baseline["value"] != clean["value"]  # baseline is the mean of two seeds, foreign one seed's file
    assert any("external/fog-strong/foreign.npz" in m for m in result.missing)
