"""The offline calibrators' settings: one frozen dataclass per method (``models.offline``) and the
fitting settings (``calibrate.fit``), with their range checks. ``reliocc.schema.parse`` builds
them from mappings; every value comes from params.yaml (no defaults).
"""

from __future__ import annotations

from dataclasses import dataclass

from reliocc.errors import ConfigError

MIN_DEPTH_SCALE = 1e-2
"""Floor of DeptS's alpha = k1 d + k2 (a numerical guard: the temperature alpha T stays > 0)."""
MIN_TEMPERATURE = 1e-2
"""Floor of ReliOcc's T_sigma (a numerical guard that keeps the temperature positive)."""
SIGMA_FLOOR = 1e-4
"""ReliOcc's sigma = softplus(.) + SIGMA_FLOOR > 0, so lambda = sigma_i / (sigma_i + sigma_j) is defined."""


METHOD_SECTIONS: dict[str, str] = {
    "temps": "temps",
    "diris": "diris",
    "metac": "metac",
    "metac_keep": "metac",
    "depts": "depts",
    "reliocc_cal": "reliocc_cal",
    "reliocc_cal_scale": "reliocc_cal",
    "reliocc_cal_abs": "reliocc_cal",
    "reliocc_cal_rel": "reliocc_cal",
    "reliocc_cal_noaffine": "reliocc_cal",
}
"""Every offline method, in the paper's table order (the ReliOcc ablations last) -> its section of
``models.offline``: the ablations share ``reliocc_cal``'s values and differ from it only in the loss
terms their name switches off; ``metac_keep`` shares ``metac``'s (the same fit, the argmax kept at the
rejected voxels). ``reliocc.calibration.registry`` maps each name to its class."""


def _require(condition: bool, method: str, message: str) -> None:
    if not condition:
        raise ConfigError(f"{method}: {message}")


@dataclass(frozen=True, slots=True, kw_only=True)
class TempSConfig:
    init_temperature: float  # T before fitting (1 = the uncalibrated softmax)

    def __post_init__(self) -> None:
        _require(self.init_temperature > 0, "temps", f"init_temperature must be > 0, got {self.init_temperature}")


@dataclass(frozen=True, slots=True, kw_only=True)
class DiriSConfig:
    odir_lambda: float  # weight of the off-diagonal penalty (normalised by C (C - 1))
    odir_mu: float      # weight of the bias penalty (normalised by C)

    def __post_init__(self) -> None:
        _require(self.odir_lambda >= 0 and self.odir_mu >= 0, "diris",
                 f"odir_lambda and odir_mu must be >= 0, got {self.odir_lambda}, {self.odir_mu}")


@dataclass(frozen=True, slots=True, kw_only=True)
class MetaCConfig:
    miscoverage: float        # target fraction of correct voxels above the threshold (Meta-Cal alpha)
    threshold_samples: int    # at most this many correct voxels set the threshold (Meta-Cal: 500)
    init_temperature: float   # T before fitting

    def __post_init__(self) -> None:
        _require(0 < self.miscoverage < 1, "metac", f"miscoverage must be in (0, 1), got {self.miscoverage}")
        _require(self.threshold_samples >= 1, "metac", f"threshold_samples must be >= 1, got {self.threshold_samples}")
        _require(self.init_temperature > 0, "metac", f"init_temperature must be > 0, got {self.init_temperature}")


@dataclass(frozen=True, slots=True, kw_only=True)
class DeptSConfig:
    threshold: float   # eta, entropy in nats separating the two temperatures
    init_t1: float     # temperature of high-entropy voxels before fitting (> init_t2)
    init_t2: float     # temperature of low-entropy voxels before fitting
    init_k1: float     # depth slope of alpha, 1/m
    init_k2: float     # depth intercept of alpha

    def __post_init__(self) -> None:
        _require(self.threshold >= 0, "depts", f"threshold must be >= 0 nats, got {self.threshold}")
        _require(self.init_t1 > self.init_t2 > 0, "depts",
                 f"expected init_t1 > init_t2 > 0, got {self.init_t1}, {self.init_t2}")
        _require(self.init_k2 > MIN_DEPTH_SCALE, "depts", f"init_k2 must be > {MIN_DEPTH_SCALE}, got {self.init_k2}")


@dataclass(frozen=True, slots=True, kw_only=True)
class ReliOccCalConfig:
    hidden: int            # width of the uncertainty MLP's hidden layer
    init_sigma: float      # sigma of every voxel before fitting
    init_k1: float         # T_sigma slope before fitting
    init_k2: float         # T_sigma intercept before fitting
    affine: bool           # learn the diagonal W and bias b (paper); false keeps the argmax
    weight_au: float       # weight of L_au (paper: 1.5)
    weight_ru: float       # weight of L_ru (paper: 1.0)
    weight_calib: float    # weight of L_calib (paper: 4.0)

    def __post_init__(self) -> None:
        name = "reliocc_cal"
        _require(self.hidden >= 1, name, f"hidden must be >= 1, got {self.hidden}")
        _require(self.init_sigma > SIGMA_FLOOR, name, f"init_sigma must be > {SIGMA_FLOOR}, got {self.init_sigma}")
        _require(self.init_k2 > MIN_TEMPERATURE, name, f"init_k2 must be > {MIN_TEMPERATURE}, got {self.init_k2}")
        _require(min(self.weight_au, self.weight_ru) >= 0 and self.weight_calib > 0, name,
                 f"expected weight_au, weight_ru >= 0 and weight_calib > 0, got "
                 f"{self.weight_au}, {self.weight_ru}, {self.weight_calib}")


@dataclass(frozen=True, slots=True, kw_only=True)
class OfflineConfigs:
    """``models.offline``: one section per method family; the ReliOcc ablations share ``reliocc_cal``."""

    temps: TempSConfig
    diris: DiriSConfig
    metac: MetaCConfig
    depts: DeptSConfig
    reliocc_cal: ReliOccCalConfig


@dataclass(frozen=True, slots=True, kw_only=True)
class FitSettings:
    """``calibrate.fit``: how every calibrator is fitted (AdamW over shuffled voxel batches).

    Attributes:
        seed: master seed of the fits; each method draws from its own named stream of it.
        steps: optimiser steps (cycling through shuffled passes over the calib voxels).
        lr: AdamW learning rate.
        weight_decay: AdamW decoupled weight decay.
        batch_size: voxels per step.
        log_every: steps per row of the fitting curve.
    """

    seed: int
    steps: int
    lr: float
    weight_decay: float
    batch_size: int
    log_every: int

    def __post_init__(self) -> None:
        _require(self.steps >= 1 and self.batch_size >= 1 and self.log_every >= 1, "calibrate.fit",
                 f"steps, batch_size and log_every must be >= 1, got {self.steps}, {self.batch_size}, {self.log_every}")
        _require(self.lr > 0 and self.weight_decay >= 0, "calibrate.fit",
                 f"expected lr > 0 and weight_decay >= 0, got {self.lr}, {self.weight_decay}")
