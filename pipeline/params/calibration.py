"""``models.offline`` (one section per offline calibration method) and ``calibrate`` (fitting).

The fields mirror the method configs in ``reliocc/calibration/`` (a test checks they match);
their meanings, units and the reasons for the values are in the comments of ``params.yaml``.
"""

from __future__ import annotations

from pydantic import Field

from pipeline.params.base import StrictModel


class TempSParams(StrictModel):
    init_temperature: float = Field(gt=0)


class DiriSParams(StrictModel):
    odir_lambda: float = Field(ge=0)
    odir_mu: float = Field(ge=0)


class MetaCParams(StrictModel):
    miscoverage: float = Field(gt=0, lt=1)
    threshold_samples: int = Field(ge=1)
    init_temperature: float = Field(gt=0)


class DeptSParams(StrictModel):
    threshold: float = Field(ge=0)
    init_t1: float = Field(gt=0)
    init_t2: float = Field(gt=0)
    init_k1: float
    init_k2: float = Field(gt=0)


class ReliOccCalParams(StrictModel):
    hidden: int = Field(ge=1)
    init_sigma: float = Field(gt=0)
    init_k1: float
    init_k2: float = Field(gt=0)
    affine: bool
    weight_au: float = Field(ge=0)
    weight_ru: float = Field(ge=0)
    weight_calib: float = Field(gt=0)


class OfflineParams(StrictModel):
    """One section per method; ``reliocc_cal`` also configures its ablations (scale, abs, rel)."""

    temps: TempSParams
    diris: DiriSParams
    metac: MetaCParams
    depts: DeptSParams
    reliocc_cal: ReliOccCalParams


OFFLINE_METHODS = (
    "temps", "diris", "metac", "depts", "reliocc_cal", "reliocc_cal_scale", "reliocc_cal_abs", "reliocc_cal_rel",
)
"""Every offline method ``evaluate.calibrators`` may name (``reliocc.calibration.CALIBRATORS``; a test keeps them equal)."""
