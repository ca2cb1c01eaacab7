"""Evaluate every model of the benchmark under one condition, re-using results whose inputs did not change.

One condition's frames and stereo depth are decoded once and kept in memory; each network (and
the offline calibrators on the calibration base, sharing its forward pass) and each reference
predictor is evaluated on them and written as ``out_dir/<head>.json`` (+ ``samples_dir/<head>.npz``,
+ ``states_dir/<head>.npz``: every scan's metric states, for the bootstrap intervals).

A result is re-used instead of recomputed when its **fingerprint** matches the one stored in the
existing file: sha256 over everything the numbers are a function of: the checkpoint (and the
calibrator) bytes, the condition's input files (``inputs_digest``), the data fingerprint, the
model's settings (test-time ones included), the evaluation settings, the source of the library code
evaluation reaches (``code_digest``), and the torch version and device type. So when a DVC stage re-runs because one model changed, the
others are not evaluated again, and a code change re-evaluates everything.

``resampled`` calibrators (the fits on bootstrap resamples of the calib streets, heads ``<name>@r<k>``)
are more heads on the calibration base, in the same forward pass, written to their own folders
(``resampled_folders``: metrics, and states when given; never samples).
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Mapping
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

import torch

from reliocc.atomic import write_json
from reliocc.data.dataset import OccupancyDataset
from reliocc.engine.evaluation import EvaluationSettings, evaluate_checkpoint
from reliocc.engine.infer import save_samples_npz
from reliocc.engine.train import CachedSamples
from reliocc.errors import ConfigError
from reliocc.metrics.scan_states import write_states
from reliocc.models.checkpoint import file_sha256
from reliocc.methods.base import Method
from reliocc.models.config import Architecture

LIBRARY_PACKAGES = ("reliocc", "corruptions")
"""The packages whose code evaluation can run (never the command line's: the library does not import it)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Network:
    """One model to evaluate: its checkpoint and, for a network, the settings it must have been trained with."""

    name: str
    checkpoint: Path
    method: Method
    architecture: Architecture | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class HeadFolders:
    """Where one group of heads writes: ``metrics/<head>.json`` and, when given, ``samples/<head>.npz`` and
    ``states/<head>.npz``."""

    metrics: Path
    samples: Path | None = None
    states: Path | None = None

    @property
    def extra(self) -> list[Path]:
        return [d for d in (self.samples, self.states) if d is not None]


@dataclass(frozen=True, slots=True, kw_only=True)
class ConditionResult:
    """Per head: ``status`` "evaluated" or "re-used"; ``documents`` the metrics documents of those evaluated."""

    status: dict[str, str]
    documents: dict[str, dict[str, Any]]


def tree_digest(folder: Path) -> str:
    """sha256 over the relative paths and bytes of every file under ``folder`` (sorted)."""
    digest = hashlib.sha256()
    for path in sorted(p for p in folder.rglob("*") if p.is_file()):
        digest.update(str(path.relative_to(folder)).encode())
        digest.update(hashlib.sha256(path.read_bytes()).digest())
    return digest.hexdigest()


def code_digest() -> str:
    """sha256 of the source of every module evaluation can execute (``reliocc.imports``: the static import
    graph from this module), so that an edit elsewhere (the report, a corruption, the command line) keeps
    every stored result, and an edit to anything evaluation runs re-evaluates."""
    from reliocc.imports import ROOT, reached_files

    digest = hashlib.sha256()
    for path in sorted(reached_files([__name__], ROOT, LIBRARY_PACKAGES)):
        digest.update(path.relative_to(ROOT).as_posix().encode())
        digest.update(path.read_bytes())
    return digest.hexdigest()


def _fingerprint(**parts: Any) -> str:
    return hashlib.sha256(json.dumps(parts, sort_keys=True, default=str).encode()).hexdigest()


def _stored(folders: HeadFolders, head: str) -> str | None:
    """The fingerprint of ``head``'s existing result, when it is complete (document, samples, states)."""
    path = folders.metrics / f"{head}.json"
    if not path.is_file() or not all((folder / f"{head}.npz").is_file() for folder in folders.extra):
        return None
    try:
        return json.loads(path.read_text()).get("run", {}).get("fingerprint")
    except (OSError, json.JSONDecodeError):
        return None


def evaluate_condition(
    dataset: OccupancyDataset | CachedSamples,
    *,
    condition: str,
    networks: list[Network],
    calibration_base: str | None,
    calibrators: Mapping[str, Path],
    fingerprint: str,
    inputs_digest: str,
    settings: EvaluationSettings,
    device: str,
    out_dir: Path,
    samples_dir: Path | None,
    states_dir: Path | None = None,
    reuse: bool = True,
    resampled: Mapping[str, Path] | None = None,
    resampled_folders: HeadFolders | None = None,
) -> ConditionResult:
    """Evaluate ``networks`` (and ``calibrators`` and ``resampled`` calibrators on ``calibration_base``) under
    ``condition``; pass a ``CachedSamples`` to share the decoded frames (and stereo evidence) between calls.

    Returns:
        {head: "evaluated" | "re-used"} for every head written, and the documents of those evaluated.
    """
    shared = {"condition": condition, "data": fingerprint, "inputs": inputs_digest, "settings": asdict(settings),
              "code": code_digest(), "torch": str(torch.__version__), "device": torch.device(device).type}
    if (states_dir is None) != (settings.state_prr_bins == 0):
        raise ConfigError("evaluate_condition: give states_dir exactly when settings.state_prr_bins > 0")
    main = HeadFolders(metrics=out_dir, samples=samples_dir, states=states_dir)
    if resampled and resampled_folders is None:
        raise ConfigError("evaluate_condition: give resampled_folders with resampled calibrators")
    files = {**calibrators, **(resampled or {})}
    cached = dataset if isinstance(dataset, CachedSamples) else CachedSamples(dataset)  # decoded once for every model
    status: dict[str, str] = {}
    documents: dict[str, dict[str, Any]] = {}
    for net in networks:
        sha = file_sha256(net.checkpoint)
        own = {"checkpoint": sha, "method": None if net.method.reference else net.method.to_dict(),
               "architecture": None if net.architecture is None else net.architecture.to_dict()}
        heads = {net.name: _fingerprint(**shared, **own)}
        folders = {net.name: main}
        if net.name == calibration_base:
            heads.update({cal: _fingerprint(**shared, **own, calibrator=file_sha256(path)) for cal, path in files.items()})
            folders.update({cal: main for cal in calibrators})
            folders.update({cal: resampled_folders for cal in (resampled or {})})  # type: ignore[misc]
        todo = {h: f for h, f in heads.items() if not (reuse and _stored(folders[h], h) == f)}
        status.update({h: "re-used" for h in heads if h not in todo})
        if not todo:
            continue
        mc = net.method.test_passes > 1  # calibrators read the deterministic network
        passes = [[net.name], [h for h in todo if h != net.name]] if mc else [list(todo)]
        for group in (g for g in passes if any(h in todo for h in g)):
            result = evaluate_checkpoint(
                net.checkpoint, cached, name=net.name, architecture=net.architecture, method=net.method,
                fingerprint=fingerprint, condition=condition, settings=settings, device=device,
                calibrators={h: files[h] for h in group if h != net.name}, with_samples=samples_dir is not None,
            )
            for head in (h for h in group if h in todo):
                document = result.documents[head]
                document["run"]["fingerprint"] = todo[head]
                where = folders[head]
                if where.samples is not None:
                    save_samples_npz(where.samples / f"{head}.npz", result.samples[head])
                if where.states is not None:
                    write_states(where.states / f"{head}.npz", result.states[head])
                write_json(where.metrics / f"{head}.json", document)  # last: a document means its samples are there
                status[head] = "evaluated"
                documents[head] = document
    return ConditionResult(status=status, documents=documents)


def remove_other_heads(folders: HeadFolders, heads: set[str]) -> list[Path]:
    """Delete the result files in ``folders`` of heads not in ``heads`` (a resample no longer asked for: its
    folder is persistent under DVC), and return them; a folder that does not exist is left alone."""
    removed = []
    for folder, suffix in ((folders.metrics, ".json"), (folders.samples, ".npz"), (folders.states, ".npz")):
        if folder is None or not folder.is_dir():
            continue
        for path in sorted(folder.glob(f"*{suffix}")):
            if path.is_file() and path.stem not in heads:
                path.unlink()
                removed.append(path)
    return removed
