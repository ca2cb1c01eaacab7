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

This package imports neither ``reliocc`` nor ``pipeline``. Importing it loads only the names
grammar (:mod:`corruptions.naming`) and the errors; everything else (numpy, OpenCV, the corruption
modules) is imported on first use of a name, so ``corruptions.parse_condition`` costs nothing.
A corruption's severity dataclass is found by its class name (``corruptions.SnowSeverity``)
without an entry here.
"""

from __future__ import annotations

import importlib
import importlib.util
from typing import Any

from corruptions.errors import BadImage, BadParameter, BadRecord, BadSeverity, CorruptionError, UnknownCorruption
from corruptions.naming import CLEAN, condition_name, names, parse_condition

_LAZY: dict[str, str] = {
    **dict.fromkeys(
        ("BACKENDS", "STEREO_CAMERAS", "apply", "apply_torch", "corrupt", "record_from_json", "records_document",
         "records_from_document", "rig_records_from_document", "sample", "sample_rig"),
        "corruptions.api",
    ),
    **dict.fromkeys(("PER_CAMERA", "SHARED", "CorruptionSpec", "Record", "RigGroup", "Window"), "corruptions.base"),
    **dict.fromkeys(("DEFAULT_CAMERA", "Keys", "rng_for", "torch_generator_for"), "corruptions.keys"),
    **dict.fromkeys(("get", "pick_severity", "severity_from_mapping", "specs"), "corruptions.registry"),
    **dict.fromkeys(("check_rig", "check_rig_agreement", "rig_groups"), "corruptions.rig"),
    "estimate_sigma": "corruptions.sensor",
}
"""Public name -> the module that defines it, imported on first use."""
_SUBMODULES = ("preview",)  # listed in __all__; any other module of the package is imported on first use too


def _severity_type(name: str) -> type | None:
    """The severity dataclass of a registered corruption whose class is called ``name``, if any."""
    if not name.endswith("Severity"):
        return None
    from corruptions.registry import get, specs

    for spec in (get(CLEAN), *specs().values()):
        if spec.severity_type.__name__ == name:
            return spec.severity_type
    return None


def __getattr__(name: str) -> Any:
    if name in _LAZY:
        value = getattr(importlib.import_module(_LAZY[name]), name)
    elif name in _SUBMODULES or (not name.startswith("_") and importlib.util.find_spec(f"corruptions.{name}") is not None):
        value = importlib.import_module(f"corruptions.{name}")
    else:
        value = _severity_type(name)
        if value is None:
            raise AttributeError(f"module 'corruptions' has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__() -> list[str]:
    from corruptions.registry import specs

    severities = [spec.severity_type.__name__ for spec in specs().values()]
    return sorted({*globals(), *_LAZY, *_SUBMODULES, "CleanSeverity", *severities})


__all__ = [
    "CLEAN", "BadImage", "BadParameter", "BadRecord", "BadSeverity", "CorruptionError", "UnknownCorruption",
    "condition_name", "names", "parse_condition", *_LAZY, *_SUBMODULES, "CleanSeverity",
]  # and each corruption's severity dataclass by attribute (``corruptions.FogSeverity``), see __getattr__
