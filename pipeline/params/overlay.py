"""Apply a profile overlay (a YAML file holding only the keys it changes) to a params file, keeping
the target's comments and order: ``python -m pipeline.params.overlay configs/seeds.yaml params.yaml``
(what ``make repro PROFILE=configs/seeds.yaml`` runs). Every key of the overlay must exist in the
target (a typo is one line naming it, and the target is left as it was); mappings merge key by key,
any other value (list, scalar) replaces the target's.
"""

from __future__ import annotations

import io
import sys
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import yaml
from ruamel.yaml import YAML
from ruamel.yaml.comments import CommentedSeq

from pipeline.params import ParamsError
from reliocc.atomic import atomic_file


def _merge(target: Any, overlay: Mapping[str, Any], where: str) -> None:
    for key, value in overlay.items():
        path = f"{where}.{key}" if where else str(key)
        if not isinstance(target, Mapping) or key not in target:
            raise ParamsError(f"{path}: not a key of the params file (an overlay only changes existing keys)")
        if isinstance(value, Mapping) and isinstance(target[key], Mapping):
            _merge(target[key], value, path)
        elif isinstance(value, list):  # written [a, b] on the key's line, as params.yaml writes lists
            flow = CommentedSeq(value)
            flow.fa.set_flow_style()
            target[key] = flow
        else:
            target[key] = value


def apply_overlay(overlay: Path, target: Path) -> None:
    """Rewrite ``target`` with the values of ``overlay`` (atomically; nothing is written on error)."""
    changes = yaml.safe_load(overlay.read_text()) or {}
    if not isinstance(changes, Mapping):
        raise ParamsError(f"{overlay}: expected a mapping of params keys")
    editor = YAML()  # round trip: comments, key order and quotes survive
    editor.width = 4096
    editor.indent(mapping=2, sequence=4, offset=2)  # a list of mappings as the profiles write it: "    - name: ..."
    editor.preserve_quotes = True
    editor.representer.add_representer(type(None), lambda r, _: r.represent_scalar("tag:yaml.org,2002:null", "null"))
    tree = editor.load(target.read_text())
    try:
        _merge(tree, changes, "")
    except ParamsError as error:
        raise ParamsError(f"{overlay}: {error}") from None
    text = io.StringIO()
    editor.dump(tree, text)
    with atomic_file(target) as tmp:
        Path(tmp).write_text(text.getvalue())


def main(argv: list[str]) -> int:
    if len(argv) != 2:
        print("usage: python -m pipeline.params.overlay PROFILE.yaml PARAMS.yaml", file=sys.stderr)
        return 2
    try:
        apply_overlay(Path(argv[0]), Path(argv[1]))
    except (ParamsError, OSError, yaml.YAMLError) as error:
        print(f"Error: {error}", file=sys.stderr)
        return 1
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
