"""Deterministic camera corruptions for frame sequences: frame drop, sunlight, fog, rain.

Sample every random parameter into a frozen, JSON-serialisable record keyed by (seed,
corruption, severity, sequence, camera, frame), then apply it with a pure function: the
OpenCV/numpy reference or the torch/kornia backend (``backend="kornia"``, any device), on uint8
(T, H, W, 3) frames; ``apply_torch`` works on float (T, 3, H, W) tensors. A stereo rig's cameras
share the draws of the scene (fog, sun, rain, a lost rig frame) and draw their own lens streaks
and sensor noise:

>>> import numpy as np, corruptions
>>> level = corruptions.FogSeverity(beta_per_m=0.06, airlight=(0.8, 0.9),
...     fallback_camera_height_m=1.65, fallback_max_distance_m=80.0)
>>> frames = np.full((2, 8, 8, 3), 40, np.uint8)
>>> out, record = corruptions.corrupt(frames, "fog", "strong", level, seed=0, sequence="08")
>>> out.shape, out.dtype.name, record.condition, record.camera
((2, 8, 8, 3), 'uint8', 'fog-strong', 'image_2')
>>> bool((corruptions.apply(frames, corruptions.record_from_json(record.to_json())) == out).all())
True
>>> rig = corruptions.sample_rig("fog", "strong", level, seed=0, sequence="08", frames=[0, 1])
>>> rig["image_2"].sequence_params == rig["image_3"].sequence_params  # one fog for the scene
True
>>> corruptions.check_rig_agreement(rig["image_2"], rig["image_3"])  # raises BadRecord if not
>>> kornia_out = corruptions.apply(frames, record, backend="kornia", device="cpu")
>>> int(np.abs(kornia_out.astype(int) - out).max()) <= 2
True

This package imports neither ``reliocc`` nor ``pipeline``.
"""

from corruptions import preview
from corruptions.api import (
    BACKENDS,
    STEREO_CAMERAS,
    apply,
    apply_torch,
    corrupt,
    record_from_json,
    records_document,
    records_from_document,
    rig_records_from_document,
    sample,
    sample_rig,
)
from corruptions.base import PER_CAMERA, SHARED, CorruptionSpec, Record, RigGroup, Window
from corruptions.clean import CleanSeverity
from corruptions.errors import BadImage, BadParameter, BadRecord, BadSeverity, CorruptionError, UnknownCorruption
from corruptions.fog import FogSeverity
from corruptions.frame_drop import FrameDropSeverity
from corruptions.keys import DEFAULT_CAMERA, Keys, rng_for, torch_generator_for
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
from corruptions.rig import check_rig, check_rig_agreement, rig_groups
from corruptions.sensor import estimate_sigma
from corruptions.sunlight import SunlightSeverity

__all__ = [
    "BACKENDS",
    "CLEAN",
    "DEFAULT_CAMERA",
    "PER_CAMERA",
    "REGISTRY",
    "SHARED",
    "STEREO_CAMERAS",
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
    "RigGroup",
    "SunlightSeverity",
    "UnknownCorruption",
    "Window",
    "apply",
    "apply_torch",
    "check_rig",
    "check_rig_agreement",
    "condition_name",
    "corrupt",
    "estimate_sigma",
    "get",
    "names",
    "parse_condition",
    "pick_severity",
    "preview",
    "record_from_json",
    "records_document",
    "records_from_document",
    "rig_groups",
    "rig_records_from_document",
    "rng_for",
    "sample",
    "sample_rig",
    "severity_from_mapping",
    "torch_generator_for",
]
