"""``models``, ``train`` and ``calibrate`` sections: architecture, online methods, optimisation."""

from __future__ import annotations

from typing import Any

from pipeline.params.base import StrictModel


class ModelsParams(StrictModel):
    architecture: dict[str, Any]
    online: dict[str, dict[str, Any]]
    offline: dict[str, dict[str, Any]]


class TrainParams(StrictModel):
    epochs: int
    lr: float
    weight_decay: float
    batch_size: int
    grad_clip: float
    workers: int
    threads: int


class CalibrateParams(StrictModel):
    epochs: int
    lr: float
    batch_size: int
