"""Shared inputs of the corruption tests: the levels of configs/tiny.yaml and small street frames.

The levels are read through the library alone (``corruptions.severity_from_mapping``), so these
tests do not depend on how the pipeline's params module is organised.
"""

from __future__ import annotations

import dataclasses
from pathlib import Path
from typing import Any

import numpy as np
import pytest
import yaml

import corruptions
from tests.corruptions.scene import stereo_street, street_sequence, synthetic_frames

ROOT = Path(__file__).resolve().parents[2]


class Levels:
    """The ``corruptions`` section of a params file as the library's severity tables.

    Attributes:
        seed: the corruptions seed.
        tables: ``{corruption: {severity name: table}}`` in file order.
    """

    def __init__(self, section: dict[str, Any]) -> None:
        self.seed = int(section["seed"])
        self.tables = {
            name: {sev: corruptions.severity_from_mapping(name, values) for sev, values in section[name].items()}
            for name in corruptions.names()
        }

    def __getattr__(self, name: str) -> dict[str, Any]:  # PARAMS.fog["strong"]
        tables = self.__dict__.get("tables", {})
        if name in tables:
            return tables[name]
        raise AttributeError(name)

    def levels(self, corruption: str) -> dict[str, Any]:
        return {} if corruption == corruptions.CLEAN else dict(self.tables[corruption])

    def conditions(self) -> list[str]:
        return ["clean", *(f"{c}-{s}" for c, levels in self.tables.items() for s in levels)]

    def severity(self, corruption: str, severity: str) -> Any:
        return corruptions.pick_severity(corruption, severity, self.levels(corruption))


def corruption_levels(path: Path = ROOT / "configs" / "tiny.yaml") -> Levels:
    """The ``corruptions`` section of a params file (configs/tiny.yaml by default)."""
    return Levels(yaml.safe_load(path.read_text())["corruptions"])


PARAMS = corruption_levels()
CONDITIONS = PARAMS.conditions()
CORRUPTED = [c for c in CONDITIONS if c != "clean"]
OPTICAL = [c for c in CORRUPTED if not c.startswith("frame_drop")]


def level(condition: str) -> tuple[str, str, Any]:
    """(corruption, severity name, library table) of a condition."""
    name, severity = corruptions.parse_condition(condition)
    return name, severity, PARAMS.severity(name, severity)


def quiet(condition: str) -> tuple[str, str, Any]:
    """:func:`level` with the sensor noise switched off (the deterministic optics alone)."""
    name, severity, table = level(condition)
    if hasattr(table, "sensor_noise"):
        table = dataclasses.replace(table, sensor_noise=False)
    return name, severity, table


def corrupt(condition: str, frames: np.ndarray, *, frame_indices=None, sequence: str = "08", seed: int = 0, **kw):
    name, severity, table = level(condition)
    return corruptions.corrupt(frames, name, severity, table, seed=seed, sequence=sequence, frame_indices=frame_indices, **kw)


@pytest.fixture(scope="session")
def street() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Six 96 x 320 street frames, their depth (metres, inf sky) and intrinsics."""
    return street_sequence(6, 96, 320)


@pytest.fixture(scope="session")
def stereo() -> dict[str, tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Four 96 x 320 frames of a rectified pair, ``{camera: (frames, depth, K)}`` (right camera 0.532 m along x)."""
    return stereo_street(4, 96, 320)


@pytest.fixture(scope="session")
def rendered_frames() -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Eight 185 x 610 frames of the dataset generator, with their depth and intrinsics."""
    return synthetic_frames()
