"""Checkpoints: state dict + model name and config + model grid + data manifest hash.

Saved with ``torch.save`` (atomically) and read with ``torch.load(weights_only=True)``: only
tensors and plain containers, no pickled code. Nothing time-dependent goes in, so the same
weights give a byte-identical file. ``load_checkpoint`` rebuilds the model and refuses a file
whose name, architecture, method, grid or data differ from what the caller expects.
"""

from __future__ import annotations

import hashlib
import io
import json
import os
from pathlib import Path
from typing import Any

import torch
from torch import nn

from reliocc.atomic import atomic_file
from reliocc.data.grid import VoxelGrid
from reliocc.errors import CheckpointError, ConfigError
from reliocc.methods.base import Method
from reliocc.methods.registry import parse_method
from reliocc.models.config import Architecture
from reliocc.models.factory import build_model

FORMAT = "reliocc-checkpoint"
VERSION = 1


def file_sha256(path: str | os.PathLike[str]) -> str:
    """sha256 (hex) of a file's bytes."""
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for chunk in iter(lambda: handle.read(1 << 20), b""):
            digest.update(chunk)
    return digest.hexdigest()


def _grid_dict(grid: VoxelGrid) -> dict[str, Any]:
    return {"shape": list(grid.shape), "voxel_size": float(grid.voxel_size), "origin": [float(o) for o in grid.origin]}


def _grid_from(values: dict[str, Any]) -> VoxelGrid:
    return VoxelGrid(shape=tuple(values["shape"]), voxel_size=values["voxel_size"], origin=tuple(values["origin"]))


def model_config(model: nn.Module) -> dict[str, Any]:
    """Name, architecture, method, classes and grid of a model, as plain data."""
    arch = getattr(model, "architecture", None)
    method = getattr(model, "method", None)
    return {
        "model": model.name,
        "architecture": None if arch is None else arch.to_dict(),
        "method": None if method is None else method.to_dict(),
        "num_classes": int(model.num_classes),
        "grid": _grid_dict(model.grid),
    }


def save_checkpoint(
    path: str | os.PathLike[str],
    model: nn.Module,
    *,
    data_manifest_sha256: str,
    extra: dict[str, Any] | None = None,
) -> str:
    """Write ``model``'s checkpoint atomically; returns the file's sha256.

    ``extra`` holds plain, deterministic provenance (class weights, training settings); never
    wall times, which would break byte-identical checkpoints.
    """
    meta = {**model_config(model), "data_manifest_sha256": str(data_manifest_sha256), "extra": dict(extra or {})}
    payload = {
        "format": FORMAT,
        "version": VERSION,
        # One canonical JSON string: pickling the dict itself would depend on which equal strings
        # happen to be the same object (pickle memoises by identity), changing bytes across processes.
        "meta": json.dumps(meta, sort_keys=True, allow_nan=False),
        "state_dict": {k: v.detach().cpu().contiguous() for k, v in model.state_dict().items()},
    }
    buffer = io.BytesIO()  # a file object: the archive's inner folder is "archive", not the (temporary) file name
    torch.save(payload, buffer)
    with atomic_file(path) as tmp:
        tmp.write_bytes(buffer.getvalue())
    return file_sha256(path)


def read_checkpoint(path: str | os.PathLike[str]) -> dict[str, Any]:
    """The metadata (model, architecture, method, num_classes, grid, data_manifest_sha256, extra)
    and ``state_dict`` of a checkpoint file (raises CheckpointError when it is not one)."""
    path = Path(path)
    if not path.is_file():
        raise CheckpointError(f"{path}: checkpoint not found")
    try:
        payload = torch.load(path, map_location="cpu", weights_only=True)
    except Exception as exc:  # torch raises many types for a bad file
        raise CheckpointError(f"{path}: not a readable checkpoint ({exc.__class__.__name__})") from None
    if not isinstance(payload, dict) or payload.get("format") != FORMAT:
        raise CheckpointError(f"{path}: not a reliocc model checkpoint (format {FORMAT!r} expected)")
    if payload.get("version") != VERSION:
        raise CheckpointError(f"{path}: checkpoint version {payload.get('version')!r}, expected {VERSION}")
    try:
        meta = json.loads(payload["meta"])
        state = payload["state_dict"]
    except (KeyError, TypeError, ValueError):
        raise CheckpointError(f"{path}: checkpoint lacks readable metadata or weights") from None
    return {"format": FORMAT, "version": VERSION, **meta, "state_dict": state}


def _mismatch(path: Path, key: str, saved: Any, expected: Any) -> CheckpointError:
    return CheckpointError(f"{path}: checkpoint {key} {saved!r} does not match the expected {expected!r}")


def load_checkpoint(
    path: str | os.PathLike[str],
    *,
    name: str | None = None,
    architecture: Architecture | None = None,
    method: Method | None = None,
    grid: VoxelGrid | None = None,
    data_manifest_sha256: str | None = None,
) -> tuple[nn.Module, dict[str, Any]]:
    """Rebuild the model of a checkpoint, checking it against what the caller expects.

    Every expectation left as None is not checked. Method settings are compared without their
    test-time keys (e.g. MC dropout's ``test_samples``).

    Returns:
        (model on CPU in eval mode, metadata: the payload without its state dict).

    Raises:
        CheckpointError: unreadable file, or any mismatch (named, with both values).
    """
    path = Path(path)
    payload = read_checkpoint(path)
    meta = {k: v for k, v in payload.items() if k != "state_dict"}
    if name is not None and meta["model"] != name:
        raise _mismatch(path, "model", meta["model"], name)
    if architecture is not None and meta["architecture"] is not None:
        expected = architecture.to_dict()
        for key in sorted(set(expected) | set(meta["architecture"])):
            if meta["architecture"].get(key) != expected.get(key):
                raise _mismatch(path, f"architecture.{key}", meta["architecture"].get(key), expected.get(key))
    if method is not None and meta["method"] is not None:
        try:
            saved = parse_method(meta["model"], meta["method"]).training_dict()
        except ConfigError as exc:
            raise CheckpointError(f"{path}: the checkpoint's method settings are not valid here: {exc}") from None
        wanted = method.training_dict()
        for key in sorted(set(saved) | set(wanted), key=lambda k: (k != "method", k)):
            if saved.get(key) != wanted.get(key):
                raise _mismatch(path, f"method.{key}", saved.get(key), wanted.get(key))
    if grid is not None and meta["grid"] != _grid_dict(grid):
        raise _mismatch(path, "grid", meta["grid"], _grid_dict(grid))
    if data_manifest_sha256 is not None and meta["data_manifest_sha256"] != data_manifest_sha256:
        raise CheckpointError(
            f"{path}: checkpoint was trained on data with manifest sha256 {meta['data_manifest_sha256'][:23]}..., "
            f"this dataset has {data_manifest_sha256[:23]}... (retrain, or point --data at the training data)"
        )
    try:
        model = build_model(meta["model"], _grid_from(meta["grid"]), architecture=meta["architecture"],
                            method=meta["method"], num_classes=meta["num_classes"])
        model.load_state_dict(payload["state_dict"], strict=True)
    except (ConfigError, RuntimeError, KeyError) as exc:
        raise CheckpointError(f"{path}: weights do not fit the model they describe ({str(exc).splitlines()[0]})") from None
    return model.eval(), meta
