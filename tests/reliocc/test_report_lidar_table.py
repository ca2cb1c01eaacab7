"""Table 1 (camera baseline vs the LiDAR reference): rows with intervals, paired differences, the claim's verdict."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import numpy as np
import pytest

from reliocc.report.estimates import BETTER, NOT_RESOLVED, WORSE
from reliocc.report.intervals import IntervalSettings
from reliocc.report.lidar_table import (
    CONTRADICTED, MIXED, MISSING, PARTLY, RELIABILITY, SUPPORTED, claim_verdict, lidar_table, lidar_table_markdown,
)
from tests.reliocc.report_specimen import write_specimen_tree_with_states

BOOT = IntervalSettings()


@pytest.mark.parametrize(("verdicts", "expected"), [
    ({m: BETTER for m in RELIABILITY}, SUPPORTED),
    ({**{m: NOT_RESOLVED for m in RELIABILITY}, "ece_sem": BETTER}, PARTLY),
    ({**{m: BETTER for m in RELIABILITY}, "prr_geo": WORSE}, MIXED),
    ({**{m: NOT_RESOLVED for m in RELIABILITY}, "ece_geo": WORSE}, CONTRADICTED),
    ({m: NOT_RESOLVED for m in RELIABILITY}, NOT_RESOLVED),
    ({**{m: BETTER for m in RELIABILITY}, "prr_sem": MISSING}, MISSING),
])
def test_claim_verdict(verdicts: dict, expected: str) -> None:
    assert claim_verdict({**verdicts, "iou": WORSE}) == expected  # accuracy does not enter the reliability claim


@pytest.fixture(scope="module")
def tree(tmp_path_factory: pytest.TempPathFactory) -> Path:
    root = tmp_path_factory.mktemp("table1")
    write_specimen_tree_with_states(root / "metrics", root / "states", {"baseline": 0.35, "lidar": 0.9}, ("clean",),
                                    np.random.default_rng(7), seeds=[0], streets=4, per_street=3)
    for kind, suffix in (("metrics", ".json"), ("states", ".npz")):  # a LiDAR model identical to the camera baseline
        folder = root / kind / "clean" / "seed0"
        shutil.copy(folder / f"baseline{suffix}", folder / f"twin{suffix}")
    twin = root / "metrics" / "clean" / "seed0" / "twin.json"
    twin.write_text(twin.read_text().replace('"model": "baseline"', '"model": "twin"'))
    return root


def test_table_rows_differences_and_verdicts(tree: Path) -> None:
    block = lidar_table(tree / "metrics", tree / "states", lidar=["lidar", "twin", "absent"], seeds=[0], intervals=BOOT)
    assert block["missing"] == ["absent"] and set(block["rows"]) == {"baseline", "lidar", "twin"}
    assert block["problems"] == []
    docs = {m: json.loads((tree / "metrics" / "clean" / "seed0" / f"{m}.json").read_text())["metrics"]
            for m in ("baseline", "lidar")}
    for metric in block["metrics"]:
        row, camera = block["rows"]["lidar"][metric], block["rows"]["baseline"][metric]
        assert row["value"] == docs["lidar"][metric] and row["low"] <= row["value"] <= row["high"]
        difference = block["differences"]["lidar"][metric]
        assert difference["value"] == pytest.approx(row["value"] - camera["value"])
        assert difference["low"] <= difference["value"] <= difference["high"]
        excludes = difference["low"] > 0 or difference["high"] < 0
        assert (difference["verdict"] != NOT_RESOLVED) == excludes
        # Paired: the twin's difference is exactly 0 on every resampled set of scans.
        twin = block["differences"]["twin"][metric]
        assert twin["value"] == 0 and twin["low"] == 0 and twin["high"] == 0 and twin["verdict"] == NOT_RESOLVED
    verdict = block["verdicts"]["lidar"]
    per_metric = {m: block["differences"]["lidar"][m]["verdict"] for m in RELIABILITY}
    assert verdict["verdict"] == claim_verdict(per_metric)
    assert sorted(verdict["better"] + verdict["worse"] + verdict["not_resolved"]) == sorted(RELIABILITY)
    assert block["verdicts"]["twin"]["verdict"] == NOT_RESOLVED
    # The far more skilled scan model is resolved better on accuracy, and on semantic ECE (its confidence tracks it).
    assert block["differences"]["lidar"]["miou"]["verdict"] == BETTER
    text = lidar_table_markdown(block)
    assert "| `baseline` | camera |" in text and "| `lidar` | LiDAR |" in text and "`lidar` - `baseline`" in text
    assert f"**{verdict['verdict']}**" in text


def test_no_lidar_model_no_table(tree: Path) -> None:
    block = lidar_table(tree / "metrics", tree / "states", lidar=[], seeds=[0], intervals=BOOT)
    assert block["rows"] == {} and block["verdicts"] == {}


def test_without_states_no_intervals_and_no_verdict(tree: Path) -> None:
    block = lidar_table(tree / "metrics", None, lidar=["lidar"], seeds=[0], intervals=BOOT)
    assert block["rows"]["lidar"]["iou"]["low"] is None
    assert block["verdicts"]["lidar"]["verdict"] == NOT_RESOLVED  # nothing is resolved without intervals
