"""Every section of a params file, as the commands validate them (for tests that read a whole file)."""

from __future__ import annotations

import subprocess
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


REPO = Path(__file__).resolve().parents[1]


def committed_text(path: str) -> str:
    """The file ``path`` of the repository as committed (``git show HEAD:path``): after the README's
    ``make repro PARAMS=configs/tiny.yaml`` the working ``params.yaml`` and ``reports/`` are the tiny run's;
    outside a git checkout, the working file."""
    try:
        return subprocess.run(["git", "-C", str(REPO), "show", f"HEAD:{path}"], capture_output=True, text=True,
                              check=True).stdout
    except (OSError, subprocess.CalledProcessError):
        return (REPO / path).read_text()


def default_profile_text() -> str:
    """The committed default profile (see :func:`committed_text`)."""
    return committed_text("params.yaml")
