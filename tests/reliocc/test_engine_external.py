"""External models: command templates, failing commands, official-format predictions and in-process predictors
scored exactly as the built-in models (the same accumulators, per-scan states that sum to the totals)."""

from __future__ import annotations

import json
import shlex
from pathlib import Path
from types import SimpleNamespace

import numpy as np
import pytest
import torch

from reliocc.classes import IGNORE, NUM_CLASSES
from reliocc.data.grid import VoxelGrid
from reliocc.engine.external import (
    ExternalModelError,
    command_line,
    evaluate_prediction_tree,
    evaluate_predictor,
    load_predictor,
    run_command,
)
from reliocc.engine.settings import EvaluationSettings
from reliocc.errors import ConfigError, DataFormatError
from reliocc.metrics.accumulators import OccupancyMetrics
from reliocc.metrics.bootstrap import point_metrics
from reliocc.metrics.label_predictions import prediction_probabilities, read_label_prediction, plan_label_predictions, write_label_prediction

GRID = (8, 8, 4)
VGRID = VoxelGrid(shape=GRID, voxel_size=6.4, origin=(0.0, -25.6, -2.0))
SETTINGS = EvaluationSettings(batch_size=2, workers=0, ece_bins=15, prr_bins=10000, save_samples=0, seed=0,
                              state_prr_bins=1000, street_frames=0)
FRAMES = {"08": [0, 5, 10], "09": [0]}


def labels_of(sequence: str, frame: int) -> np.ndarray:
    rng = np.random.default_rng(int(sequence) * 100 + frame)
    labels = rng.integers(0, NUM_CLASSES, GRID).astype(np.uint8)
    labels[rng.random(GRID) < 0.1] = IGNORE
    return labels


def probs_of(sequence: str, frame: int) -> torch.Tensor:
    g = torch.Generator().manual_seed(int(sequence) * 100 + frame + 7)
    return torch.softmax(3 * torch.randn((NUM_CLASSES, *GRID), generator=g), dim=0)


def test_command_line_fills_and_quotes_every_placeholder(tmp_path: Path) -> None:
    line = command_line("run.py --dataset {dataset} --predictions {predictions} --c {condition} --s {sequences} --grid {grid}",
                        dataset=tmp_path / "a b", predictions=tmp_path / "p", condition="fog-strong", sequences=["08", "09"],
                        grid=(128, 128, 16))
    words = shlex.split(line)
    assert words[2] == str(tmp_path / "a b") and words[6:] == ["fog-strong", "--s", "08", "09", "--grid", "128", "128", "16"]
    with pytest.raises(ConfigError, match="placeholder 'data'"):
        command_line("run.py {data}", dataset=tmp_path, predictions=tmp_path, condition="clean", sequences=[], grid=(1, 1, 1))


def test_a_failing_command_is_one_line_with_its_exit_code(tmp_path: Path) -> None:
    with pytest.raises(ExternalModelError, match=r"exited with 3: no checkpoint here"):
        run_command("echo starting; echo 'no checkpoint here' >&2; exit 3", cwd=tmp_path)
    run_command("true", cwd=tmp_path)


def test_predictions_are_scored_as_their_probabilities_with_states(tmp_path: Path) -> None:
    for sequence, frames in FRAMES.items():
        for frame in frames:
            write_label_prediction(tmp_path, sequence, frame, probs_of(sequence, frame), dtype=np.float32)
    result = evaluate_prediction_tree(tmp_path, FRAMES, labels_of, name="foreign", condition="clean", grid=VGRID,
                                      settings=SETTINGS, data_fingerprint="sha256:x")
    reference = OccupancyMetrics(NUM_CLASSES, 15, 10000)
    for item in plan_label_predictions(tmp_path, FRAMES, grid_shape=GRID):
        probs = torch.from_numpy(prediction_probabilities(read_label_prediction(item, GRID))).unsqueeze(0)
        reference.update(probs, torch.from_numpy(labels_of(item.sequence, item.frame)).unsqueeze(0),
                         voxel_range=torch.from_numpy(VGRID.centre_range()))
    document = result.document
    assert json.dumps(document["metrics"], sort_keys=True) == json.dumps(reference.compute(), sort_keys=True)  # NaN alike
    assert document["run"]["external"] is True and document["run"]["num_samples"] == 4
    assert document["metrics"]["ece_by_range_0_20_sem"] == document["metrics"]["ece_by_range_0_20_sem"]  # not NaN: ranges given
    assert document["model"] == "foreign" and document["run"]["data_fingerprint"] == "sha256:x"
    assert result.states is not None and result.states.num_scans == 4
    assert point_metrics(result.states)["iou"] == document["metrics"]["iou"]
    assert sorted(set(result.states.streets)) == ["08", "09"]


def test_a_missing_prediction_file_is_named(tmp_path: Path) -> None:
    write_label_prediction(tmp_path, "08", 0, probs_of("08", 0))
    with pytest.raises(DataFormatError, match="000005"):
        evaluate_prediction_tree(tmp_path, {"08": [0, 5]}, labels_of, name="x", condition="clean", grid=VGRID,
                                 settings=SETTINGS, data_fingerprint="sha256:x")


class ConstantPredictor:
    """A foreign in-process model: the same probabilities for every scan (and a sigma)."""

    def predict(self, batch):
        b = batch.labels.shape[0]
        return probs_of("08", 0).unsqueeze(0).expand(b, -1, -1, -1, -1), torch.ones((b, *GRID))


def constant_factory() -> ConstantPredictor:
    return ConstantPredictor()


class _Batch(SimpleNamespace):
    def to(self, device):
        return self


def test_an_in_process_predictor_is_scored_like_a_network() -> None:
    scans = [("08", f) for f in FRAMES["08"]]
    loader = [_Batch(labels=torch.from_numpy(np.stack([labels_of(s, f) for s, f in scans])).long(),
                     sequence=[s for s, _ in scans], frame=torch.tensor([f for _, f in scans]))]
    result = evaluate_predictor(f"{__name__}:constant_factory", loader, name="inproc", condition="clean", grid=VGRID,
                                settings=SETTINGS, data_fingerprint="sha256:y")
    reference = OccupancyMetrics(NUM_CLASSES, 15, 10000)
    reference.update(probs_of("08", 0).unsqueeze(0).expand(3, -1, -1, -1, -1), loader[0].labels)
    assert result.document["metrics"]["iou"] == reference.compute()["iou"]
    assert result.document["metrics"]["ece_sem"] == pytest.approx(reference.compute()["ece_sem"], abs=1e-6)
    assert result.document["run"]["source"] == "python" and result.states.num_scans == 3


def test_bad_factories_are_one_line() -> None:
    with pytest.raises(ExternalModelError, match="package.module:factory"):
        load_predictor("no_colon")
    with pytest.raises(ExternalModelError, match="ModuleNotFoundError"):
        load_predictor("no.such.module:make")
    with pytest.raises(ExternalModelError, match="no predict"):
        load_predictor("builtins:object")
