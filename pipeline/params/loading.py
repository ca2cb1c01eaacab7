"""Read, override and validate a params file (see the package docstring)."""

from __future__ import annotations

import difflib
import functools
import hashlib
import json
import re
from pathlib import Path
from typing import Any

import pydantic
import yaml

from reliocc.schema import MISSING_KEY, STRICT_KEYS, UNKNOWN_KEY, format_error

TOP_LEVEL = ("device", "data", "corruptions", "stereo", "models", "train", "calibrate", "evaluate", "report")
"""Every top-level key a params file may hold."""


class ParamsError(Exception):
    """The params file is unreadable, or a key or value in it (or in an override) is invalid."""


class ParamsLoader(yaml.SafeLoader):
    """YAML as params files and ``--set`` values are read: a number written with a leading zero (``00``,
    ``08``, a KITTI sequence id) stays the string it looks like, never the integer 0 or 8."""

    def construct_yaml_int(self, node: yaml.Node) -> Any:  # type: ignore[override]
        text = self.construct_scalar(node)
        if isinstance(text, str) and re.fullmatch(r"[-+]?0[0-9_]+", text):
            return text
        return super().construct_yaml_int(node)

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict[Any, Any]:
        """A key written twice in one mapping is an error (DVC's YAML reader refuses it too), never last-one-wins."""
        seen: set[Any] = set()
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r} in one mapping", key_node.start_mark)
            seen.add(key)
        return super().construct_mapping(node, deep=deep)


ParamsLoader.add_constructor("tag:yaml.org,2002:int", ParamsLoader.construct_yaml_int)


def yaml_error(where: str, exc: yaml.YAMLError) -> str:
    """One line for a YAML syntax error: ``WHERE:LINE:COLUMN: <problem>`` (1-based, as editors count)."""
    mark = getattr(exc, "problem_mark", None)
    problem = getattr(exc, "problem", None) or exc.__class__.__name__
    context = getattr(exc, "context", None)
    position = f":{mark.line + 1}:{mark.column + 1}" if mark is not None else ""
    return f"{where}{position}: not valid YAML: {problem}" + (f" ({context})" if context else "")


def parse_override(text: str) -> tuple[list[str], Any]:
    """Split ``"a.b.c=value"`` into (["a", "b", "c"], value parsed as YAML)."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise ParamsError(f"--set {text!r}: expected key.path=value")
    try:
        value = yaml.load(raw, Loader=ParamsLoader) if raw.strip() else ""
    except yaml.YAMLError as exc:
        raise ParamsError(yaml_error(f"--set {text!r}: value", exc)) from None
    return key.strip().split("."), value


def _apply_override(tree: dict[str, Any], keys: list[str], value: Any, text: str) -> None:
    node: Any = tree
    for i, key in enumerate(keys[:-1]):
        if not isinstance(node, dict) or key not in node:
            raise ParamsError(f"--set {text!r}: unknown key {'.'.join(keys[: i + 1])!r}")
        node = node[key]
    if not isinstance(node, dict) or keys[-1] not in node:
        raise ParamsError(f"--set {text!r}: unknown key {'.'.join(keys)!r}")
    node[keys[-1]] = value


def _hint(name: str, known: list[str]) -> str:
    close = difflib.get_close_matches(name, known, n=1)
    return f" (did you mean {close[0]!r}?)" if close else ""


def read_tree(path: str | Path, overrides: list[str] | tuple[str, ...] = ()) -> dict[str, Any]:
    """The file as a mapping, overrides applied, top-level keys checked (ParamsError otherwise)."""
    path = Path(path)
    try:
        tree = yaml.load(path.read_text(), Loader=ParamsLoader)
    except FileNotFoundError:
        raise ParamsError(f"{path}: params file not found") from None
    except yaml.YAMLError as exc:
        raise ParamsError(yaml_error(str(path), exc)) from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ParamsError(f"{path}: cannot read params file ({exc.__class__.__name__}: {exc})".splitlines()[0]) from None
    if not isinstance(tree, dict):
        raise ParamsError(f"{path}: expected a mapping of sections at the top level")
    for key in tree:
        if key not in TOP_LEVEL:
            raise ParamsError(f"{path}: {key}: unknown key{_hint(str(key), list(TOP_LEVEL))}")
    for text in overrides:
        keys, value = parse_override(text)
        _apply_override(tree, keys, value, text)
    return tree


@functools.lru_cache(maxsize=None)
def _model(sections: tuple[tuple[str, Any], ...]) -> type[pydantic.BaseModel]:
    config = pydantic.ConfigDict(**{**STRICT_KEYS, "extra": "ignore"})  # sections not asked for are not validated
    return pydantic.create_model("Params", __config__=config, **{name: (kind, ...) for name, kind in sections})


def _message(path: Path, exc: pydantic.ValidationError) -> str:
    # A typo shows up as an unknown key plus a missing one: report the typo first, with a hint.
    errors = sorted(exc.errors(), key=lambda e: e["type"] not in UNKNOWN_KEY)
    first = errors[0]
    line = f"{path}: {format_error(first, '')}"
    explained = 1
    if first["type"] in UNKNOWN_KEY:
        siblings = [str(e["loc"][-1]) for e in errors if e["type"] in MISSING_KEY and e["loc"][:-1] == first["loc"][:-1]]
        hint = _hint(str(first["loc"][-1]), siblings)
        line += hint
        explained += bool(hint)  # the missing key the typo stands for
    return line + (f" (and {len(errors) - explained} more)" if len(errors) > explained else "")


def load_params(path: str | Path = "params.yaml", overrides: list[str] | tuple[str, ...] = (), **sections: Any) -> Any:
    """Read ``path``, apply ``overrides`` and validate the named ``sections`` ({top-level key: type}).

    Returns:
        A frozen object with one attribute per section asked for.

    Raises:
        ParamsError: one line naming the file, the key and what was expected.
    """
    path = Path(path)
    tree = read_tree(path, overrides)
    model = _model(tuple(sorted(sections.items(), key=lambda item: item[0])))
    try:
        return model.model_validate(tree, context={"tree": tree})
    except pydantic.ValidationError as exc:
        raise ParamsError(_message(path, exc)) from None


def params_hash(params: Any) -> str:
    """Stable sha256 (hex, 16 chars) of validated params (a model or section), for provenance."""
    dumped = params.model_dump(mode="json") if isinstance(params, pydantic.BaseModel) else pydantic.TypeAdapter(
        type(params)).dump_python(params, mode="json")
    blob = json.dumps(dumped, sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:16]
