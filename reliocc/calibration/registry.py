"""Offline calibration methods by name, and the factory that builds one from its config."""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

from reliocc.calibration.depts import DepthAwareScaling
from reliocc.calibration.diris import DirichletScaling
from reliocc.calibration.metac import MetaCalibration, MetaCKeepArgmax
from reliocc.calibration.config import METHOD_SECTIONS
from reliocc.calibration.protocol import Calibrator
from reliocc.calibration.uncertainty_aware import (
    AbsoluteUncertaintyCalibration,
    ArgmaxPreservingCalibration,
    RelativeUncertaintyCalibration,
    ScalingOnlyCalibration,
    UncertaintyAwareCalibration,
)
from reliocc.calibration.temps import TemperatureScaling
from reliocc.errors import ConfigError
from reliocc.schema import parse

CALIBRATORS: dict[str, type[Calibrator]] = {
    cls.name: cls
    for cls in (
        TemperatureScaling,
        DirichletScaling,
        MetaCalibration,
        MetaCKeepArgmax,
        DepthAwareScaling,
        UncertaintyAwareCalibration,
        ScalingOnlyCalibration,
        AbsoluteUncertaintyCalibration,
        RelativeUncertaintyCalibration,
        ArgmaxPreservingCalibration,
    )
}
"""Method name -> class, in the paper's table order (the ReliOcc ablations last)."""

CONFIG_SECTIONS = METHOD_SECTIONS
if tuple(CALIBRATORS) != tuple(METHOD_SECTIONS):  # one list of names: the classes must cover it, in order
    raise ImportError(f"calibrator classes {tuple(CALIBRATORS)} do not match METHOD_SECTIONS {tuple(METHOD_SECTIONS)}")


def calibrator_class(name: str) -> type[Calibrator]:
    """The class of method ``name`` (ConfigError listing the known names otherwise)."""
    try:
        return CALIBRATORS[name]
    except KeyError:
        raise ConfigError(f"unknown calibration method {name!r}; expected one of {', '.join(CALIBRATORS)}") from None


def build_calibrator(name: str, config: Any, num_classes: int, feature_dim: int) -> Calibrator:
    """An unfitted calibrator: ``name`` from ``CALIBRATORS``, ``config`` its ``models.offline`` section
    (the method's config dataclass, or its mapping as stored in a calibrator file).

    ``feature_dim`` is D of the voxel features (used by the methods that read them).
    """
    cls = calibrator_class(name)
    if not isinstance(config, cls.Config):
        config = parse(cls.Config, config, f"models.offline.{CONFIG_SECTIONS[name]}")
    return cls(num_classes=num_classes, feature_dim=feature_dim, config=config)
