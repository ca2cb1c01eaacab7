"""``reliocc evaluate``: metrics for predictions made elsewhere, or for one of our models (and calibrators)."""

from __future__ import annotations

import typer

from pipeline.groups import LazyCommands


class EvaluateCommands(LazyCommands):
    modules = {
        "predictions": "pipeline.evaluate_predictions",
        "model": "pipeline.evaluate_model",
        "condition": "pipeline.evaluate_condition",
        "external": "pipeline.evaluate_external",
    }


app = typer.Typer(cls=EvaluateCommands, help="Evaluate predictions or models (IoU, mIoU, PRR, ECE).", no_args_is_help=True)


@app.callback()
def _group() -> None:
    """Evaluate predictions or models (IoU, mIoU, PRR, ECE)."""
