"""Deterministic camera corruptions for frame sequences: frame drop, sunlight, fog, rain.

Sample every random parameter into a frozen, JSON-serialisable record keyed by (seed,
corruption, severity, sequence, frame), then apply it with a pure function, in numpy/OpenCV on
uint8 (T, H, W, 3) frames or in torch/kornia on float (T, 3, H, W) tensors:

>>> import numpy as np, corruptions
>>> level = corruptions.FogSeverity(beta_per_m=0.06, airlight=(0.8, 0.9),
...     fallback_camera_height_m=1.65, fallback_max_distance_m=80.0)
>>> frames = np.full((2, 8, 8, 3), 40, np.uint8)
>>> out, record = corruptions.corrupt(frames, "fog", "strong", level, seed=0, sequence="08")
>>> out.shape, out.dtype.name, record.condition
((2, 8, 8, 3), 'uint8', 'fog-strong')
>>> bool((corruptions.apply(frames, corruptions.record_from_json(record.to_json())) == out).all())
True

This package imports neither ``reliocc`` nor ``pipeline``.
"""

from corruptions import preview
from corruptions.api import (
    apply,
    apply_torch,
    corrupt,
    record_from_json,
    records_document,
    records_from_document,
    sample,
)
from corruptions.base import CorruptionSpec, Record, Window
from corruptions.clean import CleanSeverity
from corruptions.errors import BadImage, BadParameter, BadRecord, BadSeverity, CorruptionError, UnknownCorruption
from corruptions.fog import FogSeverity
from corruptions.frame_drop import FrameDropSeverity
from corruptions.keys import Keys, rng_for, torch_generator_for
from corruptions.rain import RainSeverity
from corruptions.registry import (
    CLEAN,
    REGISTRY,
    condition_name,
    get,
    names,
    parse_condition,
    pick_severity,
    severity_from_mapping,
)
from corruptions.sunlight import SunlightSeverity

__all__ = [
    "CLEAN",
    "REGISTRY",
    "BadImage",
    "BadParameter",
    "BadRecord",
    "BadSeverity",
    "CleanSeverity",
    "CorruptionError",
    "CorruptionSpec",
    "FogSeverity",
    "FrameDropSeverity",
    "Keys",
    "RainSeverity",
    "Record",
    "SunlightSeverity",
    "UnknownCorruption",
    "Window",
    "apply",
    "apply_torch",
    "condition_name",
    "corrupt",
    "get",
    "names",
    "parse_condition",
    "pick_severity",
    "preview",
    "record_from_json",
    "records_document",
    "records_from_document",
    "rng_for",
    "sample",
    "severity_from_mapping",
    "torch_generator_for",
]
