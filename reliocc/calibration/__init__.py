"""Offline calibration of a frozen occupancy network: TempS, DiriS, MetaC, DeptS and ReliOcc's
uncertainty-aware calibration with its ablations. See docs/calibration.md."""

from reliocc.calibration.base import Calibrator, FitReport, VoxelBatch, load_calibrator, save_calibrator
from reliocc.calibration.registry import CALIBRATORS, CONFIG_SECTIONS, build_calibrator, calibrator_class, method_seed
from reliocc.calibration.scores import calibration_scores, negative_log_likelihood, predictive_entropy, top1_ece

__all__ = [
    "CALIBRATORS",
    "CONFIG_SECTIONS",
    "Calibrator",
    "FitReport",
    "VoxelBatch",
    "build_calibrator",
    "calibration_scores",
    "calibrator_class",
    "load_calibrator",
    "method_seed",
    "negative_log_likelihood",
    "predictive_entropy",
    "save_calibrator",
    "top1_ece",
]
