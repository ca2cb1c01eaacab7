"""The fitting loop every offline calibrator shares: AdamW over random mini-batches of voxels.

Shuffles and noise are drawn from the caller's ``torch.Generator``, so the same generator seed
and data give the same parameters; no global RNG is touched. The network (and its completion
head) stay frozen.
"""

from __future__ import annotations

import contextlib
import math
import time
from collections.abc import Iterator, Mapping
from dataclasses import asdict, dataclass, field

import torch
from torch import nn

from reliocc.calibration.protocol import Calibrator
from reliocc.errors import ConfigError
from reliocc.models.outputs import VoxelOutputs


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
    """Per ``log_every`` steps: ``step``, ``epoch`` (passes so far, fractional), the mean loss terms."""
    info: dict[str, float] = field(default_factory=dict)

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)


def fit_calibrator(
    calibrator: Calibrator,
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
    """Fit ``calibrator`` on frozen outputs with AdamW: ``epochs`` passes over shuffled batches of ``batch_size`` voxels,
    stopping early after ``max_steps`` optimiser steps when given.

    The network (and ``head``) stay frozen; only this module's parameters change, starting
    from their configured initial values (a second fit starts afresh). Initial draws,
    shuffles and noise come from ``generator`` (drawn on its device), so the same seed gives
    the same parameters. The module moves to the device of ``outputs.logits``. With
    ``log_every``, ``FitReport.curve`` holds the mean loss terms of every ``log_every`` steps.
    """
    calibrator.check_outputs(outputs)
    if calibrator.needs_head and head is None:
        raise ConfigError(f"{calibrator.name}: fit needs the frozen completion head (head=None given)")
    if (epochs < 0 or batch_size < 1 or not (lr > 0 and math.isfinite(lr)) or weight_decay < 0
            or (max_steps is not None and max_steps < 0) or (log_every is not None and log_every < 1)):
        raise ConfigError(
            f"{calibrator.name}: expected epochs >= 0, batch_size >= 1, lr > 0, weight_decay >= 0, max_steps >= 0, "
            f"log_every >= 1; got epochs={epochs}, batch_size={batch_size}, lr={lr}, "
            f"weight_decay={weight_decay}, max_steps={max_steps}, log_every={log_every}"
        )
    limit = math.inf if max_steps is None else max_steps
    device = outputs.logits.device
    calibrator.to(device)
    start = time.perf_counter()
    with torch.no_grad():
        calibrator.reset_parameters(generator)
        selected, info = calibrator.prepare(outputs, generator=generator)
    count = len(outputs) if selected is None else int(selected.numel())
    params = [p for p in calibrator.parameters() if p.requires_grad]
    optimiser = _adamw(params, lr=lr, weight_decay=weight_decay) if params else None
    weights = calibrator.loss_weights()
    epoch_losses: list[dict[str, float]] = []
    curve: list[dict[str, float]] = []
    steps = visits = 0
    window = _Means()
    calibrator.train()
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
                batch = calibrator.take(outputs, order[lo : lo + batch_size].to(device))
                terms = calibrator.loss_terms(batch, head=head, generator=generator)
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
                        curve.append(window.row(step=steps, epoch=visits / count))
                        window = _Means()
            epoch_losses.append(epoch.means())
    if window.weight:
        curve.append(window.row(step=steps, epoch=visits / count))
    calibrator.eval()
    with torch.no_grad():
        info = {**info, **calibrator.fit_info()}
    return FitReport(
        method=calibrator.name, voxels=count, epochs=len(epoch_losses), steps=steps, batch_size=batch_size, lr=lr,
        wall_time_s=time.perf_counter() - start, epoch_losses=epoch_losses, curve=curve, info=info,
    )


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
