"""``reliocc evaluate external``: the foreign example model (it imports nothing of ours) run on a condition's
frames, its official-format predictions scored like the built-in models; a failing command leaves nothing."""

from __future__ import annotations

import json
import os
import sys
from pathlib import Path

import pytest
from typer.testing import CliRunner

from pipeline.cli import app
from reliocc.metrics.bootstrap import point_metrics
from reliocc.metrics.scan_states import read_states
from tests.pipeline.test_cli_corrupt import PARAMS_FILE, error_line

ROOT = Path(__file__).resolve().parents[2]


def invoke(*args) -> object:
    return CliRunner().invoke(app, [str(a) for a in args])


@pytest.fixture(scope="module")
def project(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The pipeline's layout around our generator's world: data/dataset and the clean condition's frames."""
    from tests.corruptions.scene import synthetic_tree

    folder = tmp_path_factory.mktemp("project")
    # The tiny profile's command predicts from the world's first val label (frame 7); this world labels from 0.
    text = PARAMS_FILE.read_text()
    assert "--first-label 7" in text
    (folder / "params.yaml").write_text(text.replace("--first-label 7", "--first-label 0"))
    (folder / "data").mkdir()
    (folder / "data" / "dataset").symlink_to(synthetic_tree())
    (folder / "examples").symlink_to(ROOT / "examples")
    made = invoke("corrupt", "dataset", "--params", folder / "params.yaml", "--condition", "clean", "--data", folder / "data" / "dataset",
                  "--out", folder / "data" / "conditions" / "clean")
    assert made.exit_code == 0, made.output
    return folder


def test_the_foreign_model_is_run_and_scored(project: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(project)
    monkeypatch.setenv("PATH", f"{Path(sys.executable).parent}:{os.environ['PATH']}")  # `python` as `make` finds it
    result = invoke("evaluate", "external", "--model", "foreign", "--condition", "clean", "--params", project / "params.yaml")
    assert result.exit_code == 0, result.output
    document = json.loads((project / "reports/external/clean/foreign.json").read_text())
    assert document["run"]["external"] is True and document["run"]["format"] == "label" and document["run"]["confidence"]
    assert 0 < document["metrics"]["iou"] < 1 and document["metrics"]["ece_sem"] is not None
    states = read_states(project / "reports/external/clean/foreign.npz")
    assert states.num_scans == document["run"]["num_samples"] and point_metrics(states)["iou"] == document["metrics"]["iou"]
    predictions = sorted((project / "artifacts/predictions/foreign/clean/sequences").rglob("*.label"))
    assert len(predictions) == document["run"]["num_samples"]
    grid = document["run"]["grid"]
    assert all(p.stat().st_size == 2 * grid[0] * grid[1] * grid[2] for p in predictions)  # uint16 at the model grid


def test_a_failing_command_leaves_no_result(project: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.chdir(project)
    broken = ["--set", 'evaluate.external=[{name: broken, command: "echo no weights >&2; exit 1", deps: examples}]']
    line = error_line(invoke("evaluate", "external", "--model", "broken", "--condition", "clean", "--params", project / "params.yaml", *broken))
    assert "exited with 1" in line and "no weights" in line
    assert not (project / "reports/external/clean/broken.json").exists()
    assert not (project / "artifacts/predictions/broken/clean").exists()  # at most its (empty) parent folder
    unknown = error_line(invoke("evaluate", "external", "--model", "nobody", "--condition", "clean", "--params", project / "params.yaml"))
    assert "no model 'nobody'" in unknown and "foreign" in unknown
