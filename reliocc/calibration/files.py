"""Calibrator files: method name, class count, feature size, config, state dict and provenance.

Written with ``torch.save`` (atomically) and read with ``torch.load(weights_only=True)``; the same
module and meta give a byte-identical file.
"""

from __future__ import annotations

import io
from collections.abc import Mapping
from pathlib import Path
from typing import Any

import torch

from reliocc.atomic import atomic_file
from reliocc.calibration.protocol import Calibrator
from reliocc.calibration.registry import build_calibrator
from reliocc.errors import CheckpointError, ConfigError

FILE_FORMAT = "reliocc-calibrator"
FILE_VERSION = 1


def _plain(value: Any, where: str) -> Any:
    """A copy of ``value`` made of exact builtins only (what ``torch.load(weights_only=True)`` reads back).

    Subclasses (``torch.__version__`` is a ``str`` subclass, numpy scalars) become their builtin.
    """
    if value is None or type(value) in (bool, int, float, str):
        return value
    if isinstance(value, bool):
        return bool(value)
    for kind in (str, int, float):
        if isinstance(value, kind):
            return kind(value)
    if isinstance(value, (list, tuple)):
        return [_plain(v, f"{where}[{i}]") for i, v in enumerate(value)]
    if isinstance(value, Mapping):
        out = {}
        for k, v in value.items():
            if not isinstance(k, str):
                raise ConfigError(f"calibrator meta: key {k!r} at {where} must be a string")
            out[str(k)] = _plain(v, f"{where}.{k}")
        return out
    raise ConfigError(f"calibrator meta: {where} holds a {type(value).__name__}; expected plain values")


def save_calibrator(path: str | Path, module: Calibrator, meta: Mapping[str, Any] | None = None) -> None:
    """Write the calibrator (method name, C, D, config, state dict, ``meta``) atomically to ``path``.

    ``meta`` holds plain values only (provenance: base checkpoint hash, data fingerprint, fit
    settings and diagnostics); the same module and meta give a byte-identical file, so keep wall
    times out of it.
    """
    meta = _plain(dict(meta or {}), "meta")
    payload = {
        "format": FILE_FORMAT,
        "version": FILE_VERSION,
        "method": module.name,
        "num_classes": module.num_classes,
        "feature_dim": module.feature_dim,
        "config": module.config_dict(),
        "state_dict": {k: v.detach().cpu().clone() for k, v in module.state_dict().items()},
        "meta": meta,
    }
    buffer = io.BytesIO()  # torch names the archive's inner folder after a file path: keep it fixed
    torch.save(payload, buffer)
    with atomic_file(path) as tmp:
        tmp.write_bytes(buffer.getvalue())


def load_calibrator(
    path: str | Path, *, map_location: str | torch.device = "cpu", base_checkpoint_sha256: str | None = None
) -> Calibrator:
    """Read a file written by ``save_calibrator`` (``weights_only=True``); ``module.meta`` holds its meta.

    With ``base_checkpoint_sha256``, the file's ``meta["base_checkpoint_sha256"]`` (the frozen
    network it was fitted on) must equal it.

    Raises:
        CheckpointError: missing, unreadable, not a calibrator file, state not matching its
            config, or fitted on another network.
    """
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: calibrator file not found")
    try:
        payload = torch.load(path, map_location=map_location, weights_only=True)
    except Exception as exc:  # noqa: BLE001 - any unpickling failure means "not our file"
        raise CheckpointError(f"{path}: not a readable calibrator file ({type(exc).__name__})") from None
    if not isinstance(payload, dict) or payload.get("format") != FILE_FORMAT:
        raise CheckpointError(f"{path}: not a reliocc calibrator file (expected format {FILE_FORMAT!r})")
    if payload.get("version") != FILE_VERSION:
        raise CheckpointError(f"{path}: calibrator file version {payload.get('version')!r}, expected {FILE_VERSION}")
    missing = [k for k in ("method", "num_classes", "feature_dim", "config", "state_dict", "meta") if k not in payload]
    if missing:
        raise CheckpointError(f"{path}: calibrator file lacks {', '.join(missing)}")
    try:
        module = build_calibrator(payload["method"], payload["config"], payload["num_classes"], payload["feature_dim"])
    except (ConfigError, TypeError) as exc:
        raise CheckpointError(f"{path}: {exc}") from None
    _check_state(path, module, payload["state_dict"])
    module.load_state_dict(payload["state_dict"], strict=True)
    module.meta = dict(payload["meta"])
    if base_checkpoint_sha256 is not None and module.meta.get("base_checkpoint_sha256") != base_checkpoint_sha256:
        saved = str(module.meta.get("base_checkpoint_sha256"))
        raise CheckpointError(f"{path}: calibrator was fitted on network {saved[:12]}..., "
                              f"not on {base_checkpoint_sha256[:12]}... (re-run reliocc calibrate)")
    return module.eval()


def _check_state(path: Path, module: Calibrator, state: Any) -> None:
    """The stored state must have exactly the module's keys and shapes (one-line error otherwise)."""
    if not isinstance(state, Mapping):
        raise CheckpointError(f"{path}: state_dict must be a mapping of tensors")
    expected = module.state_dict()
    for key in expected:
        if key not in state:
            raise CheckpointError(f"{path}: state_dict lacks {key!r} for method {module.name!r}")
        if not isinstance(state[key], torch.Tensor) or state[key].shape != expected[key].shape:
            shape = tuple(state[key].shape) if isinstance(state[key], torch.Tensor) else type(state[key]).__name__
            raise CheckpointError(f"{path}: state_dict {key!r} has shape {shape}, "
                                  f"expected {tuple(expected[key].shape)} for method {module.name!r}")
    unexpected = sorted(set(state) - set(expected))
    if unexpected:
        raise CheckpointError(f"{path}: state_dict has unexpected key {unexpected[0]!r} for method {module.name!r}")
