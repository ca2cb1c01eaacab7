"""Calibrator fit variance: bootstrap resamples of the calib streets, their layout, and the report's spread."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from reliocc.engine.calibration import bootstrap_rows, street_of, street_rows
from reliocc.engine.condition import HeadFolders, remove_other_heads
from reliocc.layout import Layout, parse_resample_head, resample_file, resample_head
from reliocc.report.calibrator_spread import SPREAD_METRICS, calibrator_spread, spread_of, spread_table
from reliocc.seeds import numpy_rng

ITEMS = [("10", 0), ("10", 5), ("11", 0), ("12", 0), ("12", 5), ("12", 10)]
COUNTS = [3, 2, 4, 1, 2, 5]


def test_streets_are_sequences_or_blocks_of_frames() -> None:
    assert street_of("08", 1234, 0) == "08" and street_of("08", 1234, 500) == "08/2"
    rows = street_rows(ITEMS, COUNTS, 0)
    assert list(rows) == ["10", "11", "12"]
    assert rows["10"].tolist() == [0, 1, 2, 3, 4] and rows["11"].tolist() == [5, 6, 7, 8]
    assert rows["12"].tolist() == list(range(9, 17))
    blocks = street_rows(ITEMS, COUNTS, 10)
    assert list(blocks) == ["10/0", "11/0", "12/0", "12/1"] and blocks["12/1"].tolist() == [12, 13, 14, 15, 16]
    with pytest.raises(Exception, match="row counts"):
        street_rows(ITEMS, COUNTS[:-1], 0)


def test_bootstrap_draws_streets_with_replacement_from_a_named_stream() -> None:
    rows = street_rows(ITEMS, COUNTS, 0)
    index, drawn = bootstrap_rows(rows, seed=0, resample=1)
    expected = [sorted(rows)[int(i)] for i in numpy_rng(0, "calibrate", "resample", 1).integers(0, 3, size=3)]
    assert drawn == expected and len(drawn) == len(rows)
    assert index.tolist() == torch.cat([rows[s] for s in drawn]).tolist()  # a street drawn twice counts twice
    again, drawn_again = bootstrap_rows(dict(reversed(list(rows.items()))), seed=0, resample=1)  # order of the mapping
    assert drawn_again == drawn and torch.equal(again, index)
    draws = {tuple(bootstrap_rows(rows, seed=0, resample=k)[1]) for k in range(20)}
    assert len(draws) > 5  # the resamples differ
    assert any(len(set(d)) < 3 for d in draws)  # with replacement: some repeat a street


def test_the_layout_of_resampled_calibrators() -> None:
    layout = Layout()
    assert resample_head("metac_keep", 2) == "metac_keep@r2" and parse_resample_head("metac_keep@r2") == ("metac_keep", 2)
    for bad in ("temps", "temps@r", "temps@rx", "@r1", "temps@r01"):
        assert parse_resample_head(bad) is None
    assert layout.resampled_calibrator("temps", 3, 1) == Path("models/seed3/offline/resamples/temps@r1.pt")
    assert layout.resample_results("metrics", "clean", 0) == Path("reports/metrics/clean/seed0/resamples")
    assert resample_file(Path("x"), "temps", 0, ".pt") == Path("x/resamples/temps@r0.pt")
    with pytest.raises(ValueError):
        resample_head("temps", -1)


def test_heads_of_other_resamples_are_removed(tmp_path: Path) -> None:
    folders = HeadFolders(metrics=tmp_path / "m")
    folders.metrics.mkdir()
    for head in ("temps@r0", "temps@r1", "temps@r4"):
        (folders.metrics / f"{head}.json").write_text("{}")
    removed = remove_other_heads(folders, {"temps@r0", "temps@r1"})
    assert [p.name for p in removed] == ["temps@r4.json"]
    assert sorted(p.name for p in folders.metrics.iterdir()) == ["temps@r0.json", "temps@r1.json"]
    assert remove_other_heads(HeadFolders(metrics=tmp_path / "absent"), set()) == []


def test_spread_statistics() -> None:
    entry = spread_of(0.05, {0: {0: 0.04, 1: 0.06, 2: 0.08}})
    assert entry["single"] == 0.05 and entry["n"] == 3
    assert entry["mean"] == pytest.approx(0.06) and entry["min"] == 0.04 and entry["max"] == 0.08
    assert entry["sd"] == pytest.approx(np.std([0.04, 0.06, 0.08], ddof=1))
    assert entry["values"] == {"0/r0": 0.04, "0/r1": 0.06, "0/r2": 0.08}
    two = spread_of(0.05, {0: {0: 0.04, 1: 0.06}, 1: {0: 0.10, 1: 0.14}})  # pooled within-seed sd, not the seeds' spread
    assert two["sd"] == pytest.approx(math.sqrt((np.var([0.04, 0.06], ddof=1) + np.var([0.10, 0.14], ddof=1)) / 2))
    assert two["min"] == 0.04 and two["max"] == 0.14 and two["n"] == 4
    undefined = spread_of(math.nan, {0: {0: math.nan, 1: 0.2}})
    assert undefined["single"] is None and undefined["n"] == 1 and undefined["sd"] is None and undefined["mean"] == 0.2


def _document(path: Path, head: str, values: dict[str, float | None]) -> None:
    path.parent.mkdir(parents=True, exist_ok=True)
    metrics = {"iou": 0.3, "miou": 0.1, "per_class_iou": {}, **values}
    path.write_text(json.dumps({"model": head, "condition": "clean", "metrics": metrics, "run": {}}))


def test_calibrator_spread_reads_the_layout(tmp_path: Path) -> None:
    layout = Layout(metrics=tmp_path)
    rng = np.random.default_rng(0)
    truth: dict[str, dict[str, list[float]]] = {}
    for name in ("temps", "metac"):
        _document(layout.result("metrics", "clean", name, 0), name, {m: 0.1 for m in SPREAD_METRICS})
        for k in range(3):
            values = {m: float(rng.uniform(0, 1)) for m in SPREAD_METRICS}
            for m, v in values.items():
                truth.setdefault(name, {}).setdefault(m, []).append(v)
            _document(resample_file(layout.results("metrics", "clean", 0), name, k, ".json"), resample_head(name, k), values)
    # Noise the module must not read: another condition, another calibrator, a file that is no resample head.
    _document(resample_file(layout.results("metrics", "fog-strong", 0), "temps", 0, ".json"), "temps@r0", {"ece_sem": 9.0})
    _document(resample_file(layout.results("metrics", "clean", 0), "diris", 0, ".json"), "diris@r0", {"ece_sem": 9.0})
    _document(layout.resample_results("metrics", "clean", 0) / "temps@r1x.json", "temps@r1x", {"ece_sem": 9.0})
    block = calibrator_spread(tmp_path, ["temps", "metac", "depts"], seeds=[0])
    assert block["resamples"] == 3 and list(block["calibrators"]) == ["temps", "metac"]
    assert block["missing"] == [str(layout.result("metrics", "clean", "depts", 0))]
    for name, by_metric in truth.items():
        for metric, values in by_metric.items():
            entry = block["calibrators"][name][metric]
            assert entry["single"] == 0.1 and entry["n"] == 3
            assert entry["mean"] == pytest.approx(np.mean(values)) and entry["sd"] == pytest.approx(np.std(values, ddof=1))
            assert entry["min"] == min(values) and entry["max"] == max(values)
    table = spread_table(block)
    assert table.count("\n") == 3 and "| `temps` | 10.00 |" in table and "(n = 3)" in table
