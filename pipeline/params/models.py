"""``models`` section: the architecture, the online models (name -> method) and the offline calibrators'
settings, as the library's own dataclasses (``reliocc.models.config``, ``reliocc.calibration.config``)."""

from __future__ import annotations

from pipeline.params.base import StrictModel
from reliocc.calibration.config import OfflineConfigs
from reliocc.models.config import Architecture, OnlineMethod


class ModelsParams(StrictModel):
    architecture: Architecture
    online: dict[str, OnlineMethod]  # model name -> its method and settings
    offline: OfflineConfigs          # one section per offline method family
