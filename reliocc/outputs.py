"""Where an output may be written: never over an input, never over a folder reliocc did not write.

Every command checks its output before any work (:func:`check_output`), so a refusal costs nothing
and changes nothing:

- the output must not be an input, lie inside one or contain one (``reliocc corrupt dataset --out
  world`` would otherwise replace the tree it reads);
- a folder output replaces the whole folder (``reliocc.atomic.atomic_dir``), so an existing folder
  may be replaced only when it is empty or reliocc wrote it: every folder ``atomic_dir`` writes
  holds the marker file :data:`OWNER_MARKER`; ``force`` overrides the rule;
- the output's folder must be writable (checked by creating and removing a probe file there).

Paths are compared after resolving symlinks, so a link to an input counts as that input.
"""

from __future__ import annotations

import os
import tempfile
from collections.abc import Iterable
from pathlib import Path

from reliocc.errors import OutputError

__all__ = ["OWNER_MARKER", "MARKER_TEXT", "check_output", "check_separate", "check_replaceable", "check_writable",
           "mark_owned"]

OWNER_MARKER = ".reliocc-output"
"""File in every folder reliocc writes as a whole: it may replace such a folder on the next write."""
MARKER_TEXT = "Written by reliocc. Writing this output again replaces the whole folder.\n"

PathLike = str | os.PathLike[str]


def _resolved(path: PathLike) -> Path:
    return Path(os.path.realpath(os.path.abspath(path)))


def check_separate(output: PathLike, inputs: Iterable[PathLike | None]) -> None:
    """Refuse an ``output`` that is one of ``inputs``, lies inside one, or contains one.

    Raises:
        OutputError: one line naming both paths.
    """
    out = _resolved(output)
    for given in inputs:
        if given is None:
            continue
        inp = _resolved(given)
        if out == inp:
            raise OutputError(f"{output}: is the input {given}; write the output somewhere else")
        if inp in out.parents:
            raise OutputError(f"{output}: lies inside the input {given}; write the output outside it")
        if out in inp.parents:
            raise OutputError(f"{output}: contains the input {given}; replacing it would delete the input")


def check_replaceable(folder: PathLike, *, force: bool = False) -> None:
    """A folder output may replace ``folder`` only when it is absent, empty, or written by reliocc.

    Raises:
        OutputError: ``folder`` is a file, or a non-empty folder without :data:`OWNER_MARKER` (and not ``force``).
    """
    path = Path(folder)
    if not os.path.lexists(path):
        return
    if not path.is_dir():
        raise OutputError(f"{folder}: exists and is not a folder; a folder output would replace it")
    if force or (path / OWNER_MARKER).is_file() or not any(path.iterdir()):
        return
    raise OutputError(f"{folder}: is a non-empty folder that reliocc did not write (no {OWNER_MARKER} in it); "
                      "writing there would replace all of it: choose another output or pass --force")


def check_writable(path: PathLike) -> None:
    """The folder that will hold ``path`` can be created and written (probed with a temporary file).

    Raises:
        OutputError: an existing parent is a file, or the nearest existing folder refuses a new file.
    """
    target = Path(os.path.abspath(path))
    ancestor = target.parent
    while not os.path.lexists(ancestor):
        ancestor = ancestor.parent
    if not ancestor.is_dir():
        raise OutputError(f"{path}: cannot be written: {ancestor} is a file, not a folder")
    try:
        fd, probe = tempfile.mkstemp(prefix=".reliocc-probe.", dir=ancestor)
    except OSError as exc:
        raise OutputError(f"{path}: cannot be written: {ancestor} refuses new files ({exc.strerror or exc})") from None
    os.close(fd)
    os.unlink(probe)


def check_output(output: PathLike, *, inputs: Iterable[PathLike | None] = (), folder: bool, force: bool = False) -> None:
    """Every check for one output, before any work: :func:`check_separate`, :func:`check_replaceable`
    (``folder`` outputs) or "not a folder" (file outputs), then :func:`check_writable`.

    Raises:
        OutputError: one line naming the output and what is wrong.
    """
    check_separate(output, inputs)
    if folder:
        check_replaceable(output, force=force)
    elif Path(output).is_dir():
        raise OutputError(f"{output}: is a folder; this output is a file")
    check_writable(output)


def mark_owned(folder: PathLike) -> None:
    """Write :data:`OWNER_MARKER` into ``folder`` (done by ``atomic_dir`` before it renames a folder in)."""
    (Path(folder) / OWNER_MARKER).write_text(MARKER_TEXT)
