"""Inference: streamed metrics per head, calibrators, MC dropout, saved samples, frozen outputs."""

from __future__ import annotations

import json
from pathlib import Path

import numpy as np
import pytest
import torch

from reliocc.classes import IGNORE, NUM_CLASSES
from reliocc.engine.infer import collect_voxel_outputs, run_evaluation, save_samples_npz, spread_samples
from reliocc.errors import ConfigError
from reliocc.metrics.accumulators import OccupancyMetrics
from reliocc.metrics.bootstrap import point_metrics
from reliocc.models.factory import build_model

from tests.reliocc.fake_camera_batch import small_model, GRID, SMALL_ARCH, make_batch

LOADER = [make_batch(2, 2, seed=s) for s in range(2)]
METRICS = {"ece_bins": 15, "prr_bins": 1000}


class Softmax(torch.nn.Module):
    """A calibrator that changes nothing (checks the flattening round trip)."""

    def forward(self, logits, *, features=None, depth=None):
        assert features is not None and depth is not None and depth.shape == logits.shape[:1]
        return torch.softmax(logits, dim=1)


class Temperature(torch.nn.Module):
    def forward(self, logits, *, features=None, depth=None):
        return torch.softmax(logits / 3.0, dim=1)


def test_metrics_match_a_direct_accumulation() -> None:
    model = small_model("baseline").eval()
    got = run_evaluation(model, LOADER, "cpu", metric_kwargs=METRICS).metrics
    direct = OccupancyMetrics(NUM_CLASSES, **METRICS)
    with torch.no_grad():
        for batch in LOADER:
            direct.update(torch.softmax(model(batch).logits, 1), batch.labels)
    expected = direct.compute()
    assert set(got) == {"model"}
    for key in ("iou", "miou", "ece_sem", "ece_geo", "num_voxels"):
        assert got["model"][key] == pytest.approx(expected[key], nan_ok=True)


def test_each_calibrator_gets_its_own_metrics() -> None:
    model = small_model("baseline").eval()
    heads = {"baseline": None, "same": Softmax(), "hot": Temperature()}
    got = run_evaluation(model, LOADER, "cpu", calibrators=heads, metric_kwargs=METRICS).metrics
    assert set(got) == set(heads)
    for key in ("iou", "miou", "ece_sem", "prr_sem"):
        assert got["same"][key] == pytest.approx(got["baseline"][key], nan_ok=True)
    assert got["hot"]["iou"] == pytest.approx(got["baseline"]["iou"])  # temperature keeps the argmax
    assert got["hot"]["ece_sem"] != pytest.approx(got["baseline"]["ece_sem"])


def test_saved_samples_follow_the_contract(tmp_path: Path) -> None:
    model = small_model("reliocc").eval()
    wanted = spread_samples([("00", 0), ("00", 1), ("01", 5), ("01", 6)], 3)
    assert wanted == [("00", 0), ("01", 5), ("00", 1)]  # each street's first scan, then their last ones
    result = run_evaluation(model, LOADER, "cpu", calibrators={"reliocc": None, "same": Softmax()}, save_samples=wanted,
                            metric_kwargs=METRICS)
    assert result.num_samples == 4
    arrays = result.samples["reliocc"]
    assert arrays["labels"].shape == (3, *GRID.shape) and arrays["labels"].dtype == np.uint8
    assert arrays["pred"].dtype == np.uint8 and arrays["confidence"].dtype == np.float16
    assert arrays["sigma"].shape == (3, *GRID.shape) and arrays["sigma"].dtype == np.float16
    assert list(arrays["sequence"]) == ["00", "00", "01"] and arrays["frame"].tolist() == [0, 1, 5]  # loader order
    assert np.array_equal(arrays["labels"][2], LOADER[1].labels[0].numpy().astype(np.uint8))
    assert "sigma" not in result.samples["same"]
    assert float(arrays["confidence"].min()) >= 1.0 / NUM_CLASSES - 1e-3
    path = tmp_path / "s.npz"
    save_samples_npz(path, arrays)
    with np.load(path) as loaded:
        assert set(loaded.files) == {"labels", "pred", "confidence", "sigma", "sequence", "frame"}


def test_per_scan_states_sum_to_the_totals() -> None:
    model = small_model("reliocc").eval()
    kwargs = {"calibrators": {"reliocc": None, "same": Softmax()}, "uncertainty": True, "metric_kwargs": METRICS}
    plain = run_evaluation(model, LOADER, "cpu", **kwargs)
    kept = run_evaluation(model, LOADER, "cpu", state_prr_bins=METRICS["prr_bins"] // 10, **kwargs)
    assert json.dumps(kept.metrics, sort_keys=True) == json.dumps(plain.metrics, sort_keys=True)  # no total changes (NaN-safe)
    states = kept.states["reliocc"]
    assert states.scans == ("00/000000", "00/000001", "01/000005", "01/000006") and states.streets == ("00", "00", "01", "01")
    assert states.has_uncertainty and not kept.states["same"].has_uncertainty
    assert point_metrics(states)["iou"] == plain.metrics["reliocc"]["iou"]
    blocks = run_evaluation(model, LOADER, "cpu", state_prr_bins=METRICS["prr_bins"] // 10, street_frames=5, **kwargs)
    assert blocks.states["reliocc"].streets == ("00/0", "00/0", "01/1", "01/1")


def test_uncertainty_ranking_adds_sigma_metrics() -> None:
    model = small_model("reliocc").eval()
    got = run_evaluation(model, LOADER, "cpu", uncertainty=True, metric_kwargs=METRICS).metrics["model"]
    assert any(key.endswith("_sigma") for key in got)


def test_mc_dropout_evaluation_is_seeded() -> None:
    model = small_model("mcd").eval()
    a = run_evaluation(model, LOADER, "cpu", mc_samples=3, seed=1, metric_kwargs=METRICS).metrics["model"]
    b = run_evaluation(model, LOADER, "cpu", mc_samples=3, seed=1, metric_kwargs=METRICS).metrics["model"]
    plain = run_evaluation(model, LOADER, "cpu", metric_kwargs=METRICS).metrics["model"]
    assert a["ece_sem"] == b["ece_sem"] and a["ece_sem"] != plain["ece_sem"]
    with pytest.raises(ConfigError, match="calibrators need"):
        run_evaluation(model, LOADER, "cpu", mc_samples=3, calibrators={"x": Softmax()}).metrics
    with pytest.raises(ConfigError, match="no dropout"):
        run_evaluation(small_model("baseline"), LOADER, "cpu", mc_samples=2).metrics


def test_trivial_predictors_evaluate() -> None:
    got = run_evaluation(small_model("empty"), LOADER, "cpu", metric_kwargs=METRICS).metrics["model"]
    assert got["iou"] == 0.0


def test_collect_voxel_outputs_keeps_valid_voxels_with_their_depth() -> None:
    model = small_model("baseline").eval()
    outputs = collect_voxel_outputs(model, LOADER, "cpu")
    labels = torch.cat([b.labels.reshape(-1) for b in LOADER])
    valid = labels != IGNORE
    assert len(outputs) == int(valid.sum())
    assert torch.equal(outputs.labels, labels[valid])
    assert outputs.logits.shape == (len(outputs), NUM_CLASSES) and outputs.features.shape == (len(outputs), model.feature_dim)
    depth = torch.from_numpy(np.linalg.norm(GRID.centres(), axis=-1).reshape(-1)).repeat(4)[valid]
    torch.testing.assert_close(outputs.depth, depth.float())
    with torch.no_grad():
        first = model(LOADER[0]).logits[0].movedim(0, -1).reshape(-1, NUM_CLASSES)
    torch.testing.assert_close(outputs.logits[: int(valid[: GRID.num_voxels].sum())], first[valid[: GRID.num_voxels]])
    with pytest.raises(ConfigError, match="no batches"):
        collect_voxel_outputs(model, [], "cpu")
