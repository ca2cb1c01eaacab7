"""The calibrator protocol, the fitting loop every method shares, and calibrator files.

A calibrator maps the frozen network's logits (plus, for some methods, the voxel features or the
voxel-centre depth) to calibrated probabilities. ``fit`` runs AdamW over random mini-batches of
voxels drawn with the caller's ``torch.Generator`` (shuffles and noise), so the same generator
seed and data give the same parameters; no global RNG is touched.
"""

from __future__ import annotations

import contextlib
import io
import math
import time
from collections.abc import Iterator, Mapping
from dataclasses import asdict, dataclass, field, fields
from pathlib import Path
from typing import Any, ClassVar

import torch
import torch.nn.functional as F
from torch import nn

from reliocc.atomic import atomic_file
from reliocc.calibration.scores import negative_log_likelihood
from reliocc.errors import CheckpointError, ConfigError
from reliocc.models.outputs import VoxelOutputs

FILE_FORMAT = "reliocc-calibrator"
FILE_VERSION = 1


@dataclass(frozen=True, slots=True)
class VoxelBatch:
    """One mini-batch of voxels: logits (B, C), labels (B,), features (B, D) and depth (B,) metres
    when the method needs them, else None."""

    logits: torch.Tensor
    labels: torch.Tensor
    features: torch.Tensor | None = None
    depth: torch.Tensor | None = None


@dataclass(frozen=True, slots=True, kw_only=True)
class FitReport:
    """What a fit did: voxels and steps used, mean loss terms per epoch and per logging window, diagnostics."""

    method: str
    voxels: int
    epochs: int
    steps: int
    batch_size: int
    lr: float
    wall_time_s: float
    epoch_losses: list[dict[str, float]] = field(default_factory=list)
    """Per pass over the voxels: voxel-weighted mean of each loss term and of ``total``."""
    curve: list[dict[str, float]] = field(default_factory=list)
    """Per ``log_every`` steps: ``step``, ``epoch`` (passes so far, fractional), ``wall_time_s``, means."""
    info: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


class Calibrator(nn.Module):
    """Base of every offline calibrator (network frozen, fitted on the ``calib`` split).

    Subclasses set ``name``, the ``Config`` dataclass, which inputs they need, and implement
    ``scaled_logits`` and ``reset_parameters`` (and, when the loss is not plain NLL,
    ``loss_terms``/``loss_weights``).

    Shape:
        logits (N, C), features (N, D), depth (N,) metres -> probs (N, C), rows sum to 1.
    """

    name: ClassVar[str] = ""
    Config: ClassVar[type]
    needs_features: ClassVar[bool] = False
    needs_depth: ClassVar[bool] = False
    needs_head: ClassVar[bool] = False

    def __init__(self, *, num_classes: int, feature_dim: int, config: Any) -> None:
        super().__init__()
        if num_classes < 2:
            raise ConfigError(f"{self.name}: num_classes must be >= 2, got {num_classes}")
        if self.needs_features and feature_dim < 1:
            raise ConfigError(f"{self.name}: feature_dim must be >= 1, got {feature_dim}")
        self.num_classes = int(num_classes)
        self.feature_dim = int(feature_dim)
        self.cfg = config
        self.meta: dict[str, Any] = {}

    # ------------------------------------------------------------------ interface
    @property
    def preserves_argmax(self) -> bool:
        """True when argmax(forward(z)) == argmax(z) is guaranteed for every input."""
        raise NotImplementedError

    def config_dict(self) -> dict[str, Any]:
        """The method's config as plain values (enough, with C and D, to rebuild it)."""
        return {f.name: getattr(self.cfg, f.name) for f in fields(self.cfg)}

    def scaled_logits(
        self, logits: torch.Tensor, *, features: torch.Tensor | None = None, depth: torch.Tensor | None = None
    ) -> torch.Tensor:
        """The calibrated logits (N, C): probs = softmax of them."""
        raise NotImplementedError

    def log_probs(
        self, logits: torch.Tensor, *, features: torch.Tensor | None = None, depth: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Calibrated log-probabilities (N, C) (what the NLL reads)."""
        return F.log_softmax(self.scaled_logits(logits, features=features, depth=depth), dim=-1)

    def forward(
        self, logits: torch.Tensor, *, features: torch.Tensor | None = None, depth: torch.Tensor | None = None
    ) -> torch.Tensor:
        """Calibrated probabilities (N, C) of the frozen network's logits (N, C)."""
        self._check_inputs(logits, features, depth)
        return F.softmax(self.scaled_logits(logits, features=features, depth=depth), dim=-1)

    def reset_parameters(self, generator: torch.Generator) -> None:
        """Set every parameter to its configured initial value (``fit`` starts from there)."""
        raise NotImplementedError

    def prepare(self, outputs: VoxelOutputs, *, generator: torch.Generator) -> tuple[torch.Tensor | None, dict[str, float]]:
        """Data-dependent set-up before the gradient steps (thresholds, statistics).

        Returns the indices (long, on CPU) of the voxels the gradient loop trains on, or None
        for all of them, and diagnostics for the fit report.
        """
        return None, {}

    def loss_terms(self, batch: VoxelBatch, *, head: nn.Module | None, generator: torch.Generator) -> dict[str, torch.Tensor]:
        """Unweighted loss terms of one batch; default: the NLL of the calibrated probabilities."""
        log_p = self.log_probs(batch.logits, features=batch.features, depth=batch.depth)
        return {"nll": negative_log_likelihood(log_p, batch.labels)}

    def loss_weights(self) -> dict[str, float]:
        """Weight of each term of ``loss_terms`` in the total loss."""
        return {"nll": 1.0}

    def fit_info(self) -> dict[str, float]:
        """Fitted values worth printing (temperatures, thresholds)."""
        return {}

    # ------------------------------------------------------------------ fitting
    def fit(
        self,
        outputs: VoxelOutputs,
        *,
        head: nn.Module | None = None,
        epochs: int,
        lr: float,
        batch_size: int,
        generator: torch.Generator,
        max_steps: int | None = None,
        weight_decay: float = 0.0,
        log_every: int | None = None,
    ) -> FitReport:
        """Fit on frozen outputs with AdamW: ``epochs`` passes over shuffled batches of ``batch_size`` voxels,
        stopping early after ``max_steps`` optimiser steps when given.

        The network (and ``head``) stay frozen; only this module's parameters change, starting
        from their configured initial values (a second fit starts afresh). Initial draws,
        shuffles and noise come from ``generator`` (drawn on its device), so the same seed gives
        the same parameters. The module moves to the device of ``outputs.logits``. With
        ``log_every``, ``FitReport.curve`` holds the mean loss terms of every ``log_every`` steps.
        """
        self._check_outputs(outputs)
        if self.needs_head and head is None:
            raise ConfigError(f"{self.name}: fit needs the frozen completion head (head=None given)")
        if (epochs < 0 or batch_size < 1 or not (lr > 0 and math.isfinite(lr)) or weight_decay < 0
                or (max_steps is not None and max_steps < 0) or (log_every is not None and log_every < 1)):
            raise ConfigError(
                f"{self.name}: expected epochs >= 0, batch_size >= 1, lr > 0, weight_decay >= 0, max_steps >= 0, "
                f"log_every >= 1; got epochs={epochs}, batch_size={batch_size}, lr={lr}, "
                f"weight_decay={weight_decay}, max_steps={max_steps}, log_every={log_every}"
            )
        limit = math.inf if max_steps is None else max_steps
        device = outputs.logits.device
        self.to(device)
        start = time.perf_counter()
        with torch.no_grad():
            self.reset_parameters(generator)
            selected, info = self.prepare(outputs, generator=generator)
        count = len(outputs) if selected is None else int(selected.numel())
        params = [p for p in self.parameters() if p.requires_grad]
        optimiser = _adamw(params, lr=lr, weight_decay=weight_decay) if params else None
        weights = self.loss_weights()
        epoch_losses: list[dict[str, float]] = []
        curve: list[dict[str, float]] = []
        steps = visits = 0
        window = _Means()
        self.train()
        with _frozen(head):
            for _ in range(epochs if optimiser is not None and count > 0 else 0):
                if steps >= limit:
                    break
                order = torch.randperm(count, generator=generator, device=generator.device).cpu()
                if selected is not None:
                    order = selected[order]
                epoch = _Means()
                for lo in range(0, count, batch_size):
                    if steps >= limit:
                        break
                    batch = self._take(outputs, order[lo : lo + batch_size].to(device))
                    terms = self.loss_terms(batch, head=head, generator=generator)
                    total = sum(weights[k] * v for k, v in terms.items())
                    optimiser.zero_grad(set_to_none=True)
                    total.backward()
                    optimiser.step()
                    steps += 1
                    n = int(batch.labels.shape[0])
                    visits += n
                    values = {**terms, "total": total}
                    epoch.add(values, n)
                    if log_every is not None:
                        window.add(values, n)
                        if steps % log_every == 0:
                            curve.append(window.row(step=steps, epoch=visits / count, wall_time_s=time.perf_counter() - start))
                            window = _Means()
                epoch_losses.append(epoch.means())
        if window.weight:
            curve.append(window.row(step=steps, epoch=visits / count, wall_time_s=time.perf_counter() - start))
        self.eval()
        with torch.no_grad():
            info = {**info, **self.fit_info()}
        return FitReport(
            method=self.name, voxels=count, epochs=len(epoch_losses), steps=steps, batch_size=batch_size, lr=lr,
            wall_time_s=time.perf_counter() - start, epoch_losses=epoch_losses, curve=curve, info=info,
        )

    # ------------------------------------------------------------------ helpers
    def _take(self, outputs: VoxelOutputs, index: torch.Tensor) -> VoxelBatch:
        # index_select: several times faster than advanced indexing for row gathers on CPU.
        return VoxelBatch(
            logits=outputs.logits.index_select(0, index),
            labels=outputs.labels.index_select(0, index),
            features=outputs.features.index_select(0, index) if self.needs_features else None,
            depth=outputs.depth.index_select(0, index) if self.needs_depth else None,
        )

    def _check_inputs(self, logits: torch.Tensor, features: torch.Tensor | None, depth: torch.Tensor | None) -> None:
        if logits.ndim != 2 or logits.shape[1] != self.num_classes:
            raise ConfigError(f"{self.name}: logits must be (N, {self.num_classes}), got {tuple(logits.shape)}")
        n = logits.shape[0]
        if self.needs_features:
            if features is None:
                raise ConfigError(f"{self.name}: needs the voxel features (features=None given)")
            if features.shape != (n, self.feature_dim):
                raise ConfigError(f"{self.name}: features must be ({n}, {self.feature_dim}), got {tuple(features.shape)}")
        if self.needs_depth:
            if depth is None:
                raise ConfigError(f"{self.name}: needs the voxel-centre depth (depth=None given)")
            if depth.shape != (n,):
                raise ConfigError(f"{self.name}: depth must be ({n},), got {tuple(depth.shape)}")

    def _check_outputs(self, outputs: VoxelOutputs) -> None:
        self._check_inputs(
            outputs.logits,
            outputs.features if self.needs_features else None,
            outputs.depth if self.needs_depth else None,
        )
        n = len(outputs)
        if n == 0 or outputs.logits.shape[0] != n:
            raise ConfigError(f"{self.name}: fit needs N > 0 voxels with N logits and N labels, "
                              f"got {outputs.logits.shape[0]} logits and {n} labels")
        labels = outputs.labels
        if labels.dtype != torch.int64 or int(labels.min()) < 0 or int(labels.max()) >= self.num_classes:
            raise ConfigError(f"{self.name}: labels must be int64 in 0..{self.num_classes - 1} "
                              f"(ignored voxels removed), got {labels.dtype} in "
                              f"[{int(labels.min())}, {int(labels.max())}]")
        if not bool(torch.isfinite(outputs.logits).all()):
            raise ConfigError(f"{self.name}: logits hold NaN or inf")


def _adamw(params: list[nn.Parameter], *, lr: float, weight_decay: float) -> torch.optim.AdamW:
    """AdamW, fused where torch supports it (CPU and CUDA: ~4x less overhead per step on tiny models)."""
    fused = all(p.device.type in ("cpu", "cuda") for p in params)
    return torch.optim.AdamW(params, lr=lr, weight_decay=weight_decay, fused=fused or None)


class _Means:
    """Voxel-weighted running means of loss terms (summed as tensors: no sync per step)."""

    def __init__(self) -> None:
        self.sums: dict[str, torch.Tensor] = {}
        self.weight = 0

    def add(self, values: Mapping[str, torch.Tensor], n: int) -> None:
        for k, v in values.items():
            self.sums[k] = self.sums.get(k, 0.0) + v.detach() * n
        self.weight += n

    def means(self) -> dict[str, float]:
        return {k: float(v) / self.weight for k, v in self.sums.items()}

    def row(self, **extra: float) -> dict[str, float]:
        return {**extra, **self.means()}


@contextlib.contextmanager
def _frozen(head: nn.Module | None) -> Iterator[None]:
    """Head in eval mode with requires_grad off for the duration (gradients still flow through it)."""
    if head is None:
        yield
        return
    flags = [(p, p.requires_grad) for p in head.parameters()]
    was_training = head.training
    for p, _ in flags:
        p.requires_grad_(False)
    head.eval()
    try:
        yield
    finally:
        for p, flag in flags:
            p.requires_grad_(flag)
        head.train(was_training)


# ---------------------------------------------------------------------- files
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
    from reliocc.calibration.registry import build_calibrator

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
