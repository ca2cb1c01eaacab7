"""``reliocc evaluate``: metrics for predictions made elsewhere, or for one of our models."""

from __future__ import annotations

import typer

app = typer.Typer(help="Evaluate predictions or models (IoU, mIoU, PRR, ECE).", no_args_is_help=True)


@app.callback()
def _group() -> None:
    """Evaluate predictions or models (IoU, mIoU, PRR, ECE)."""


# Commands are added by their own modules (one concept per module).
from pipeline import evaluate_calibrated, evaluate_model, evaluate_predictions  # noqa: E402

evaluate_predictions.register(app)
evaluate_model.register(app)
evaluate_calibrated.register(app)
