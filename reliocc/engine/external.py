"""External models in the benchmark: a command that writes official-format predictions, or an in-process predictor.

Two kinds (``evaluate.external`` in params.yaml, ``docs/external-models.md``):

- **command**: a shell template run once per condition with ``{dataset}`` (the condition's SemanticKITTI
  root: both cameras, ``calib.txt``, ``poses.txt``), ``{predictions}`` (the folder to write
  ``sequences/SS/predictions/FFFFFF.label`` + ``.conf.npz`` into), ``{condition}``, ``{sequences}``
  (space-separated) and ``{grid}`` (``X Y Z`` of the grid the predictions must be at: the model grid,
  so that they are scored exactly as the built-in models); the predictions are then read with
  ``reliocc.metrics.label_predictions`` and scored against the val labels;
- **python**: ``"module:factory"``; the factory returns an object with ``predict(batch) -> probs`` (or
  ``(probs, sigma)``): probs (B, C, X, Y, Z) summing to 1 over C at the model grid, sigma (B, X, Y, Z) > 0
  or None, on the batch's device; it runs on our loader (``reliocc.data.dataset``), CPU or CUDA.

Either way the result is the built-in models' document (``{"model", "condition", "metrics", "run"}``, with
``run.external`` true) and per-scan states, from the same accumulators, so the report treats it alike.
"""

from __future__ import annotations

import importlib
import shlex
import subprocess
from collections.abc import Callable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import torch
from torch import nn

from reliocc.classes import NUM_CLASSES
from reliocc.data.grid import VoxelGrid
from reliocc.engine.infer import ScanStateKeeper, run_evaluation
from reliocc.engine.settings import EXTERNAL_PLACEHOLDERS as PLACEHOLDERS
from reliocc.engine.settings import EvaluationSettings
from reliocc.errors import ConfigError, ReliOccError
from reliocc.metrics.accumulators import OccupancyMetrics
from reliocc.metrics.label_predictions import (
    NO_CONFIDENCE_REASON,
    confusion_of,
    plan_label_predictions,
    prediction_probabilities,
    read_label_prediction,
    semantickitti_scores,
    without_confidence,
)
from reliocc.metrics.scan_states import ScanStates
from reliocc.models.outputs import OccOutput

__all__ = ["ExternalModelError", "ExternalResult", "command_line", "run_command", "evaluate_prediction_tree",
           "load_predictor", "evaluate_predictor", "PLACEHOLDERS"]


class ExternalModelError(ReliOccError, RuntimeError):
    """An external model's command failed, or its factory does not give a usable predictor."""


@dataclass(frozen=True, slots=True, kw_only=True)
class ExternalResult:
    """One external model under one condition: its metrics document and per-scan states."""

    document: dict[str, Any]
    states: ScanStates | None


def command_line(template: str, *, dataset: Path, predictions: Path, condition: str, sequences: Sequence[str],
                 grid: Sequence[int]) -> str:
    """The template with its placeholders filled (paths shell-quoted); ConfigError on an unknown one."""
    values = {"dataset": shlex.quote(str(dataset)), "predictions": shlex.quote(str(predictions)),
              "condition": shlex.quote(condition), "sequences": " ".join(shlex.quote(s) for s in sequences),
              "grid": " ".join(str(int(n)) for n in grid)}
    try:
        return template.format(**values)
    except (KeyError, IndexError, ValueError) as exc:
        raise ConfigError(f"external command {template!r}: placeholder {exc} is not one of "
                          f"{', '.join('{' + p + '}' for p in PLACEHOLDERS)}") from None


def run_command(command: str, *, cwd: Path) -> None:
    """Run ``command`` in a shell from ``cwd``; ExternalModelError naming its exit code and last stderr line."""
    done = subprocess.run(command, shell=True, cwd=cwd, capture_output=True, text=True)
    if done.returncode != 0:
        last = next((line for line in reversed(done.stderr.strip().splitlines()) if line.strip()), "no output on stderr")
        raise ExternalModelError(f"external command exited with {done.returncode}: {last.strip()} (command: {command})")


def _document(name: str, condition: str, metrics: dict[str, Any], run: dict[str, Any]) -> dict[str, Any]:
    return {"model": name, "condition": condition, "metrics": metrics, "run": {**run, "external": True}}


def evaluate_prediction_tree(
    pred_dir: Path,
    frames: Mapping[str, Sequence[int]],
    read_labels: Callable[[str, int], np.ndarray],
    *,
    name: str,
    condition: str,
    grid: VoxelGrid,
    settings: EvaluationSettings,
    data_fingerprint: str,
    device: str = "cpu",
) -> ExternalResult:
    """Score ``pred_dir``'s ``.label`` (+ ``.conf.npz``) files of ``frames`` ({sequence: labelled frames}) against
    ``read_labels(sequence, frame)`` (training ids on ``grid``, 255 ignored), scan by scan; ECE by range reads
    the distance of each voxel centre from the velodyne origin, as for the built-in models.

    Raises:
        DataFormatError, MetricInputError: a missing, mis-sized or invalid file (one line naming it).
    """
    grid_shape = tuple(grid.shape)
    voxel_range = torch.from_numpy(grid.centre_range()).to(device)
    files = plan_label_predictions(pred_dir, frames, grid_shape=grid_shape)
    total = OccupancyMetrics(NUM_CLASSES, settings.ece_bins, settings.prr_bins)
    keeper = ScanStateKeeper(settings.state_prr_bins, settings.street_frames) if settings.state_prr_bins > 0 else None
    confusion = np.zeros((NUM_CLASSES, NUM_CLASSES), dtype=np.int64)
    for item in files:
        labels = np.ascontiguousarray(read_labels(item.sequence, item.frame))
        prediction = read_label_prediction(item, grid_shape)
        confusion += confusion_of(prediction.classes, labels)
        probs = torch.from_numpy(prediction_probabilities(prediction)).unsqueeze(0).to(device)
        sigma = None if prediction.uncertainty is None else torch.from_numpy(prediction.uncertainty).unsqueeze(0).to(device)
        scan = OccupancyMetrics(NUM_CLASSES, settings.ece_bins, settings.prr_bins)
        scan.update(probs, torch.from_numpy(labels).unsqueeze(0).to(device), sigma, voxel_range=voxel_range)
        total.merge(scan)
        if keeper is not None:
            keeper.add(name, scan)
            keeper.add_scan(item.sequence, item.frame)
    with_confidence = bool(files) and files[0].confidence_path is not None
    metrics = total.compute() if with_confidence else without_confidence(total.compute(), NO_CONFIDENCE_REASON)
    run = {"num_samples": len(files), "source": "command", "format": "label", "confidence": with_confidence,
           "data_fingerprint": data_fingerprint, "grid": list(grid_shape), "semantickitti": semantickitti_scores(confusion)}
    return ExternalResult(document=_document(name, condition, metrics, run),
                          states=None if keeper is None else keeper.states()[name])


def load_predictor(spec: str) -> Any:
    """``"package.module:factory"`` -> ``factory()``, an object with ``predict(batch)``.

    Raises:
        ExternalModelError: a malformed spec, a module or factory that cannot be imported, no ``predict``.
    """
    module_name, sep, attribute = spec.partition(":")
    if not sep or not module_name or not attribute:
        raise ExternalModelError(f"external model {spec!r}: expected 'package.module:factory'")
    try:
        factory = getattr(importlib.import_module(module_name), attribute)
    except (ImportError, AttributeError) as exc:
        raise ExternalModelError(f"external model {spec!r}: {exc.__class__.__name__}: {exc}") from None
    predictor = factory()
    if not callable(getattr(predictor, "predict", None)):
        raise ExternalModelError(f"external model {spec!r}: the factory's object has no predict(batch) method")
    return predictor


class _PredictorNet(nn.Module):
    """An external predictor seen as a network by ``run_evaluation``: logits = log(probs), sigma as given."""

    def __init__(self, predictor: Any, spec: str, grid: VoxelGrid) -> None:
        super().__init__()
        self.predictor, self.spec, self.grid, self.grid_shape = predictor, spec, grid, tuple(grid.shape)
        self.num_classes = NUM_CLASSES
        self.uncertainty = spec  # not None: PRR is also ranked by the predictor's sigma when it gives one

    def forward(self, batch: Any, **_: Any) -> OccOutput:
        out = self.predictor.predict(batch)
        probs, sigma = out if isinstance(out, tuple) else (out, None)
        b = batch.labels.shape[0]
        expected = (b, NUM_CLASSES, *self.grid_shape)
        if not isinstance(probs, torch.Tensor) or tuple(probs.shape) != expected:
            raise ExternalModelError(f"external model {self.spec!r}: predict(batch) must return probabilities of shape "
                                     f"{expected}, got {getattr(probs, 'shape', type(probs).__name__)}")
        logits = torch.log(probs.float().clamp_min(torch.finfo(torch.float32).tiny))
        if sigma is not None:
            sigma = torch.as_tensor(sigma, dtype=torch.float32, device=logits.device).reshape(b, 1, *self.grid_shape)
        return OccOutput(logits=logits, features=logits.new_zeros((b, 1, *self.grid_shape)), sigma=sigma)


def evaluate_predictor(spec: str, loader: Any, *, name: str, condition: str, grid: VoxelGrid,
                       settings: EvaluationSettings, data_fingerprint: str, device: str = "cpu") -> ExternalResult:
    """Run an in-process predictor (``load_predictor(spec)``) over ``loader``'s batches and score it like a network
    (its probabilities pass through softmax(log p), equal to p within float32 rounding)."""
    net = _PredictorNet(load_predictor(spec), spec, grid)
    result = run_evaluation(net, loader, device, metric_kwargs={"ece_bins": settings.ece_bins, "prr_bins": settings.prr_bins},
                            uncertainty=True, state_prr_bins=settings.state_prr_bins, street_frames=settings.street_frames)
    (head, metrics), = result.metrics.items()
    run = {"num_samples": result.num_samples, "source": "python", "predictor": spec,
           "data_fingerprint": data_fingerprint, "grid": list(grid.shape)}
    return ExternalResult(document=_document(name, condition, metrics, run), states=result.states.get(head))
