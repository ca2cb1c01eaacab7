"""``reliocc train`` and ``reliocc evaluate model`` on the tiny profile, end to end, plus errors."""

from __future__ import annotations

import csv
import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from typer.testing import CliRunner

from pipeline.cli import app
from reliocc.metrics.bootstrap import point_metrics
from reliocc.metrics.scan_states import read_states
from reliocc.models.checkpoint import read_checkpoint
from tests.params_sections import load_all

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "configs" / "tiny.yaml"
ONE_THREAD = {"train": ("--set", "train.threads=1"), "evaluate": ("--set", "evaluate.threads=1")}
"""The test machine's cores are shared: no OpenMP spinning."""
runner = CliRunner()


def invoke(*args: str):
    args = tuple(str(a) for a in args)
    if args and args[0] in ONE_THREAD:
        args = (*args, *ONE_THREAD[args[0]])
    return runner.invoke(app, list(args))


@pytest.mark.parametrize("path", ["params.yaml", "configs/tiny.yaml"])
def test_every_online_model_builds_from_the_params(path: str) -> None:
    from reliocc.data.grid import VoxelGrid
    from reliocc.models.factory import build_model

    p = load_all(ROOT / path)
    grid = VoxelGrid(shape=(16, 16, 2), voxel_size=3.2)
    for name in p.evaluate.models:
        model = build_model(name, grid, architecture=p.models.architecture, method=p.models.online[name])
        assert model.method == p.models.online[name]


@pytest.fixture(scope="module")
def tiny_data(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The tiny dataset, and its stereo depth of every split beside it (``<tmp>/stereo``)."""
    out = tmp_path_factory.mktemp("data") / "dataset"
    result = invoke("data", "generate", "--params", TINY, "--out", out)
    assert result.exit_code == 0, result.output
    result = invoke("stereo", "dataset", "--params", TINY, "--data", out, "--out", out.parent / "stereo")
    assert result.exit_code == 0, result.output
    return out


def stereo_of(data: Path) -> Path:
    return data.parent / "stereo"


@pytest.fixture(scope="module")
def trained(tiny_data: Path, tmp_path_factory: pytest.TempPathFactory) -> Path:
    work = tmp_path_factory.mktemp("work")
    for name in ("baseline", "mcd", "prior", "empty"):
        folder = "models/reference" if name in ("prior", "empty") else "models/seed0"
        result = invoke("train", "--model", name, "--params", TINY, "--data", tiny_data, "--stereo", stereo_of(tiny_data),
                        "--out", work / f"{folder}/{name}.pt", "--log", work / f"reports/train/{name}.csv")
        assert result.exit_code == 0, result.output
    return work


@pytest.mark.slow
def test_train_writes_checkpoint_and_log(trained: Path) -> None:
    rows = list(csv.DictReader((trained / "reports/train/baseline.csv").open()))
    assert list(rows[0])[:6] == ["epoch", "loss", "ce", "geo_scal", "sem_scal", "lr"]
    assert len(rows) == load_all(TINY).train.epochs
    assert not any("wall" in column for column in rows[0])  # versioned: no timings
    meta = read_checkpoint(trained / "models/seed0/baseline.pt")
    assert meta["model"] == "baseline" and len(meta["extra"]["class_weights"]) == 20
    assert [c for c in rows[0] if c.startswith("val_")] == ["val_iou", "val_miou", "val_ece_sem"]
    assert all(0 <= float(row["val_iou"]) <= 1 for row in rows)  # the val split after every epoch
    assert (trained / "models/reference/prior.pt").is_file() and (trained / "models/reference/empty.pt").is_file()


@pytest.mark.slow
def test_train_is_byte_identical_when_repeated(tiny_data: Path, trained: Path, tmp_path: Path) -> None:
    result = invoke("train", "--model", "baseline", "--params", TINY, "--data", tiny_data, "--stereo", stereo_of(tiny_data),
                    "--out", tmp_path / "again.pt", "--log", tmp_path / "again.csv")
    assert result.exit_code == 0, result.output
    assert (tmp_path / "again.pt").read_bytes() == (trained / "models/seed0/baseline.pt").read_bytes()


@pytest.mark.slow
def test_train_is_byte_identical_in_another_process(tiny_data: Path, trained: Path, tmp_path: Path) -> None:
    cmd = [sys.executable, "-m", "pipeline", "train", "--model", "baseline", "--params", str(TINY), *ONE_THREAD["train"],
           "--data", str(tiny_data), "--stereo", str(stereo_of(tiny_data)), "--out", str(tmp_path / "other.pt"),
           "--log", str(tmp_path / "other.csv")]
    done = subprocess.run(cmd, cwd=ROOT, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-2000:]
    assert (tmp_path / "other.pt").read_bytes() == (trained / "models/seed0/baseline.pt").read_bytes()


@pytest.mark.slow
@pytest.mark.parametrize("name", ["baseline", "mcd", "prior", "empty"])
def test_evaluate_model_writes_the_contract(name: str, tiny_data: Path, trained: Path) -> None:
    out = trained / f"reports/metrics/{name}/clean.json"
    samples = trained / f"artifacts/samples/{name}/clean.npz"
    folder = "models/reference" if name in ("prior", "empty") else "models/seed0"
    result = invoke("evaluate", "model", "--model", name, "--checkpoint", trained / f"{folder}/{name}.pt",
                    "--params", TINY, "--data", tiny_data, "--stereo", stereo_of(tiny_data), "--condition", "clean",
                    "--out", out, "--samples-out", samples)
    assert result.exit_code == 0, result.output
    assert "mIoU" in result.output and "ECE_geo" in result.output
    blob = json.loads(out.read_text())
    assert blob["model"] == name and blob["condition"] == "clean"
    assert {"iou", "miou", "ece_sem", "prr_geo"} <= set(blob["metrics"])
    run = blob["run"]
    assert run["num_samples"] > 0 and run["calibrator"] is None and len(run["checkpoint_sha256"]) == 64
    assert run["mc_samples"] == (load_all(TINY).models.online["mcd"].test_samples if name == "mcd" else 1)
    with np.load(samples) as arrays:
        assert arrays["labels"].dtype == np.uint8 and arrays["confidence"].dtype == np.float16
        assert arrays["labels"].shape[0] == min(load_all(TINY).evaluate.save_samples, run["num_samples"])
    if name == "empty":
        assert blob["metrics"]["iou"] == 0.0


@pytest.mark.slow
def test_evaluate_with_a_calibrator(tiny_data: Path, trained: Path) -> None:
    cal = trained / "models/temps.pt"
    result = invoke("calibrate", "--method", "temps", "--checkpoint", trained / "models/seed0/baseline.pt",
                    "--params", TINY, "--data", tiny_data, "--stereo", stereo_of(tiny_data), "--out", cal)
    assert result.exit_code == 0, result.output
    out = trained / "reports/metrics/baseline/clean-cal.json"
    result = invoke("evaluate", "model", "--model", "baseline", "--checkpoint", trained / "models/seed0/baseline.pt",
                    "--params", TINY, "--data", tiny_data, "--stereo", stereo_of(tiny_data), "--out", out,
                    "--calibrator", f"temps={cal}")
    assert result.exit_code == 0, result.output
    blob = json.loads((trained / "reports/metrics/temps/clean-cal.json").read_text())
    assert blob["model"] == "temps" and blob["run"]["calibrator"] == "temps"
    base = json.loads(out.read_text())
    assert blob["metrics"]["iou"] == pytest.approx(base["metrics"]["iou"])  # TempS keeps the argmax


@pytest.mark.slow
def test_mismatched_checkpoint_is_one_line(tiny_data: Path, trained: Path, tmp_path: Path) -> None:
    result = invoke("evaluate", "model", "--model", "baseline", "--checkpoint", trained / "models/seed0/baseline.pt",
                    "--params", TINY, "--set", "models.architecture.feature_dim=16", "--data", tiny_data,
                    "--stereo", stereo_of(tiny_data), "--out", tmp_path / "x.json")
    assert result.exit_code == 1
    assert "architecture.feature_dim" in result.output and "does not match" in result.output
    result = invoke("evaluate", "model", "--model", "mcd", "--checkpoint", trained / "models/seed0/baseline.pt",
                    "--params", TINY, "--data", tiny_data, "--stereo", stereo_of(tiny_data), "--out", tmp_path / "x.json")
    assert result.exit_code == 1 and "model 'baseline' does not match the expected 'mcd'" in result.output
    assert not (tmp_path / "x.json").exists()


@pytest.mark.slow
def test_evaluate_condition_reevaluates_only_what_changed(tiny_data: Path, trained: Path, tmp_path: Path,
                                                          monkeypatch: pytest.MonkeyPatch) -> None:
    project = tmp_path / "project"  # the pipeline's layout (reliocc.layout), relative to the working folder
    (project / "data").mkdir(parents=True)
    (project / "data" / "dataset").symlink_to(tiny_data)
    (project / "models").symlink_to(trained / "models")
    made = invoke("corrupt", "dataset", "--params", TINY, "--condition", "clean", "--data", tiny_data,
                  "--out", project / "data" / "conditions" / "clean")
    assert made.exit_code == 0, made.output
    monkeypatch.chdir(project)
    args = ["evaluate", "condition", "--condition", "clean", "--params", TINY,
            "--set", "evaluate.models=[baseline, mcd]", "--set", "evaluate.calibrators=[]", "--set", "evaluate.lidar=[]"]
    first = invoke(*args)
    assert first.exit_code == 0, first.output
    assert "4 evaluated, 0 re-used" in first.output  # baseline, mcd, and the references empty and prior under clean
    m, st, sa = project / "reports" / "metrics" / "clean", project / "artifacts" / "states" / "clean", project / "artifacts" / "samples" / "clean"
    written = sorted(str(p.relative_to(m)) for p in m.rglob("*.json"))
    assert written == ["empty.json", "prior.json", "seed0/baseline.json", "seed0/mcd.json"]  # references have no seed
    states = read_states(st / "seed0" / "baseline.npz")  # every scan's tallies: their sum is the document's
    document = json.loads((m / "seed0" / "baseline.json").read_text())
    assert states.num_scans == document["run"]["num_samples"] and set(states.streets) <= {s.split("/")[0] for s in states.scans}
    assert point_metrics(states)["iou"] == document["metrics"]["iou"]
    assert point_metrics(states)["miou"] == document["metrics"]["miou"]
    # 1000 coarse PRR bins instead of 10000 move PRR by at most max n_b / (N - E) (docs/statistics.md): ~0.3 pp here
    assert point_metrics(states)["prr_sem"] == pytest.approx(document["metrics"]["prr_sem"], abs=5e-3)
    assert (st / "prior.npz").is_file() and (sa / "seed0" / "mcd.npz").is_file()
    before = {p: p.read_bytes() for p in m.rglob("*.json")}
    again = invoke(*args)
    assert "0 evaluated, 4 re-used" in again.output
    assert {p: p.read_bytes() for p in m.rglob("*.json")} == before
    (st / "prior.npz").unlink()  # an incomplete result is evaluated again
    assert "1 evaluated, 3 re-used" in invoke(*args).output
    changed = invoke(*args, "--set", "models.online.mcd.test_samples=3")  # a test-time setting of one model
    assert "1 evaluated, 3 re-used" in changed.output
    assert json.loads((m / "seed0" / "mcd.json").read_text())["run"]["mc_samples"] == 3
    forced = invoke(*args, "--recompute")
    assert "4 evaluated, 0 re-used" in forced.output
    assert (m / "seed0" / "baseline.json").read_bytes() == before[m / "seed0" / "baseline.json"]  # same bytes recomputed
    missing = invoke(*args, "--set", "train.seeds=[0, 1]")  # seed 1 was never trained: one line naming the file
    assert missing.exit_code == 1 and "seed1/baseline.pt" in missing.output and "train@baseline-1" in missing.output
    single = invoke("run", "--model", "mcd", "--condition", "clean", "--params", TINY, "--out", tmp_path / "mcd.json")
    assert single.exit_code == 0, single.output  # the alias of `evaluate model`, reading the same layout
    alone, shared = (json.loads(p.read_text())["metrics"] for p in (tmp_path / "mcd.json", m / "seed0" / "mcd.json"))
    assert alone["iou"] == shared["iou"] and alone["miou"] == shared["miou"]
    assert alone["ece_sem"] == pytest.approx(shared["ece_sem"], abs=1e-6)  # stereo evidence batched vs cached per scan


def test_unknown_model_is_one_line(tmp_path: Path) -> None:
    result = invoke("train", "--model", "resnet", "--params", TINY, "--data", tmp_path)
    assert result.exit_code == 1 and "no model 'resnet'" in result.output and result.output.count("\n") == 1


def test_missing_dataset_is_one_line(tmp_path: Path) -> None:
    result = invoke("train", "--model", "baseline", "--params", TINY, "--data", tmp_path / "nowhere")
    assert result.exit_code == 1 and "nowhere" in result.output


def test_bad_calibrator_option(tmp_path: Path) -> None:
    result = invoke("evaluate", "model", "--model", "baseline", "--checkpoint", tmp_path / "m.pt", "--params", TINY,
                    "--data", tmp_path, "--out", tmp_path / "x.json", "--calibrator", "temps")
    assert result.exit_code == 1 and "expected NAME=PATH" in result.output


@pytest.mark.slow
def test_torchrun_two_ranks(tiny_data: Path, trained: Path, tmp_path: Path) -> None:
    # Default --out/--log (models/, reports/train/ under the working directory): torchrun's own
    # parser would take `--log` for an abbreviation of its `--log-dir`.
    env = {**os.environ, "OMP_NUM_THREADS": "1"}
    cmd = [sys.executable, "-m", "torch.distributed.run", "--standalone", "--nproc-per-node", "2", "-m", "pipeline",
           "train", "--model", "reliocc", "--params", str(TINY), "--set", "train.threads=1", "--data", str(tiny_data),
           "--stereo", str(stereo_of(tiny_data))]
    done = subprocess.run(cmd, cwd=tmp_path, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    assert (tmp_path / "models/seed0/reliocc.pt").is_file()
    assert read_checkpoint(tmp_path / "models/seed0/reliocc.pt")["extra"]["world_size"] == 2
    assert done.stdout.count("reliocc: ") == 1  # rank 0 alone reports and writes


@pytest.mark.slow
def test_extra_seeds_and_attribution_variants_are_evaluated_where_the_layout_says(
        tiny_data: Path, trained: Path, tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from reliocc.report.inputs import gather_inputs
    from reliocc.report.catalog import Roles

    project = tmp_path / "project"
    (project / "data").mkdir(parents=True)
    (project / "data" / "dataset").symlink_to(tiny_data)
    (project / "models" / "seed1").mkdir(parents=True)
    for folder in ("seed0", "reference"):
        (project / "models" / folder).symlink_to(trained / "models" / folder)
    (project / "models" / "seed1" / "baseline.pt").symlink_to(trained / "models/seed0/baseline.pt")  # stands for seed 1
    for condition in ("clean", "fog-strong"):
        made = invoke("corrupt", "dataset", "--params", TINY, "--condition", condition, "--data", tiny_data,
                      "--out", project / "data" / "conditions" / condition)
        assert made.exit_code == 0, made.output
    monkeypatch.chdir(project)
    common = ["--params", TINY, "--set", "evaluate.models=[baseline, mcd]", "--set", "evaluate.calibrators=[]",
              "--set", "report.attribution.models=[baseline]"]
    extra = invoke("evaluate", "condition", "--condition", "fog-strong", *common,
                   "--set", "train.extra_seeds={models: [baseline], seeds: [1]}")
    assert extra.exit_code == 0, extra.output
    metrics = project / "reports" / "metrics"
    assert sorted(str(p.relative_to(metrics)) for p in metrics.rglob("*.json")) == [
        "fog-strong/seed0/baseline.json", "fog-strong/seed0/mcd.json", "fog-strong/seed1/baseline.json"]
    missing = invoke("evaluate", "condition", "--condition", "fog-strong", *common,
                     "--set", "train.extra_seeds={models: [mcd], seeds: [1]}")
    assert missing.exit_code == 1 and "seed1/mcd.pt" in missing.output and "train_extra@mcd-1" in missing.output
    for variant in ("clean-stereo", "clean-images"):
        result = invoke("evaluate", "condition", "--condition", "fog-strong", "--variant", variant, *common)
        assert result.exit_code == 0, result.output
        assert f"fog-strong@{variant}: 1 evaluated" in result.output
    written = sorted(str(p.relative_to(project)) for p in project.rglob("*@*/**/*") if p.is_file())
    assert written == ["artifacts/states/fog-strong@clean-images/seed0/baseline.npz",
                       "artifacts/states/fog-strong@clean-stereo/seed0/baseline.npz",
                       "reports/metrics/fog-strong@clean-images/seed0/baseline.json",
                       "reports/metrics/fog-strong@clean-stereo/seed0/baseline.json"]  # no samples, only the models asked
    runs = {v: json.loads((metrics / f"fog-strong@{v}" / "seed0" / "baseline.json").read_text())
            for v in ("clean-stereo", "clean-images")}
    assert {r["condition"] for r in runs.values()} == {"fog-strong@clean-stereo", "fog-strong@clean-images"}
    assert runs["clean-stereo"]["run"]["fingerprint"] != runs["clean-images"]["run"]["fingerprint"]
    inputs = gather_inputs(metrics, roles=Roles(online=("baseline", "mcd")), conditions=("fog-strong",))
    assert set(inputs.variants) == {("baseline", "fog-strong@clean-stereo"), ("baseline", "fog-strong@clean-images")}
    for bad, says in ((["--variant", "dry"], "--variant 'dry'"),
                      (["--variant", "clean-stereo", "--set", "report.attribution.conditions=[]"], "report.attribution")):
        result = invoke("evaluate", "condition", "--condition", "fog-strong", *common, *bad)
        assert result.exit_code == 1 and says in result.output and result.output.count("\n") == 1, result.output
