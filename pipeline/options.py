"""What every command shares: ``--params``/``--set`` options, device choice, error reporting, timings.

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

from pipeline.params import ParamsError, load_params
from reliocc.errors import ReliOccError

F = TypeVar("F", bound=Callable[..., Any])

ParamsPath = Annotated[
    Path, typer.Option("--params", help="Params file (a full params.yaml).", show_default=True)
]
SetOverrides = Annotated[
    list[str] | None,
    typer.Option("--set", help="Override one value, e.g. --set train.epochs=2 (repeatable)."),
]
DataDir = Annotated[Path, typer.Option("--data", help="Dataset folder (holds manifest.json).")]
Force = Annotated[bool, typer.Option("--force", help="Replace the output folder even if reliocc did not write it "
                                     "(it has no .reliocc-output marker); it is still never an input or inside one.")]
StereoDir = Annotated[
    Path | None,
    typer.Option("--stereo", help="Stereo depth tree (sequences/SS/stereo_2/) of the frames read: `reliocc stereo dataset` "
                 "writes the clean one, `reliocc corrupt dataset` each condition's; needed by geometry models."),
]

EXPECTED_ERRORS = (ReliOccError, ParamsError)
"""Errors a command turns into one line; plus ``corruptions.errors.CorruptionError`` once a command has
imported the corruptions package (only then can it be raised: importing it here for the ``except``
would make every stage depend on the corruptions code)."""
TIMINGS_DIR = Path("logs/timings")
"""Where stages record how long they took, relative to the DVC project (``$DVC_ROOT``): untracked
(git-ignored, no DVC output), so that the versioned results of an identical run are byte-identical;
the report shows them when present. Written only inside ``dvc repro`` (``$DVC_STAGE`` set), never
into the folder a user runs a command from."""


def fail(message: str) -> typer.Exit:
    """Print ``error: message`` on stderr and return the Exit(1) to raise."""
    typer.echo(f"error: {message}", err=True)
    return typer.Exit(code=1)


def expected_errors() -> tuple[type[Exception], ...]:
    """``EXPECTED_ERRORS`` and, when the corruptions package is loaded, its error base class."""
    module = sys.modules.get("corruptions.errors")
    return EXPECTED_ERRORS + ((module.CorruptionError,) if module is not None else ())


def reports_errors(func: F) -> F:
    """Decorate a command so that expected errors end it with one line and exit code 1."""

    @functools.wraps(func)
    def wrapper(*args: Any, **kwargs: Any) -> Any:
        try:
            return func(*args, **kwargs)
        except Exception as exc:
            if isinstance(exc, expected_errors()):
                raise fail(str(exc)) from None
            raise

    return wrapper  # type: ignore[return-value]


def load(params: Path, sets: list[str] | None, **sections: Any) -> Any:
    """Load ``params`` with the ``--set`` overrides applied, validating ``sections`` (raises ParamsError)."""
    return load_params(params, sets or [], **sections)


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


def record_timing(kind: str, name: str, seconds: float, **info: Any) -> None:
    """Under ``dvc repro``, write ``$DVC_ROOT/logs/timings/<kind>/<name>.json`` (seconds and what was timed);
    outside it nothing. Never fails a stage."""
    import os

    from reliocc.atomic import write_json

    if not os.environ.get("DVC_STAGE") or not os.environ.get("DVC_ROOT"):
        return
    try:
        write_json(Path(os.environ["DVC_ROOT"]) / TIMINGS_DIR / kind / f"{name}.json",
                   {"kind": kind, "name": name, "wall_time_s": round(seconds, 3), **info})
    except OSError:
        pass
