"""``params.yaml`` -> validated, frozen models; ``--set key.path=value`` overrides.

The whole file is validated at once; a typo (``data.sequnces``) or a wrong type gives one line
naming the file, the key and what was expected. Each section's model lives in its own module.
"""

from __future__ import annotations

import difflib
import hashlib
import json
from pathlib import Path
from typing import Any

import yaml
from pydantic import ValidationError

from pipeline.params.base import StrictModel
from pipeline.params.corruptions import CorruptionsParams
from pipeline.params.data import DataParams
from pipeline.params.models import CalibrateParams, ModelsParams, TrainParams
from pipeline.params.calibration import OFFLINE_METHODS
from pipeline.params.evaluation import EvaluateParams, ReportParams

REFERENCE_MODELS = ("empty", "prior")
"""The trivial predictors ``evaluate.references`` may name."""

__all__ = ["Params", "ParamsError", "load_params", "parse_override", "params_hash"]


class ParamsError(Exception):
    """The params file is unreadable, or a key or value in it (or in an override) is invalid."""


class Params(StrictModel):
    """Every value the pipeline uses; see the comments in ``params.yaml`` for meanings and units."""

    seed: int
    device: str
    data: DataParams
    corruptions: CorruptionsParams
    models: ModelsParams
    train: TrainParams
    calibrate: CalibrateParams
    evaluate: EvaluateParams
    report: ReportParams


def parse_override(text: str) -> tuple[list[str], Any]:
    """Split ``"a.b.c=value"`` into (["a", "b", "c"], value parsed as YAML)."""
    key, sep, raw = text.partition("=")
    if not sep or not key.strip():
        raise ParamsError(f"--set {text!r}: expected key.path=value")
    try:
        value = yaml.safe_load(raw) if raw.strip() else ""
    except yaml.YAMLError as exc:
        raise ParamsError(f"--set {text!r}: value is not valid YAML ({exc.__class__.__name__})") from None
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


def _format_error(path: Path, err: dict[str, Any]) -> str:
    loc = ".".join(str(p) for p in err["loc"]) or "<root>"
    if err["type"] == "extra_forbidden":
        return f"{path}: {loc}: unknown key"
    if err["type"] == "missing":
        return f"{path}: {loc}: missing key"
    return f"{path}: {loc}: {err['msg']} (got {err.get('input')!r})"


def load_params(path: str | Path = "params.yaml", overrides: list[str] | tuple[str, ...] = ()) -> Params:
    """Read, override and validate a params file.

    Raises:
        ParamsError: one line naming the file, the key and what was expected.
    """
    path = Path(path)
    try:
        tree = yaml.safe_load(path.read_text())
    except FileNotFoundError:
        raise ParamsError(f"{path}: params file not found") from None
    except (OSError, yaml.YAMLError) as exc:
        raise ParamsError(f"{path}: cannot read params file ({exc.__class__.__name__}: {exc})".splitlines()[0]) from None
    if not isinstance(tree, dict):
        raise ParamsError(f"{path}: expected a mapping of sections at the top level")
    for text in overrides:
        keys, value = parse_override(text)
        _apply_override(tree, keys, value, text)
    try:
        params = Params.model_validate(tree)
    except ValidationError as exc:
        # A typo shows up as an unknown key plus a missing one: report the typo, with a hint.
        errors = sorted(exc.errors(), key=lambda e: e["type"] != "extra_forbidden")
        first = _format_error(path, errors[0])
        if errors[0]["type"] == "extra_forbidden":
            missing = [e["loc"][-1] for e in errors if e["type"] == "missing" and e["loc"][:-1] == errors[0]["loc"][:-1]]
            close = difflib.get_close_matches(str(errors[0]["loc"][-1]), [str(m) for m in missing], n=1)
            if close:
                first += f" (did you mean {close[0]!r}?)"
        more = f" (and {len(errors) - 1} more)" if len(errors) > 1 else ""
        raise ParamsError(first + more) from None
    check_cross_references(params, path)
    return params


def _unknown(path: Path, key: str, name: str, known: list[str] | tuple[str, ...]) -> ParamsError:
    close = difflib.get_close_matches(name, list(known), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return ParamsError(f"{path}: {key}: unknown {name!r}{hint}; expected one of {', '.join(known)}")


def check_cross_references(params: Params, path: Path) -> None:
    """Names in ``evaluate`` and ``report`` must exist elsewhere in the file (ParamsError otherwise):
    models in ``models.online``, references and calibrators among the known ones, conditions
    among ``clean`` and the ``corruptions`` levels, ``report.map_condition`` among the conditions."""
    e = params.evaluate
    for key, names, known in (
        ("evaluate.models", e.models, tuple(params.models.online)),
        ("evaluate.references", e.references, REFERENCE_MODELS),
        ("evaluate.calibrators", e.calibrators, OFFLINE_METHODS),
    ):
        for name in names:
            if name not in known:
                raise _unknown(path, key, name, known)
        if len(set(names)) != len(names):
            raise ParamsError(f"{path}: {key}: a name is listed twice in {names}")
    if e.calibrators and "baseline" not in params.models.online:
        raise ParamsError(f"{path}: evaluate.calibrators: the offline calibrators need models.online.baseline (the frozen network)")
    available = params.corruptions.conditions()
    for condition in e.conditions:
        if condition not in available:
            raise _unknown(path, "evaluate.conditions", condition, available)
    if e.conditions and params.report.map_condition not in e.conditions:
        raise _unknown(path, "report.map_condition", params.report.map_condition, list(e.conditions))


def params_hash(params: StrictModel) -> str:
    """Stable sha256 (hex, 16 chars) of a params model or section, for provenance."""
    blob = json.dumps(params.model_dump(mode="json"), sort_keys=True).encode()
    return hashlib.sha256(blob).hexdigest()[:16]
