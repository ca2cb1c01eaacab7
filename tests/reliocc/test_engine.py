"""Training loop: batch order, learning-rate schedule, determinism, logs, divergence."""

from __future__ import annotations

import csv
import dataclasses
import math
from pathlib import Path

import pytest
import torch

from reliocc.classes import NUM_CLASSES
from reliocc.engine.logs import write_training_log
from reliocc.engine.settings import TrainSettings
from reliocc.losses.weights import OccupancyLossWeights
from reliocc.engine.train import EpochBatches, cosine_lr, train_model
from reliocc.errors import TrainingDiverged
from reliocc.errors import ConfigError
from reliocc.losses.objective import Objective
from reliocc.models.checkpoint import file_sha256, save_checkpoint

from tests.reliocc.fake_camera_batch import FakeDataset, collate, small_model

SETTINGS = TrainSettings(
    seeds=(0,),
    epochs=2, lr=2e-3, weight_decay=1e-4, batch_size=2, grad_clip=5.0, workers=0, threads=1, final_lr_ratio=0.1,
    cache_samples=False, occupancy_loss=OccupancyLossWeights(ce=1.0, geo_scal=1.0, sem_scal=1.0), val_every=0,
)


def test_epoch_batches_cover_the_split_in_a_seeded_order() -> None:
    batches = EpochBatches(7, 3, seed=0)
    epoch0 = list(batches)
    assert sorted(i for b in epoch0 for i in b) == list(range(7)) and len(epoch0) == len(batches) == 3
    assert epoch0 == list(EpochBatches(7, 3, seed=0))
    batches.set_epoch(1)
    assert list(batches) != epoch0
    assert list(EpochBatches(7, 3, seed=1)) != epoch0


def test_epoch_batches_shard_evenly_across_ranks() -> None:
    shards = [list(EpochBatches(7, 2, seed=0, rank=r, world=2)) for r in range(2)]
    assert len(shards[0]) == len(shards[1]) == 2  # same number of steps on every rank
    seen = [i for shard in shards for b in shard for i in b]
    assert set(seen) == set(range(7)) and len(seen) == 8  # one wrapped-around repeat


def test_cosine_schedule_endpoints() -> None:
    assert cosine_lr(0, 10, 0.1) == 1.0
    assert math.isclose(cosine_lr(9, 10, 0.1), 0.1)
    assert 0.1 < cosine_lr(5, 10, 0.1) < 1.0


@pytest.mark.parametrize("key, value", [("epochs", 0), ("lr", 0.0), ("grad_clip", -1.0), ("final_lr_ratio", 2.0)])
def test_bad_settings_are_named(key: str, value: float) -> None:
    with pytest.raises(ConfigError, match=f"train.{key}"):
        dataclasses.replace(SETTINGS, **{key: value})


def _train(name: str, tmp: Path, workers: int = 0, cache: bool = False) -> tuple[Path, list]:
    model = small_model(name, seed=0)
    objective = Objective(model, torch.rand(NUM_CLASSES, generator=torch.Generator().manual_seed(0)) + 0.5)
    settings = dataclasses.replace(SETTINGS, workers=workers, cache_samples=cache)
    records = train_model(objective, FakeDataset(4), settings, seed=0, collate=collate)
    path = tmp / f"{name}-{workers}.pt"
    save_checkpoint(path, model, data_manifest_sha256="abc")
    return path, records


@pytest.mark.parametrize("name", ["reliocc", "mcd"])
def test_same_seed_gives_byte_identical_checkpoint(name: str, tmp_path: Path) -> None:
    rng = torch.get_rng_state()
    first, records = _train(name, tmp_path, workers=0)
    second, _ = _train(name, tmp_path, workers=1, cache=True)  # loading draws nothing: workers, cache do not matter
    assert file_sha256(first) == file_sha256(second)
    assert first.read_bytes() == second.read_bytes()
    assert torch.equal(rng, torch.get_rng_state()), "training touched the global RNG"
    assert [r.epoch for r in records] == [1, 2] and all(math.isfinite(r.loss) for r in records)
    terms = set(records[0].terms)
    assert terms == ({"ce", "geo_scal", "sem_scal", "au", "ru"} if name == "reliocc" else {"ce", "geo_scal", "sem_scal"})
    assert records[1].wall_time_s >= records[0].wall_time_s > 0


def test_training_lowers_the_loss_on_a_fixed_batch(tmp_path: Path) -> None:
    model = small_model("baseline", seed=0)
    objective = Objective(model, None)
    settings = dataclasses.replace(SETTINGS, epochs=8, lr=5e-3, batch_size=2)
    records = train_model(objective, FakeDataset(2), settings, seed=0, collate=collate)
    assert records[-1].loss < records[0].loss


def test_divergence_is_a_clear_error() -> None:
    class Exploding(torch.nn.Module):
        def __init__(self) -> None:
            super().__init__()
            self.model = small_model("baseline")
            self.terms = ()

        def forward(self, batch, generator):
            return self.model(batch).logits.sum() * float("nan"), {}

    with pytest.raises(TrainingDiverged, match="lower train.lr"):
        train_model(Exploding(), FakeDataset(2), SETTINGS, seed=0, collate=collate)


def test_training_log_files(tmp_path: Path) -> None:
    model = small_model("hau")
    objective = Objective(model, None)
    settings = dataclasses.replace(SETTINGS, epochs=1)
    records = train_model(objective, FakeDataset(2), settings, seed=0, collate=collate)
    records[0].val.update(iou=0.5)
    write_training_log(tmp_path / "hau.csv", records, objective.terms, ["iou", "miou"])
    rows = list(csv.DictReader((tmp_path / "hau.csv").open()))
    assert list(rows[0]) == ["epoch", "loss", "ce", "geo_scal", "sem_scal", "hau", "lr", "val_iou", "val_miou"]
    assert len(rows) == 1 and float(rows[0]["loss"]) == pytest.approx(records[0].loss, rel=1e-5)
    assert rows[0]["val_iou"] == "0.5" and rows[0]["val_miou"] == "nan"
    first = (tmp_path / "hau.csv").read_bytes()
    records[0].wall_time_s += 10.0  # timings never reach the versioned log
    write_training_log(tmp_path / "hau.csv", records, objective.terms, ["iou", "miou"])
    assert (tmp_path / "hau.csv").read_bytes() == first
