"""The root ``reliocc`` command line; ``python -m pipeline`` reaches the same app.

Command modules are imported only when their command runs (``LazyCommands``), so a stage's
``reliocc train`` imports the train command and what it needs, nothing else: the DVC stages' deps
(checked by ``tests/test_dvc_deps.py``) can then be exactly the files a command reaches.
"""

from __future__ import annotations

import os
import sys
from typing import Any

import typer

from pipeline.groups import LazyCommands

COMMANDS: dict[str, str] = {
    "data": "pipeline.data",
    "corrupt": "pipeline.corrupt",
    "stereo": "pipeline.stereo",
    "train": "pipeline.train",
    "calibrate": "pipeline.calibrate",
    "evaluate": "pipeline.evaluate",
    "run": "pipeline.evaluate_model",  # an alias of `reliocc evaluate model`
    "report": "pipeline.report",
}
"""Command name -> the module whose ``app`` (a typer app) implements it."""


class RootCommands(LazyCommands):
    modules = COMMANDS


app = typer.Typer(
    cls=RootCommands,
    name="reliocc",
    help="Accuracy and reliability benchmark for camera-based 3D semantic occupancy.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)


@app.callback()
def _root() -> None:
    """Accuracy and reliability benchmark for camera-based 3D semantic occupancy."""
    quiet_opencv()


def quiet_opencv() -> None:
    """Silence OpenCV's own log lines (``[ WARN:0@...] imread_(...)``, PNG decoder errors): a bad file is
    reported once, by our one-line error. ``OPENCV_LOG_LEVEL`` set by the user is kept."""
    os.environ.setdefault("OPENCV_LOG_LEVEL", "SILENT")
    cv2 = sys.modules.get("cv2")  # already imported (in-process callers): set the level directly
    if cv2 is not None and os.environ["OPENCV_LOG_LEVEL"] == "SILENT":
        cv2.utils.logging.setLogLevel(cv2.utils.logging.LOG_LEVEL_SILENT)


def main() -> None:
    """Console-script entry point."""
    app()
