"""``reliocc report`` through the command line: writes the report, lists what is missing, one-line errors."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
from pydantic import ValidationError
from typer.testing import CliRunner

from pipeline.cli import app
from pipeline.params.evaluation import ReportParams
from tests.reliocc.report_specimen import write_specimen_runs

ROOT = Path(__file__).resolve().parents[2]
PARAMS = ROOT / "configs" / "tiny.yaml"


def invoke(tmp_path: Path, *extra: str):
    args = [
        "report", "--params", str(PARAMS), "--metrics", str(tmp_path / "metrics"),
        "--train-logs", str(tmp_path / "train"), "--samples", str(tmp_path / "samples"),
        "--out", str(tmp_path / "out"),
        # every other input under tmp_path too: the defaults are the working folder's (a repo where the tiny
        # pipeline ran holds reports/external, reports/stereo, ...), never this test's
        "--calibration-logs", str(tmp_path / "calibration"), "--stereo", str(tmp_path / "stereo"),
        "--states", str(tmp_path / "states"), "--external", str(tmp_path / "external"),
        "--timings", str(tmp_path / "timings"), *extra,
    ]
    return CliRunner().invoke(app, args)


def test_report_command_writes_readme_and_summary(tmp_path: Path) -> None:
    write_specimen_runs(tmp_path / "metrics", ["baseline", "reliocc"], ["clean"], np.random.default_rng(0))
    result = invoke(tmp_path, "--set", "report.figure_dpi=40", "--set", "report.map_samples=0")
    assert result.exit_code == 0, result.output
    assert "2 metrics files" in result.stdout and "missing" in result.stdout
    summary = json.loads((tmp_path / "out" / "summary.json").read_text())
    assert summary["provenance"]["params"]["path"] == str(PARAMS)
    assert len(summary["provenance"]["params"]["hash"]) == 16
    readme = (tmp_path / "out" / "README.md").read_text()
    assert "Online uncertainty learning (paper Table 2)" in readme
    assert "reliability_diagrams.png" in readme


def test_malformed_metrics_file_is_one_line_error(tmp_path: Path) -> None:
    bad = tmp_path / "metrics" / "clean" / "baseline.json"
    bad.parent.mkdir(parents=True)
    bad.write_text("{oops")
    result = invoke(tmp_path)
    assert result.exit_code == 1
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: ") and str(bad) in lines[0]
    assert not (tmp_path / "out" / "README.md").exists()


def test_bad_report_params_are_rejected(tmp_path: Path) -> None:
    result = invoke(tmp_path, "--set", "report.map_condition=foggy")
    assert result.exit_code == 1 and "report.map_condition" in result.stderr


def test_report_params_validation() -> None:
    good = dict(figure_dpi=110, map_samples=2, map_condition="fog-strong", intervals={"level": 0.95},
                families={"secondary": ["claim", "robustness"]},
                non_inferiority={"iou": {"margin": 0.007, "scale": "absolute"}, "miou": {"margin": 0.05, "scale": "relative"}},
                attribution={"models": ["baseline", "reliocc"], "conditions": ["fog-strong"]})
    assert ReportParams(**good).map_condition == "fog-strong"
    assert ReportParams(**good).attribution.conditions == ["fog-strong"]
    for key, value in [("map_condition", "foggy"), ("figure_dpi", 0), ("map_samples", -1),
                       ("intervals", {"level": 1.0}), ("families", {"secondary": ["robust"]}),
                       ("non_inferiority", {"prr_sem": {"margin": 0.01, "scale": "absolute"}}),
                       ("non_inferiority", {"iou": {"margin": 0.01, "scale": "percent"}}),
                       ("non_inferiority", {"iou": {"margin": 0.0, "scale": "absolute"}}),
                       ("attribution", {"models": ["baseline"], "conditions": ["clean"]}),
                       ("attribution", {"models": ["baseline"], "severity": "strong"})]:
        with pytest.raises(ValidationError, match=key):
            ReportParams(**{**good, key: value})
    with pytest.raises(ValidationError, match="extra"):
        ReportParams(**good, colour="red")
