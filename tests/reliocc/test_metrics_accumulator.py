"""The accumulator: streaming == all at once, merge == union, state round trips, all_reduce, result keys."""

from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import torch

from reliocc.atomic import write_json
from reliocc.errors import ConfigError, MetricInputError
from reliocc.metrics.accumulators import OccupancyMetrics
from reliocc.metrics.definitions import DEFINITIONS_VERSION

try:
    from test_metrics_naive import random_inputs, to_tensors
except ModuleNotFoundError:  # tests/reliocc became a package
    from tests.reliocc.test_metrics_naive import random_inputs, to_tensors

GRID = (6, 5, 4)


def _scans(seed: int, count: int, *, sigma: bool = False):
    """``count`` scans of GRID as (probs (1,C,X,Y,Z), labels (1,X,Y,Z), sigma or None)."""
    rng = np.random.default_rng(seed)
    out = []
    for _ in range(count):
        probs, labels = random_inputs(rng, int(np.prod(GRID)), sharpness=1.0)
        p, y = to_tensors(probs, labels, GRID)
        s = torch.from_numpy(rng.lognormal(size=GRID).astype(np.float32)).unsqueeze(0) if sigma else None
        out.append((p, y, s))
    return out


def _tallies(metrics: OccupancyMetrics) -> dict[str, torch.Tensor]:
    return {k: v for k, v in metrics.state_dict().items() if isinstance(v, torch.Tensor)}


def _assert_same_state(a: OccupancyMetrics, b: OccupancyMetrics) -> None:
    ta, tb = _tallies(a), _tallies(b)
    assert ta.keys() == tb.keys()
    for key in ta:
        if ta[key].is_floating_point():
            torch.testing.assert_close(ta[key], tb[key], rtol=1e-12, atol=1e-9, msg=key)
        else:
            assert torch.equal(ta[key], tb[key]), key


def test_streaming_equals_all_at_once() -> None:
    scans = _scans(0, 6, sigma=True)
    streamed = OccupancyMetrics(prr_bins=2000)
    for p, y, s in scans:
        streamed.update(p, y, s)
    batched = OccupancyMetrics(prr_bins=2000)
    batched.update(
        torch.cat([p for p, _, _ in scans]), torch.cat([y for _, y, _ in scans]), torch.cat([s for _, _, s in scans])
    )
    _assert_same_state(streamed, batched)
    tiny_chunks = OccupancyMetrics(prr_bins=2000, chunk_voxels=7)
    for p, y, s in scans:
        tiny_chunks.update(p, y, s)
    _assert_same_state(streamed, tiny_chunks)
    assert streamed.compute()["num_scans"] == 6


def test_merge_equals_union() -> None:
    scans = _scans(1, 4)
    whole, left, right = (OccupancyMetrics(prr_bins=500) for _ in range(3))
    for i, (p, y, _) in enumerate(scans):
        whole.update(p, y)
        (left if i % 2 else right).update(p, y)
    merged = left.merge(right)
    _assert_same_state(whole, merged)
    a, b = whole.compute(), merged.compute()
    assert a["prr_sem"] == pytest.approx(b["prr_sem"], abs=1e-12) and a["miou"] == b["miou"]


def test_merge_rejects_other_settings_and_mixed_uncertainty() -> None:
    with pytest.raises(ConfigError, match="prr_bins"):
        OccupancyMetrics(prr_bins=100).merge(OccupancyMetrics(prr_bins=200))
    (p, y, s), = _scans(2, 1, sigma=True)
    with_sigma, without = OccupancyMetrics(prr_bins=100), OccupancyMetrics(prr_bins=100)
    with_sigma.update(p, y, s)
    without.update(p, y)
    with pytest.raises(MetricInputError, match="uncertainty"):
        with_sigma.merge(without)
    with pytest.raises(MetricInputError, match="every update or in none"):
        with_sigma.update(p, y)


def test_state_dict_round_trip_through_torch_save(tmp_path: Path) -> None:
    (p, y, s), = _scans(3, 1, sigma=True)
    metrics = OccupancyMetrics(prr_bins=300)
    metrics.update(p, y, s)
    torch.save(metrics.state_dict(), tmp_path / "state.pt")
    restored = OccupancyMetrics(prr_bins=300)
    restored.load_state_dict(torch.load(tmp_path / "state.pt", weights_only=True))
    _assert_same_state(metrics, restored)
    assert json.dumps(metrics.compute(), sort_keys=True, default=str) == json.dumps(
        restored.compute(), sort_keys=True, default=str
    )
    with pytest.raises(ConfigError, match="prr_bins"):
        OccupancyMetrics(prr_bins=301).load_state_dict(metrics.state_dict())
    broken = metrics.state_dict()
    broken["confusion"] = torch.zeros(3, 3, dtype=torch.int64)
    with pytest.raises(ConfigError, match="confusion"):
        restored.load_state_dict(broken)


def test_failed_update_adds_nothing() -> None:
    (p, y, _), = _scans(4, 1)
    metrics = OccupancyMetrics(prr_bins=100)
    metrics.update(p, y)
    before = _tallies(metrics)
    bad = torch.cat([p, p])
    bad[1, :, 0, 0, 0] = float("nan")
    with pytest.raises(MetricInputError):
        metrics.update(bad, torch.cat([y, y]))
    after = _tallies(metrics)
    assert all(torch.equal(before[k], after[k]) for k in before)


def test_result_has_the_contract_keys_and_writes_as_json(tmp_path: Path) -> None:
    scans = _scans(5, 2, sigma=True)
    metrics = OccupancyMetrics(prr_bins=500)
    for p, y, s in scans:
        metrics.update(p, y, s)
    result = metrics.compute()
    contract = {
        "definitions_version", "num_voxels", "iou", "precision", "recall", "miou", "miou_present",
        "present_classes", "per_class_iou", "ece_geo", "ece_sem", "ece_sem_occupied", "prr_geo",
        "prr_sem", "prr_sem_occupied", "undefined", "reliability", "rejection",
    }
    assert contract <= result.keys()
    assert {"prr_geo_sigma", "prr_sem_sigma", "prr_sem_occupied_sigma"} <= result.keys()
    assert result["definitions_version"] == DEFINITIONS_VERSION
    for view in ("geo", "sem", "sem_occupied"):
        assert set(result["reliability"][view]) == {"bin_lower", "bin_upper", "count", "mean_confidence", "accuracy"}
        assert set(result["rejection"][view]) == {"rejected_fraction", "model", "random", "oracle"}
        assert len(result["rejection"][view]["model"]) == 101
        assert 0 <= result[f"ece_{view}"] <= 1 and -1 <= result[f"prr_{view}"] <= 1
    write_json(tmp_path / "m.json", result)
    loaded = json.loads((tmp_path / "m.json").read_text())
    assert loaded["per_class_iou"].keys() == result["per_class_iou"].keys()


def test_float16_inputs_and_logits_helper() -> None:
    rng = np.random.default_rng(6)
    logits = torch.from_numpy(rng.normal(size=(2, 20, *GRID)).astype(np.float32)) * 3
    labels = torch.from_numpy(rng.integers(0, 20, (2, *GRID)).astype(np.uint8))
    from_logits, from_probs, from_half = (OccupancyMetrics(prr_bins=400) for _ in range(3))
    from_logits.update_logits(logits, labels)
    probs = torch.softmax(logits, 1)
    from_probs.update(probs, labels)
    _assert_same_state(from_logits, from_probs)
    from_half.update(probs.half(), labels)  # float16 storage: sums off by < 1e-3 are accepted
    assert from_half.num_voxels == from_probs.num_voxels


def test_all_reduce_is_a_no_op_without_a_process_group() -> None:
    (p, y, _), = _scans(7, 1)
    metrics = OccupancyMetrics(prr_bins=100)
    metrics.update(p, y)
    before = _tallies(metrics)
    metrics.all_reduce()
    assert all(torch.equal(before[k], v) for k, v in _tallies(metrics).items())


_ALL_REDUCE_SCRIPT = r"""
import sys, torch, torch.distributed as dist, numpy as np
sys.path.insert(0, sys.argv[3])
from test_metrics_accumulator import _scans
from reliocc.metrics.accumulators import OccupancyMetrics
rank, world, init = int(sys.argv[1]), 2, sys.argv[2]
dist.init_process_group("gloo", init_method=init, rank=rank, world_size=world)
metrics = OccupancyMetrics(prr_bins=300)
for i, (p, y, s) in enumerate(_scans(8, 4, sigma=True)):
    if i % world == rank:
        metrics.update(p, y, s)
metrics.all_reduce()
if rank == 0:
    torch.save(metrics.state_dict(), sys.argv[4])
dist.destroy_process_group()
"""


@pytest.mark.slow
def test_all_reduce_over_two_processes_equals_one_accumulator(tmp_path: Path) -> None:
    init = f"file://{tmp_path / 'rendezvous'}"
    here = str(Path(__file__).resolve().parent)
    out = tmp_path / "state.pt"
    procs = [
        subprocess.Popen([sys.executable, "-c", _ALL_REDUCE_SCRIPT, str(rank), init, here, str(out)])
        for rank in range(2)
    ]
    assert all(p.wait(timeout=120) == 0 for p in procs)
    reduced = OccupancyMetrics(prr_bins=300)
    reduced.load_state_dict(torch.load(out, weights_only=True))
    single = OccupancyMetrics(prr_bins=300)
    for p, y, s in _scans(8, 4, sigma=True):
        single.update(p, y, s)
    _assert_same_state(single, reduced)


_DETERMINISM_SCRIPT = r"""
import sys, json
sys.path.insert(0, sys.argv[1])
from test_metrics_accumulator import _scans
from reliocc.metrics.accumulators import OccupancyMetrics
metrics = OccupancyMetrics(prr_bins=300)
for p, y, s in _scans(9, 3, sigma=True):
    metrics.update(p, y, s)
print(json.dumps(metrics.compute(), sort_keys=True, default=str))
"""


def test_identical_results_in_another_process_and_order() -> None:
    here = str(Path(__file__).resolve().parent)
    other = subprocess.run(
        [sys.executable, "-c", _DETERMINISM_SCRIPT, here], capture_output=True, text=True, check=True
    ).stdout.strip()
    metrics = OccupancyMetrics(prr_bins=300)
    for p, y, s in reversed(_scans(9, 3, sigma=True)):
        metrics.update(p, y, s)
    assert json.dumps(metrics.compute(), sort_keys=True, default=str) == other


def test_bad_settings_are_config_errors() -> None:
    for kwargs in ({"num_classes": 1}, {"ece_bins": 0}, {"prr_bins": 1}, {"class_names": ["a"]}, {"num_classes": 300}):
        with pytest.raises(ConfigError):
            OccupancyMetrics(**kwargs)
    assert math.isnan(OccupancyMetrics(prr_bins=10).compute()["prr_sem"])
