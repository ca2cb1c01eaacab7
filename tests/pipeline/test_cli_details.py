"""The smaller promises of the command line: YAML errors with line and column, sequence ids that stay
strings, no timing logs in the caller's folder, OpenCV's own log lines silenced, DVC's headline metrics."""

from __future__ import annotations

import json
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from pipeline.options import TIMINGS_DIR, record_timing
from pipeline.params import ParamsError, load_params
from pipeline.params.data import DataParams
from reliocc.report.headline import INTERVAL_SUFFIX, headline_files

ROOT = Path(__file__).resolve().parents[2]
TINY = ROOT / "configs" / "tiny.yaml"


def test_malformed_params_yaml_names_line_and_column(tmp_path: Path) -> None:
    bad = tmp_path / "params.yaml"
    bad.write_text("data:\n  root: null\n  window: [4\n  image_size: [320, 96]\n")
    with pytest.raises(ParamsError) as caught:
        load_params(bad, data=DataParams)
    assert str(caught.value).startswith(f"{bad}:4:") and "not valid YAML" in str(caught.value)
    with pytest.raises(ParamsError, match=r"--set 'data.window=\[4': value:1:3: not valid YAML"):
        load_params(TINY, ["data.window=[4"], data=DataParams)


def test_a_key_written_twice_is_refused_naming_its_line(tmp_path: Path) -> None:
    text = TINY.read_text().replace("train:\n", "train:\n  epochs: 3\n", 1)  # tiny.yaml sets train.epochs below
    bad = tmp_path / "params.yaml"
    bad.write_text(text)
    line = text.splitlines().index("  epochs: 1                 # one pass over the tiny train split (6 scans, 3 steps)") + 1
    with pytest.raises(ParamsError, match=rf"^{bad}:{line}:\d+: not valid YAML: duplicate key 'epochs'"):
        load_params(bad, data=DataParams)


def test_sequence_ids_given_with_set_stay_strings() -> None:
    assert load_params(TINY, ["data.splits.train=00"], data=DataParams).data.splits.train == ["00"]
    assert load_params(TINY, ["data.splits.val=[08, 09]"], data=DataParams).data.splits.val == ["08", "09"]
    assert load_params(TINY, ["data.window=0"], data=DataParams).data.window == 0


def test_timings_are_written_only_under_dvc(tmp_path: Path, monkeypatch) -> None:
    monkeypatch.chdir(tmp_path)
    monkeypatch.delenv("DVC_STAGE", raising=False)
    record_timing("corrupt", "fog-strong", 1.0)
    assert list(tmp_path.iterdir()) == []
    project = tmp_path / "project"
    monkeypatch.setenv("DVC_STAGE", "condition@fog-strong")
    monkeypatch.setenv("DVC_ROOT", str(project))
    record_timing("corrupt", "fog-strong", 1.0)
    assert json.loads((project / TIMINGS_DIR / "corrupt" / "fog-strong.json").read_text())["wall_time_s"] == 1.0
    assert sorted(p.name for p in tmp_path.iterdir()) == ["project"]


def test_opencv_log_lines_do_not_precede_the_error(tmp_path: Path) -> None:
    bad = tmp_path / "000000.png"
    bad.write_bytes(b"\x89PNG\r\n\x1a\n" + b"\0" * 40)
    env = {k: v for k, v in os.environ.items() if k != "OPENCV_LOG_LEVEL"}
    done = subprocess.run([sys.executable, "-m", "pipeline", "corrupt", str(bad), str(tmp_path / "o.png"), "-c",
                           "sunlight-weak", "--params", str(TINY)], capture_output=True, text=True, cwd=ROOT, env=env)
    assert done.returncode == 1
    assert done.stderr.strip().splitlines() == [f"error: {bad}: not a readable PNG image"], done.stderr
    assert not (tmp_path / "o.png").exists()


def test_headline_files_are_flat_percent_with_intervals() -> None:
    summary = {"metrics": {"baseline": {"clean": {
        "iou": {"value": 0.660174, "low": 0.636161, "high": 0.684351}, "miou": {"value": 0.121, "low": None, "high": None},
        "prr_sem": {"value": float("nan"), "low": None, "high": None},
        "per_class_iou": {"car": {"value": 0.08}}, "num_voxels": 10}}}}
    files = headline_files(summary)
    assert list(files) == ["clean/baseline.json"]
    values = files["clean/baseline.json"]
    assert values["iou"] == 66.02 and values["iou" + INTERVAL_SUFFIX] == "63.62 .. 68.44"
    assert values["miou"] == 12.1 and values["miou" + INTERVAL_SUFFIX] == ""
    assert values["prr_sem"] is None and values["ece_geo"] is None
    assert all(not isinstance(v, (dict, list)) for v in values.values()) and len(values) == 12


def test_dvc_metrics_show_is_readable_on_the_committed_run() -> None:
    """What ``dvc metrics show`` reads: one small flat file per (condition, head); no other metrics declared."""
    import yaml

    declared = [next(iter(m)) if isinstance(m, dict) else m for stage in yaml.safe_load((ROOT / "dvc.yaml").read_text())[
        "stages"].values() for m in (stage.get("do", stage).get("metrics") or [])]
    assert declared == ["reports/headline"]
    files = sorted((ROOT / "reports" / "headline").rglob("*.json"))
    assert len(files) >= 9 and max(p.stat().st_size for p in files) < 1024
    assert all(np.isscalar(v) or v is None for p in files for v in json.loads(p.read_text()).values())
    assert ".reliocc-output" in (ROOT / ".dvcignore").read_text()  # the folder's marker is not a metric
