"""The calibrator protocol: what every offline method implements, and the input checks they share.

A calibrator maps the frozen network's logits (plus, for some methods, the voxel features or the
voxel-centre depth) to calibrated probabilities. ``reliocc.calibration.fitting.fit_calibrator``
fits any of them; ``reliocc.calibration.files`` saves and loads them.
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from typing import Any, ClassVar

import torch
import torch.nn.functional as F
from torch import nn

from reliocc.calibration.scores import negative_log_likelihood
from reliocc.errors import ConfigError
from reliocc.models.outputs import VoxelOutputs

@dataclass(frozen=True, slots=True)
class VoxelBatch:
    """One mini-batch of voxels: logits (B, C), labels (B,), features (B, D) and depth (B,) metres
    when the method needs them, else None."""

    logits: torch.Tensor
    labels: torch.Tensor
    features: torch.Tensor | None = None
    depth: torch.Tensor | None = None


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
    fit_stream: ClassVar[str] = ""
    """The named random stream its fit draws from, ``("calibrate", fit_stream)``; "" = its own ``name``
    (``metac_keep`` draws ``metac``'s, so both get the same threshold and temperature)."""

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

    # ------------------------------------------------------------------ helpers
    def take(self, outputs: VoxelOutputs, index: torch.Tensor) -> VoxelBatch:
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

    def check_outputs(self, outputs: VoxelOutputs) -> None:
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
