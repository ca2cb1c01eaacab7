"""Shared inputs of the corruption tests: the levels of configs/tiny.yaml and small street frames."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

import corruptions
from pipeline.params.corruptions import CorruptionsParams
from tests.corruptions.scene import street_sequence, synthetic_frames

ROOT = Path(__file__).resolve().parents[2]


def corruption_params() -> CorruptionsParams:
    """The ``corruptions`` section of configs/tiny.yaml, validated alone (other sections may change)."""
    section = yaml.safe_load((ROOT / "configs" / "tiny.yaml").read_text())["corruptions"]
    return CorruptionsParams.model_validate(section)


PARAMS = corruption_params()
CONDITIONS = PARAMS.conditions()
CORRUPTED = [c for c in CONDITIONS if c != "clean"]


def level(condition: str) -> tuple[str, str, Any]:
    """(corruption, severity name, library table) of a condition."""
    name, severity = corruptions.parse_condition(condition)
    return name, severity, PARAMS.severity(name, severity)


def corrupt(condition: str, frames: np.ndarray, *, frame_indices=None, sequence: str = "08", seed: int = 0, **kw):
    name, severity, table = level(condition)
    return corruptions.corrupt(frames, name, severity, table, seed=seed, sequence=sequence, frame_indices=frame_indices, **kw)


@pytest.fixture(scope="session")
def street() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Six 96 x 320 street frames, their depth (metres, inf sky) and intrinsics."""
    return street_sequence(6, 96, 320)


@pytest.fixture(scope="session")
def rendered_frames() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eight 185 x 610 frames of the dataset generator, with their depth and intrinsics."""
    return synthetic_frames()
