"""Offline calibration methods by name, and the factory that builds one from its config."""

from __future__ import annotations

import zlib
from collections.abc import Mapping
from typing import Any

import numpy as np

from reliocc.calibration.base import Calibrator
from reliocc.calibration.config import parse_config
from reliocc.calibration.depts import DepthAwareScaling
from reliocc.calibration.diris import DirichletScaling
from reliocc.calibration.metac import MetaCalibration
from reliocc.calibration.reliocc import (
    AbsoluteUncertaintyCalibration,
    RelativeUncertaintyCalibration,
    ScalingOnlyCalibration,
    UncertaintyAwareCalibration,
)
from reliocc.calibration.temps import TemperatureScaling
from reliocc.errors import ConfigError

CALIBRATORS: dict[str, type[Calibrator]] = {
    cls.name: cls
    for cls in (
        TemperatureScaling,
        DirichletScaling,
        MetaCalibration,
        DepthAwareScaling,
        UncertaintyAwareCalibration,
        ScalingOnlyCalibration,
        AbsoluteUncertaintyCalibration,
        RelativeUncertaintyCalibration,
    )
}
"""Method name -> class, in the paper's table order (the ReliOcc ablations last)."""

CONFIG_SECTIONS: dict[str, str] = {name: name for name in CALIBRATORS} | {
    "reliocc_cal_scale": "reliocc_cal",
    "reliocc_cal_abs": "reliocc_cal",
    "reliocc_cal_rel": "reliocc_cal",
}
"""Method name -> its section of ``models.offline``: the ablations share ``reliocc_cal``'s values,
so they differ from it only in the loss terms their name switches off."""


def calibrator_class(name: str) -> type[Calibrator]:
    """The class of method ``name`` (ConfigError listing the known names otherwise)."""
    try:
        return CALIBRATORS[name]
    except KeyError:
        raise ConfigError(f"unknown calibration method {name!r}; expected one of {', '.join(CALIBRATORS)}") from None


def build_calibrator(name: str, config: Mapping[str, Any], num_classes: int, feature_dim: int) -> Calibrator:
    """An unfitted calibrator: ``name`` from ``CALIBRATORS``, ``config`` its ``models.offline`` section.

    ``feature_dim`` is D of the voxel features (used by the methods that read them).
    """
    cls = calibrator_class(name)
    return cls(num_classes=num_classes, feature_dim=feature_dim, config=parse_config(cls.Config, name, config))


def method_seed(seed: int, name: str) -> int:
    """A 63-bit seed of method ``name``'s own stream of the master ``seed``.

    Keyed by the name (crc32), so a method gets the same draws whether fitted alone or with others.
    """
    state = np.random.SeedSequence([int(seed), zlib.crc32(name.encode())]).generate_state(2, dtype=np.uint32)
    return (int(state[0]) << 31) ^ int(state[1])
