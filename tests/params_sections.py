"""Every section of a params file, as the commands validate them (for tests that read a whole file)."""

from __future__ import annotations

from pathlib import Path
from typing import Any

from pipeline.params import load_params
from pipeline.params.corruptions import CorruptionsParams
from pipeline.params.data import DataParams
from pipeline.params.evaluation import EvaluateParams, ReportParams
from pipeline.params.calibration import CalibrateParams, ModelsParams
from reliocc.engine.settings import TrainSettings
from reliocc.stereo.settings import StereoSettings

ALL_SECTIONS: dict[str, Any] = {
    "device": str, "data": DataParams, "corruptions": CorruptionsParams, "models": ModelsParams,
    "train": TrainSettings, "calibrate": CalibrateParams, "evaluate": EvaluateParams, "report": ReportParams,
    "stereo": StereoSettings,
}


def load_all(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> Any:
    """``load_params`` with every section validated."""
    return load_params(path, overrides, **ALL_SECTIONS)
