"""Two CPU ranks (gloo) train one model with DDP: same weights on both, rank 0 alone writes."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
import torch
import torch.distributed as dist
import torch.multiprocessing as mp

from reliocc.engine.settings import TrainSettings
from reliocc.losses.weights import OccupancyLossWeights
from reliocc.engine.train import train_model
from reliocc.losses.objective import Objective
from reliocc.models.factory import build_model

from tests.reliocc.fake_camera_batch import small_model, GRID, SMALL_ARCH, FakeDataset, collate


def _worker(rank: int, world: int, folder: str) -> None:
    dist.init_process_group("gloo", init_method=f"file://{folder}/rendezvous", rank=rank, world_size=world)
    try:
        model = small_model("reliocc", seed=0)
        settings = TrainSettings(seeds=(0,), 
            epochs=2, lr=2e-3, weight_decay=0.0, batch_size=1, grad_clip=5.0, workers=0, threads=1, final_lr_ratio=1.0,
            cache_samples=True, occupancy_loss=OccupancyLossWeights(ce=1.0, geo_scal=1.0, sem_scal=1.0), val_every=0,
        )
        written: list[int] = []
        records = train_model(Objective(model, None), FakeDataset(3), settings, seed=0, collate=collate, on_epoch=lambda r: written.append(r.epoch))
        torch.save({k: v.clone() for k, v in model.state_dict().items()}, f"{folder}/rank{rank}.pt")
        Path(f"{folder}/rank{rank}.json").write_text(json.dumps({"written": written, "losses": [r.loss for r in records]}))
    finally:
        dist.destroy_process_group()


@pytest.mark.slow
def test_two_rank_ddp_training(tmp_path: Path) -> None:
    mp.spawn(_worker, args=(2, str(tmp_path)), nprocs=2, join=True)
    a = torch.load(tmp_path / "rank0.pt", weights_only=True)
    b = torch.load(tmp_path / "rank1.pt", weights_only=True)
    assert all(torch.equal(a[k], b[k]) for k in a), "ranks ended with different weights"
    initial = small_model("reliocc", seed=0).state_dict()
    assert any(not torch.equal(a[k], initial[k]) for k in a), "nothing was trained"
    logs = [json.loads((tmp_path / f"rank{r}.json").read_text()) for r in range(2)]
    assert logs[0]["written"] == [1, 2] and logs[1]["written"] == []  # only rank 0 reports epochs
    assert logs[0]["losses"] == logs[1]["losses"]  # losses are all-reduced over ranks
