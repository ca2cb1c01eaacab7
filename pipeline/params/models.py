"""``models``, ``train`` and ``calibrate`` sections: architecture, online methods, optimisation.

``ArchitectureParams`` and the online method models mirror ``reliocc.models.config`` (a test
checks the fields match); meanings, units and the reasons for the values are in ``params.yaml``.
"""

from __future__ import annotations

from typing import Annotated, Literal, Union

from pydantic import Field

from pipeline.params.base import StrictModel
from pipeline.params.calibration import OfflineParams


class ArchitectureParams(StrictModel):
    encoder_channels: list[Annotated[int, Field(ge=1)]] = Field(min_length=2)
    image_features: int = Field(ge=1)
    fusion: Literal["mean", "mean_max", "mean_max_var"]
    min_depth_m: float = Field(gt=0)
    voxel_channels: int = Field(ge=1)
    bev_channels: int = Field(ge=1)
    bev_blocks: int = Field(ge=0)
    column_channels: int = Field(ge=1)
    feature_dim: int = Field(ge=1)
    norm_groups: int = Field(ge=1)
    location_prior: bool
    history_grad: bool


class BaselineParams(StrictModel):
    method: Literal["baseline"]


class ReliOccParams(StrictModel):
    method: Literal["reliocc"]
    alpha: float = Field(ge=0)
    beta: float = Field(ge=0)
    sigma_hidden: int = Field(ge=1)


class HAUParams(StrictModel):
    method: Literal["hau"]
    weight: float = Field(gt=0)
    samples: int = Field(ge=1)


class DULParams(StrictModel):
    method: Literal["dul"]
    weight: float = Field(gt=0)
    kl_weight: float = Field(ge=0)


class MCDParams(StrictModel):
    method: Literal["mcd"]
    dropout: float = Field(gt=0, lt=1)
    test_samples: int = Field(ge=1)


OnlineMethodParams = Annotated[
    Union[BaselineParams, ReliOccParams, HAUParams, DULParams, MCDParams], Field(discriminator="method")
]


class ModelsParams(StrictModel):
    architecture: ArchitectureParams
    online: dict[str, OnlineMethodParams]  # model name -> its method and settings
    offline: OfflineParams  # one section per offline method: pipeline/params/calibration.py


class OccupancyLossWeights(StrictModel):
    ce: float = Field(ge=0)
    geo_scal: float = Field(ge=0)
    sem_scal: float = Field(ge=0)


class TrainParams(StrictModel):
    epochs: int = Field(ge=1)
    lr: float = Field(gt=0)
    final_lr_ratio: float = Field(ge=0, le=1)
    weight_decay: float = Field(ge=0)
    batch_size: int = Field(ge=1)
    grad_clip: float = Field(ge=0)
    workers: int = Field(ge=0)
    threads: int = Field(ge=1)
    cache_samples: bool
    occupancy_loss: OccupancyLossWeights


class CalibrateParams(StrictModel):
    """How every offline calibrator is fitted on the ``calib`` split (network frozen)."""

    seed: int
    steps: int = Field(ge=1)
    lr: float = Field(gt=0)
    weight_decay: float = Field(ge=0)
    batch_size: int = Field(ge=1)
    scans_per_batch: int = Field(ge=1)
    workers: int = Field(ge=0)
    threads: int = Field(ge=1)
    fit_threads: int = Field(ge=1)
    log_every: int = Field(ge=1)
