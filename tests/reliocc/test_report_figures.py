"""Each figure writes a valid PNG from its inputs, or nothing (None) when they are absent."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from reliocc.report.figures import calibration, maps, robustness, training
from reliocc.report.figures.maps import _paired_indices
from reliocc.report.inputs import ReportInputs, SampleSet, gather_inputs
from tests.reliocc.report_specimen import write_specimen_runs, write_specimen_train_log

PNG = b"\x89PNG\r\n\x1a\n"


def sample_set(names: list[str], rng: np.random.Generator) -> SampleSet:
    labels = rng.integers(0, 3, (len(names), 8, 8, 2)).astype(np.uint8)
    return SampleSet(labels=labels, pred=labels.copy(), confidence=np.ones(labels.shape, np.float32), sigma=None,
                     names=names, path=Path("x.npz"))


def test_no_inputs_no_figures(tmp_path: Path) -> None:
    empty = ReportInputs()
    assert robustness.robustness_figure(empty, "sem", tmp_path / "a.png", dpi=30) is None
    assert calibration.reliability_figure(empty, tmp_path / "b.png", dpi=30) is None
    assert calibration.rejection_figure(empty, tmp_path / "c.png", dpi=30) is None
    assert maps.error_uncertainty_figure({}, tmp_path / "d.png", dpi=30, max_samples=2) is None
    assert training.training_figure({}, tmp_path / "e.png", dpi=30, title="t") is None
    assert list(tmp_path.iterdir()) == []


def test_clean_only_has_no_robustness_figure(tmp_path: Path) -> None:
    write_specimen_runs(tmp_path / "m", ["baseline"], ["clean"], np.random.default_rng(0))
    inputs = gather_inputs(tmp_path / "m")
    assert robustness.robustness_figure(inputs, "geo", tmp_path / "a.png", dpi=30) is None
    assert calibration.reliability_figure(inputs, tmp_path / "b.png", dpi=30).read_bytes()[:8] == PNG


def test_training_figure_with_different_terms(tmp_path: Path) -> None:
    rng = np.random.default_rng(0)
    write_specimen_train_log(tmp_path / "t" / "baseline.csv", ["ce"], 3, rng)
    write_specimen_train_log(tmp_path / "t" / "dul.csv", ["ce", "kl"], 3, rng)
    inputs = gather_inputs(None, [tmp_path / "t"])
    path = training.training_figure(inputs.train_logs, tmp_path / "train.png", dpi=30, title="curves")
    assert path.read_bytes()[:8] == PNG


def test_samples_are_paired_by_frame_name() -> None:
    rng = np.random.default_rng(0)
    a = sample_set(["08/000000", "08/000005", "08/000010"], rng)
    b = sample_set(["08/000010", "08/000000"], rng)
    assert _paired_indices([a, b]) == [(0, 1), (2, 0)]
    c = sample_set(["sample 0", "sample 1"], rng)
    assert _paired_indices([a, c]) == [(0, 0), (1, 1)]  # nothing shared: by position
