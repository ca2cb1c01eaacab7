"""The root ``reliocc`` command line; ``python -m pipeline`` reaches the same app."""

from __future__ import annotations

import typer

from pipeline import calibrate, corrupt, data, evaluate, report, run, train

app = typer.Typer(
    name="reliocc",
    help="Accuracy and reliability benchmark for camera-based 3D semantic occupancy.",
    no_args_is_help=True,
    add_completion=False,
    pretty_exceptions_enable=False,
)
app.add_typer(data.app, name="data")
app.add_typer(corrupt.app, name="corrupt")
app.add_typer(evaluate.app, name="evaluate")
train.register(app)
calibrate.register(app)
run.register(app)
report.register(app)


def main() -> None:
    """Console-script entry point."""
    app()
