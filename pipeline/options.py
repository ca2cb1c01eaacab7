"""What every command shares: ``--params``/``--set`` options, device choice, error reporting.

Library errors (``ReliOccError``, ``CorruptionError``) and ``ParamsError`` become one line on
stderr and exit code 1 at the command-line edge; nothing else prints a traceback on purpose.
"""

from __future__ import annotations

import functools
import sys
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, TypeVar

import typer

from corruptions.errors import CorruptionError
from pipeline.params import Params, ParamsError, load_params
from reliocc.errors import ReliOccError

F = TypeVar("F", bound=Callable[..., Any])

ParamsPath = Annotated[
    Path, typer.Option("--params", help="Params file (a full params.yaml).", show_default=True)
]
SetOverrides = Annotated[
    list[str] | None,
    typer.Option("--set", help="Override one value, e.g. --set train.epochs=2 (repeatable)."),
]

EXPECTED_ERRORS = (ReliOccError, CorruptionError, ParamsError)


def fail(message: str) -> typer.Exit:
    """Print ``error: message`` on stderr and return the Exit(1) to raise."""
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(code=1)


def reports_errors(func: F) -> F:
    """Decorate a command so that expected errors end it with one line and exit code 1."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except EXPECTED_ERRORS as exc:
            raise fail(str(exc)) from None

    return wrapper  # type: ignore[return-value]


def load(params: Path, sets: list[str] | None) -> Params:
    """Load ``params`` with the ``--set`` overrides applied (raises ParamsError)."""
    return load_params(params, sets or [])


def resolve_device(name: str) -> str:
    """``auto`` -> ``cuda`` when torch sees a GPU, else ``cpu``; other names pass through."""
    import torch

    if name == "auto":
        return "cuda" if torch.cuda.is_available() else "cpu"
    if name.startswith("cuda") and not torch.cuda.is_available():
        raise ParamsError(f"device: {name!r} asked for but torch sees no CUDA device")
    return name


def progress_enabled() -> bool:
    """Progress bars only on an interactive terminal (CI logs stay readable)."""
    return sys.stderr.isatty()
