"""Every bad input gives the package's own error with a one-line message naming what was wrong."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
import torch

import corruptions
from corruptions.errors import BadImage, BadParameter, BadRecord, BadSeverity, CorruptionError, UnknownCorruption
from tests.corruptions.conftest import PARAMS, corrupt, level


def one_line(exc: pytest.ExceptionInfo) -> str:
    text = str(exc.value)
    assert text and "\n" not in text
    return text


def test_error_tree() -> None:
    assert issubclass(UnknownCorruption, KeyError) and issubclass(BadSeverity, ValueError)
    for cls in (UnknownCorruption, BadSeverity, BadParameter, BadImage, BadRecord):
        assert issubclass(cls, CorruptionError)


def test_unknown_corruption_and_condition() -> None:
    with pytest.raises(UnknownCorruption) as exc:
        corruptions.get("hail")
    assert "hail" in one_line(exc) and "fog" in str(exc.value)
    with pytest.raises(UnknownCorruption):
        corruptions.parse_condition("hail-weak")
    with pytest.raises(UnknownCorruption, match="fog-strong"):
        corruptions.parse_condition("fogstrong")


def test_unknown_severity() -> None:
    with pytest.raises(BadSeverity) as exc:
        PARAMS.severity("fog", "stong")
    assert "stong" in one_line(exc) and "weak" in str(exc.value) and "strong" in str(exc.value)


@pytest.mark.parametrize(
    "frames, match",
    [
        (np.zeros((2, 8, 8, 3), np.float32), "uint8"),
        (np.zeros((8, 8, 3), np.uint8), "shape"),
        (np.zeros((2, 8, 8, 4), np.uint8), "shape"),
        (np.zeros((2, 3, 8, 3), np.uint8), "at least|H, W"),
        (np.zeros((0, 8, 8, 3), np.uint8), "T >= 1"),
        ([[1, 2, 3]], "numpy array"),
    ],
)
@pytest.mark.parametrize("condition", ["clean", "fog-weak", "rain-strong"])
def test_bad_frames(frames, match, condition) -> None:
    with pytest.raises(BadImage, match=match) as exc:
        corrupt(condition, frames)
    one_line(exc)


@pytest.mark.parametrize(
    "depth, match",
    [
        (np.ones((2, 8, 9), np.float32), "shape"),
        (np.ones((2, 8, 8), np.uint16), "floating"),
        (-np.ones((2, 8, 8), np.float32), "NaN or negative"),
        (np.full((2, 8, 8), np.nan, np.float32), "NaN or negative"),
    ],
)
def test_bad_depth(depth, match) -> None:
    with pytest.raises(BadImage, match=match) as exc:
        corrupt("fog-strong", np.zeros((2, 8, 8, 3), np.uint8), depth=depth)
    one_line(exc)


def test_bad_intrinsics() -> None:
    with pytest.raises(BadImage, match="intrinsics"):
        corrupt("fog-strong", np.zeros((1, 8, 8, 3), np.uint8), intrinsics=np.eye(2))


def test_bad_torch_inputs() -> None:
    _, record = corrupt("fog-strong", np.zeros((1, 8, 8, 3), np.uint8))
    with pytest.raises(BadImage, match="floating"):
        corruptions.apply_torch(torch.zeros(1, 3, 8, 8, dtype=torch.uint8), record)
    with pytest.raises(BadImage, match="shape"):
        corruptions.apply_torch(torch.zeros(1, 8, 8, 3), record)
    with pytest.raises(BadImage, match="depth"):
        corruptions.apply_torch(torch.zeros(1, 3, 8, 8), record, depth=torch.zeros(1, 8, 9))


def test_record_must_fit_the_frames() -> None:
    _, record = corrupt("rain-weak", np.zeros((3, 8, 8, 3), np.uint8))
    with pytest.raises(BadRecord, match="covers 3 frames"):
        corruptions.apply(np.zeros((2, 8, 8, 3), np.uint8), record)
    with pytest.raises(BadRecord, match="no parameters for frames"):
        record.subset([5])


@pytest.mark.parametrize(
    "mutate, match",
    [
        (lambda d: d.pop("seed"), "lacks"),
        (lambda d: d.update(format=99), "format"),
        (lambda d: d.update(corruption="hail"), "hail"),
        (lambda d: d["sequence_params"].update(typo=1), "unknown keys"),
        (lambda d: d["frame_params"].pop(), "frame_params"),
        (lambda d: d.update(frames=[0, 0, 1]), "repeat"),
        (lambda d: d.update(camera=""), "camera id"),
        (lambda d: d.pop("camera"), "lacks keys \\['camera'\\]"),
        (lambda d: d.update(format=1), "format 1 predates cameras"),
        (lambda d: d.update(format=2), "format 2 was written with the previous sensor-noise model"),
        (lambda d: d["frame_params"][0].pop("sensor_seed"), "missing keys \\['sensor_seed'\\]"),
    ],
)
def test_bad_records(mutate, match) -> None:
    _, record = corrupt("rain-weak", np.zeros((3, 8, 8, 3), np.uint8))
    doc = record.to_json()
    mutate(doc)
    with pytest.raises(BadRecord, match=match) as exc:
        corruptions.record_from_json(doc)
    one_line(exc)


@pytest.mark.parametrize(
    "condition, change, match",
    [
        ("fog-weak", {"beta_per_m": -0.1}, "beta_per_m"),
        ("fog-weak", {"airlight": (0.9, 0.1)}, "low <= high"),
        ("frame_drop-weak", {"probability": 1.5}, "probability"),
        ("frame_drop-weak", {"mode": "grey"}, "black, stale"),
        ("sunlight-weak", {"colour": (1.0, 1.0)}, "colour"),
        ("sunlight-weak", {"ghosts": (1.5, 2)}, "ghosts"),
        ("rain-weak", {"layer_distances_m": (4.0, 1.0)}, "nearest first"),
        ("rain-weak", {"angle_deg": 90.0}, "angle_deg"),
        ("fog-weak", {"sensor_noise": 1}, "fog.sensor_noise must be true or false"),
        ("rain-weak", {"sensor_noise": "yes"}, "rain.sensor_noise"),
        ("sunlight-weak", {"sensor_noise": None}, "sunlight.sensor_noise"),
        ("frame_drop-weak", {"per_camera": "no"}, "frame_drop.per_camera"),
    ],
)
def test_bad_severity_values(condition, change, match) -> None:
    with pytest.raises(BadParameter, match=match) as exc:
        dataclasses.replace(level(condition)[2], **change)
    one_line(exc)


def test_bad_severity_table_type_and_name() -> None:
    with pytest.raises(BadParameter, match="FogSeverity"):
        corruptions.sample("fog", "weak", level("rain-weak")[2], seed=0, sequence="08", frames=[0])
    with pytest.raises(BadParameter, match="no '-'"):
        corruptions.sample("fog", "very-strong", level("fog-weak")[2], seed=0, sequence="08", frames=[0])
    with pytest.raises(BadParameter, match="unknown keys"):
        corruptions.severity_from_mapping("fog", {"beta": 0.1})
    with pytest.raises(BadParameter, match=r"missing keys \['airlight'"):
        corruptions.severity_from_mapping("fog", {"beta_per_m": 0.1})
    defaults = corruptions.severity_from_mapping("frame_drop", {"probability": 0.5, "mode": "black"})  # new keys may be left out
    assert defaults.per_camera is False
    assert corruptions.severity_from_mapping(
        "fog", {"beta_per_m": 0.1, "airlight": [0.8, 0.9], "fallback_camera_height_m": 1.65, "fallback_max_distance_m": 80.0}
    ).sensor_noise is True
