"""``reliocc corrupt``: placeholder until its issue lands."""

from __future__ import annotations

import typer

app = typer.Typer(help="corrupt commands.", no_args_is_help=True)


@app.callback()
def _group() -> None:
    """corrupt commands."""
