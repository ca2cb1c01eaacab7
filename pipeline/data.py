"""``reliocc data``: placeholder until its issue lands."""

from __future__ import annotations

import typer

app = typer.Typer(help="data commands.", no_args_is_help=True)


@app.callback()
def _group() -> None:
    """data commands."""
