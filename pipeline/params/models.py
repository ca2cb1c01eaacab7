"""``models`` section: the architecture, the online models (name -> method) and the offline calibrators'
settings, as the library's own dataclasses (``reliocc.models.config``, ``reliocc.methods``,
``reliocc.calibration.config``).

Training and evaluation validate the section without its ``offline`` part (``NetworkParams``), so that
no calibrator's settings code is a dependency of a training stage; calibration validates all of it
(``pipeline.params.calibration.ModelsParams``).
"""

from __future__ import annotations

from typing import Any

from pipeline.params.base import StrictModel
from pipeline.params.loading import ParamsError
from reliocc.methods.base import Method
from reliocc.methods.references import REFERENCES, is_reference, reference_method
from reliocc.methods.registry import OnlineMethod
from reliocc.models.config import Architecture


class NetworkParams(StrictModel):
    architecture: Architecture
    online: dict[str, OnlineMethod]  # model name -> its method and settings
    offline: dict[str, Any]          # validated by ModelsParams (the calibrators), not here

    def method(self, name: str) -> Method:
        """The method of model ``name``: its ``models.online`` entry, or a reference predictor's."""
        if is_reference(name):
            return reference_method(name)
        if name not in self.online:
            raise ParamsError(f"models.online: no model {name!r} (known: {', '.join([*self.online, *REFERENCES])})")
        return self.online[name]
