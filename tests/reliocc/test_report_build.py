"""The whole report from files on disk: outputs, summary numbers, figures, missing inputs, errors."""

from __future__ import annotations

import json
import subprocess
from pathlib import Path

import numpy as np
import pytest

from reliocc.errors import DataFormatError
from reliocc.report.build import ReportSettings, ReportSources, build_report
from reliocc.report.provenance import data_manifest, git_state
from tests.reliocc.report_specimen import (
    write_specimen_runs,
    write_specimen_samples,
    write_specimen_stereo,
    write_specimen_train_log,
)

PNG = b"\x89PNG\r\n\x1a\n"
MODELS = ("baseline", "reliocc", "reliocc_cal")
CONDITIONS = ("clean", "fog-strong")


def settings(**kwargs) -> ReportSettings:
    base = dict(
        figure_dpi=40, map_samples=1, map_condition="clean",
        online_models=("baseline", "reliocc"), offline_methods=("reliocc_cal",), references=("empty",),
        conditions=CONDITIONS,
    )
    base.update(kwargs)
    return ReportSettings(**base)


def write_tree(root: Path) -> dict:
    rng = np.random.default_rng(7)
    runs = write_specimen_runs(root / "metrics", MODELS, CONDITIONS, rng)
    write_specimen_stereo(root / "stereo", CONDITIONS, rng)
    write_specimen_train_log(root / "train" / "baseline.csv", ["ce"], 3, rng)
    write_specimen_train_log(root / "train" / "reliocc.csv", ["ce", "l_au", "l_ru"], 3, rng)
    write_specimen_samples(root / "samples" / "clean" / "baseline.npz", rng, count=1, shape=(16, 16, 4))
    write_specimen_samples(root / "samples" / "clean" / "reliocc.npz", rng, count=1, shape=(16, 16, 4), with_sigma=True)
    preview = root / "preview.png"
    preview.write_bytes(PNG + b"rest of a png")
    for kind, name, seconds in (("train", "baseline", 12.5), ("train", "reliocc", 20.0), ("evaluate", "baseline-clean", 2.0)):
        (root / "timings" / kind).mkdir(parents=True, exist_ok=True)
        (root / "timings" / kind / f"{name}.json").write_text(json.dumps({"wall_time_s": seconds}))
    return {"root": root, "runs": runs, "preview": preview}


@pytest.fixture()
def tree(tmp_path: Path) -> dict:
    return write_tree(tmp_path)


def build(tree: dict, out: Path, **kwargs):
    root = tree["root"]
    sources = ReportSources(metrics=root / "metrics", train=root / "train", samples=root / "samples",
                            preview=kwargs.pop("preview", tree["preview"]), data=kwargs.pop("data", None),
                            timings=root / "timings", stereo=root / "stereo")
    return build_report(sources, settings(**kwargs), out, repo=root, params_hash="0123abcd", params_path="p.yaml")


@pytest.fixture(scope="module")
def built(tmp_path_factory: pytest.TempPathFactory) -> dict:
    """One tree built once, shared by the read-only checks."""
    tree = write_tree(tmp_path_factory.mktemp("report"))
    out = tree["root"] / "report"
    return {**tree, "out": out, "result": build(tree, out)}


def test_report_outputs_numbers_and_figures(built: dict) -> None:
    out, result, tree = built["out"], built["result"], built
    readme = (out / "README.md").read_text()
    summary = json.loads((out / "summary.json").read_text())
    names = {p.name for p in result.figures}
    assert {"robustness_semantic.png", "robustness_geometric.png", "reliability_diagrams.png", "rejection_curves.png",
            "error_uncertainty_maps.png", "training_online.png", "corruption_preview.png"} == names
    for path in result.figures:
        assert path.read_bytes()[:8] == PNG
        assert f"](figures/{path.name})" in readme
    for (model, condition), doc in tree["runs"].items():
        for key in ("miou", "prr_sem", "ece_geo"):
            assert summary["metrics"][model][condition][key] == {"value": pytest.approx(doc["metrics"][key]),
                                                                 "low": None, "high": None}  # no states
        rr = doc["metrics"]["iou"] / tree["runs"][(model, "clean")]["metrics"]["iou"]
        if condition != "clean":
            assert summary["resilience"][model]["rates"][condition]["iou"]["value"] == pytest.approx(rr)
            assert summary["resilience"][model]["rates"][condition]["iou"]["verdict"] == "not resolved"
            assert summary["resilience"][model]["mrr"]["iou"]["value"] == pytest.approx(rr)
    assert f"{100 * tree['runs'][('reliocc', 'clean')]['metrics']['prr_sem']:.2f}" in readme
    assert summary["provenance"]["params"]["hash"] == "0123abcd"
    assert summary["provenance"]["wall_time"] == {"per_kind_s": {"evaluate": 2.0, "train": 32.5}, "total_s": 34.5}
    assert "34 s of stage time in total: evaluate 2 s, train 32 s" in readme
    assert "## Honest reading" in readme and "## Provenance" in readme
    stereo = json.loads((tree["root"] / "stereo" / "fog-strong.json").read_text())["total"]
    assert summary["stereo"]["fog-strong"]["within_5pct"] == pytest.approx(stereo["within_5pct"])
    assert "### Per condition: stereo depth beside accuracy and reliability" in readme
    assert f"| fog-strong | {100 * stereo['within_5pct']:.2f} | {100 * stereo['coverage']:.2f} |" in readme
    assert "Training and calibration frames (`train+calib`, not a condition): 35.00 % within 5 %" in readme
    judge = summary["reading"]["judge"]
    assert (judge["rule"], judge["level"], judge["stereo_share"]) == ("paired street-jackknife t", 0.95, 0.1)
    assert judge["training_seeds"]["baseline"] == [0] and judge["secondary"] == ["claim", "robustness"]
    assert summary["intervals"]["scan_sets"] == [] and summary["differences"]  # no states: no interval, verdicts kept
    assert {d["verdict"] for d in summary["differences"]} <= {"not resolved", "inconclusive"}
    assert "**What the corruptions do to `baseline`**" in readme
    assert "PRR_sem,occ (%) ↑" in readme.split("## Offline calibration")[1].split("##")[0]


def test_rebuild_in_place_is_byte_identical(built: dict) -> None:
    """Rebuilding over the old report, with the preview read from the old figures folder (as dvc.yaml does)."""
    out = built["out"]
    names = ("README.md", "summary.json", *(f"figures/{p.name}" for p in built["result"].figures))
    before = {name: (out / name).read_bytes() for name in names}
    build(built, out, preview=out / "figures" / "corruption_preview.png")
    for name in names:
        assert (out / name).read_bytes() == before[name], name


def test_missing_inputs_are_listed_not_fatal(tree: dict) -> None:
    out = tree["root"] / "report"
    root = tree["root"]
    (root / "metrics" / "fog-strong" / "reliocc_cal.json").unlink()
    (root / "samples" / "clean" / "reliocc.npz").unlink()
    (root / "stereo" / "fog-strong.json").unlink()
    result = build(tree, out, preview=None)
    readme = (out / "README.md").read_text()
    assert f"`{root / 'metrics' / 'fog-strong' / 'seed0' / 'reliocc_cal.json'}`" in result.missing  # the seed layout
    assert f"`{root / 'metrics' / 'clean' / 'empty.json'}`" in result.missing  # a reference has no seed
    assert f"`{root / 'samples' / 'clean' / 'seed0' / 'reliocc.npz'}`" in result.missing
    assert f"`{root / 'stereo' / 'fog-strong.json'}`" in result.missing
    assert "| fog-strong | – | – | – |" in readme  # its stereo cells are dashes, the rest of the row stays
    assert any("preview" in m for m in result.missing)
    assert "**Missing inputs:**" in readme and "clean/empty.json" in readme
    assert not (out / "figures" / "corruption_preview.png").exists()


def test_empty_inputs_still_give_a_report(tmp_path: Path) -> None:
    sources = ReportSources(metrics=tmp_path / "none", train=tmp_path / "none", samples=tmp_path / "none",
                            stereo=tmp_path / "no-stereo")
    result = build_report(sources, settings(), tmp_path / "out", repo=tmp_path, params_hash="x", params_path="p")
    readme = result.readme.read_text()
    assert result.num_runs == 0 and result.figures == []
    assert "No metrics files" in readme and "cannot be judged" in readme
    assert f"stereo diagnostics folder `{tmp_path / 'no-stereo'}`" in result.missing


def test_malformed_file_raises_and_keeps_previous_report(tree: dict) -> None:
    out = tree["root"] / "report"
    (out / "figures").mkdir(parents=True)
    (out / "README.md").write_text("previous report\n")
    before = (out / "README.md").read_bytes()
    bad = tree["root"] / "metrics" / "clean" / "reliocc.json"
    bad.write_text('{"model": "reliocc", ')
    with pytest.raises(DataFormatError, match=str(bad)):
        build(tree, out)
    assert (out / "README.md").read_bytes() == before and (out / "figures").is_dir()
    assert not [p for p in out.iterdir() if p.name.startswith(".")]


def test_not_a_png_preview_is_an_error(tree: dict) -> None:
    tree["preview"].write_bytes(b"GIF89a")
    with pytest.raises(DataFormatError, match="not a PNG"):
        build(tree, tree["root"] / "report")


def test_git_state_and_exclusions(tmp_path: Path) -> None:
    def git(*args: str) -> None:
        subprocess.run(["git", "-C", str(tmp_path), *args], check=True, capture_output=True)

    assert git_state(tmp_path) == {"revision": None, "dirty": None}
    git("init", "-q")
    (tmp_path / "code.py").write_text("a = 1\n")
    (tmp_path / "reports").mkdir()
    (tmp_path / "reports" / "summary.json").write_text("{}\n")
    git("add", ".")
    git("-c", "user.name=t", "-c", "user.email=t@t", "commit", "-q", "-m", "x")
    state = git_state(tmp_path, exclude=["reports"])
    assert len(state["revision"]) == 40 and state["dirty"] is False
    (tmp_path / "reports" / "summary.json").write_text('{"new": 1}\n')
    assert git_state(tmp_path, exclude=["reports"])["dirty"] is False
    (tmp_path / "code.py").write_text("a = 2\n")
    assert git_state(tmp_path, exclude=["reports"])["dirty"] is True


def test_data_manifest_hash(tmp_path: Path) -> None:
    manifest = tmp_path / "manifest.json"
    manifest.write_text(json.dumps({"content_hash": "abc", "grid": [1, 2, 3]}))
    info = data_manifest(tmp_path)
    import hashlib

    assert info["sha256"] == hashlib.sha256(manifest.read_bytes()).hexdigest() and info["content_hash"] == "abc"
    assert data_manifest(None)["sha256"] is None
    assert data_manifest(tmp_path / "nowhere")["missing"] is True
    manifest.write_text("{broken")
    with pytest.raises(DataFormatError, match="manifest"):
        data_manifest(tmp_path)
