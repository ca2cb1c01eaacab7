"""``calibrate`` section: how the offline calibrators are fitted (library ``FitSettings``) and run; and the
``models`` section with its ``offline`` part validated (``ModelsParams``), which only calibration reads."""

from __future__ import annotations

from pydantic import Field

from pipeline.params.base import StrictModel
from pipeline.params.models import NetworkParams
from reliocc.calibration.config import FitSettings, OfflineConfigs


class ModelsParams(NetworkParams):
    offline: OfflineConfigs  # type: ignore[assignment]  # one section per offline method family


class CalibrateParams(StrictModel):
    fit: FitSettings
    scans_per_batch: int = Field(ge=1)  # scans per forward of the frozen network over the calib split
    workers: int = Field(ge=0)          # DataLoader workers of that pass (results do not depend on it)
    threads: int = Field(ge=1)          # torch threads of that pass
    fit_threads: int = Field(ge=1)      # torch threads while fitting
    resamples: int = Field(ge=0)        # bootstrap resamples of the calib streets each calibrator is also fitted on (0: none)
    resample_street_frames: int = Field(ge=0)  # 0: a sequence is one street; > 0: blocks of this many frames are
