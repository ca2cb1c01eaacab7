"""``OccupancyMetrics``: the streaming accumulator of every occupancy metric over a split.

Only sum-only tallies are kept (``reliocc.metrics.statistics.Tallies``), so the memory does not
grow with voxels or scans, accumulators of disjoint data ``merge`` by addition, and
``all_reduce`` sums them across processes. ``compute`` turns them into the result dict of
``docs/architecture.md`` (see ``reliocc.metrics.results``).

Example:
    >>> import torch
    >>> metrics = OccupancyMetrics(num_classes=3, prr_bins=100)
    >>> probs = torch.tensor([0.7, 0.2, 0.1]).view(1, 3, 1, 1, 1).expand(1, 3, 2, 1, 1).contiguous()
    >>> metrics.update(probs, torch.tensor([0, 1]).view(1, 2, 1, 1))
    >>> metrics.compute()["num_voxels"]
    2
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import torch

from reliocc.classes import CLASS_NAMES, NUM_CLASSES
from reliocc.errors import ConfigError, MetricInputError
from reliocc.metrics import results, validation
from reliocc.metrics.binning import check_bin_counts
from reliocc.metrics.definitions import CURVE_POINTS, DEFINITIONS_VERSION, PROBABILITY_SUM_TOLERANCE
from reliocc.metrics.statistics import CHUNK_VOXELS, Tallies, tally_batch

_CONFIG_KEYS = ("num_classes", "ece_bins", "prr_bins", "definitions_version")


class OccupancyMetrics:
    """Sum-only accumulator of every occupancy metric (geometric and semantic).

    Args:
        num_classes: C = S + 1, class 0 = empty; labels 255 are ignored.
        ece_bins: equal-width ECE bins over [0, 1], (lo, hi] edges.
        prr_bins: fine confidence-histogram bins for PRR (1e4 keeps it within 1e-4 of the exact sort).
        class_names: names of the C classes (default: the SemanticKITTI names when C = 20).
        tolerance: accepted |sum_c p_c - 1| per voxel.
        curve_points: rejected fractions at which the rejection curves are reported.
        chunk_voxels: voxels processed at once (bounds temporary memory).
    """

    def __init__(
        self,
        num_classes: int = NUM_CLASSES,
        ece_bins: int = 15,
        prr_bins: int = 10000,
        *,
        class_names: Sequence[str] | None = None,
        tolerance: float = PROBABILITY_SUM_TOLERANCE,
        curve_points: int = CURVE_POINTS,
        chunk_voxels: int = CHUNK_VOXELS,
    ) -> None:
        if not isinstance(num_classes, int) or not 2 <= num_classes <= 255:
            raise ConfigError(f"num_classes must be an integer in 2..255; got {num_classes!r}")
        check_bin_counts(ece_bins, prr_bins)
        if class_names is None:
            class_names = CLASS_NAMES if num_classes == NUM_CLASSES else [f"class_{i}" for i in range(num_classes)]
        if len(class_names) != num_classes:
            raise ConfigError(f"class_names has {len(class_names)} names; expected {num_classes}")
        if curve_points < 2 or chunk_voxels < 1 or not tolerance > 0:
            raise ConfigError(
                f"curve_points >= 2, chunk_voxels >= 1 and tolerance > 0 expected; got "
                f"{curve_points}, {chunk_voxels}, {tolerance}"
            )
        self.num_classes = num_classes
        self.ece_bins = ece_bins
        self.prr_bins = prr_bins
        self.class_names = tuple(class_names)
        self.tolerance = float(tolerance)
        self.curve_points = curve_points
        self.chunk_voxels = chunk_voxels
        self.reset()

    # ----------------------------------------------------------------------------------- state
    def reset(self) -> None:
        """Forget everything seen so far."""
        self._tallies = Tallies.zeros(self.num_classes, self.ece_bins, self.prr_bins)

    @property
    def num_voxels(self) -> int:
        """Valid voxels seen so far."""
        return int(self._tallies.confusion.sum())

    def _config(self) -> dict[str, Any]:
        return {
            "num_classes": self.num_classes,
            "ece_bins": self.ece_bins,
            "prr_bins": self.prr_bins,
            "definitions_version": DEFINITIONS_VERSION,
        }

    def _check_compatible(self, config: Mapping[str, Any], what: str) -> None:
        mine = self._config()
        diff = [f"{k}={config.get(k)!r} (expected {mine[k]!r})" for k in _CONFIG_KEYS if config.get(k) != mine[k]]
        if diff:
            raise ConfigError(f"{what} does not match this accumulator: {', '.join(diff)}")

    def state_dict(self) -> dict[str, Any]:
        """The configuration and every tally (CPU tensor copies), for saving or sending."""
        state: dict[str, Any] = self._config()
        state.update({name: t.detach().cpu().clone() for name, t in self._tallies.tensors().items()})
        return state

    def load_state_dict(self, state: Mapping[str, Any]) -> None:
        """Replace the tallies by those of ``state`` (from ``state_dict``), checking the configuration."""
        self._check_compatible(state, "state_dict")
        template = Tallies.zeros(self.num_classes, self.ece_bins, self.prr_bins, device=self._tallies.device)
        loaded = {}
        for name, ref in template.tensors().items():
            if name not in state:
                raise ConfigError(f"state_dict lacks {name!r}")
            value = torch.as_tensor(state[name])
            if tuple(value.shape) != tuple(ref.shape):
                raise ConfigError(f"state_dict {name!r} has shape {tuple(value.shape)}; expected {tuple(ref.shape)}")
            loaded[name] = value.to(dtype=ref.dtype, device=ref.device).clone()
        self._tallies = Tallies(**loaded)

    def merge(self, other: OccupancyMetrics) -> OccupancyMetrics:
        """Add the tallies of ``other`` (disjoint data) to these; returns self."""
        if not isinstance(other, OccupancyMetrics):
            raise ConfigError(f"can only merge an OccupancyMetrics; got {type(other).__name__}")
        self._check_compatible(other._config(), "merged accumulator")
        mixed = bool(self._tallies.scans_with_uncertainty + other._tallies.scans_with_uncertainty) and bool(
            self._tallies.scans_without_uncertainty + other._tallies.scans_without_uncertainty
        )
        if mixed:
            raise MetricInputError(
                "cannot merge: one accumulator saw an uncertainty and the other did not"
            )
        self._tallies.add_(other._tallies)
        return self

    def all_reduce(self, group: Any = None) -> OccupancyMetrics:
        """Sum every tally over the processes of ``group`` (torch.distributed), when initialised; returns self.

        Call it on every rank. Without an initialised process group it does nothing.
        """
        import torch.distributed as dist

        if not (dist.is_available() and dist.is_initialized()):
            return self
        device = self._tallies.device
        if dist.get_backend(group) == "nccl" and device.type != "cuda":
            device = torch.device("cuda", torch.cuda.current_device())
        tallies = self._tallies.to(device)
        for t in tallies.tensors().values():
            dist.all_reduce(t, op=dist.ReduceOp.SUM, group=group)
        self._tallies = tallies.to(self._tallies.device)
        return self

    # ---------------------------------------------------------------------------------- update
    def update(
        self,
        probs: torch.Tensor,
        labels: torch.Tensor,
        uncertainty: torch.Tensor | None = None,
        *,
        voxel_range: torch.Tensor | None = None,
    ) -> None:
        """Add one batch.

        Args:
            probs: (B, C, X, Y, Z) class probabilities (float16/32/64), summing to 1 over C.
            labels: (B, X, Y, Z) integer ids 0..C-1, 255 = ignore, on probs' device.
            uncertainty: optional (B, X, Y, Z) or (B, 1, X, Y, Z) per-voxel sigma > 0; PRR is then
                also computed ranked by it (confidence 1 / (1 + sigma)). Give it in every update or in none.
            voxel_range: optional distance in metres of each voxel from the sensor, (X, Y, Z) shared
                by the batch or (B, X, Y, Z), on probs' device: it gives ``ece_by_range_*``, which
                are undefined while any valid voxel came without it.

        Raises:
            MetricInputError: NaN/inf, negative or unnormalised probabilities, labels outside
                0..C-1 and 255, bad uncertainty or range, shape or device mismatches. Nothing is added then.
        """
        tallies = self._tallies
        given = uncertainty is not None
        if (given and int(tallies.scans_without_uncertainty)) or (not given and int(tallies.scans_with_uncertainty)):
            raise MetricInputError(
                "uncertainty must be given in every update or in none (this accumulator already saw "
                f"updates {'without' if given else 'with'} it)"
            )
        if isinstance(probs, torch.Tensor) and tallies.device != probs.device:
            self._tallies = tallies = tallies.to(probs.device)
        tally_batch(probs, labels, uncertainty, tallies, tolerance=self.tolerance, chunk_voxels=self.chunk_voxels,
                    voxel_range=voxel_range)

    def update_logits(
        self,
        logits: torch.Tensor,
        labels: torch.Tensor,
        uncertainty: torch.Tensor | None = None,
        *,
        voxel_range: torch.Tensor | None = None,
    ) -> None:
        """``update`` after a softmax over dim 1 of (B, C, X, Y, Z) logits (NaN/inf logits rejected)."""
        self.update(validation.probabilities_from_logits(logits, dim=1), labels, uncertainty, voxel_range=voxel_range)

    # --------------------------------------------------------------------------------- compute
    def compute(self) -> dict[str, Any]:
        """Every metric as fractions, with reliability bins, rejection curves and ``undefined`` reasons."""
        return results.summarise(
            results.as_arrays(self._tallies.tensors()),
            class_names=self.class_names,
            ece_bins=self.ece_bins,
            prr_bins=self.prr_bins,
            curve_points=self.curve_points,
            tolerance=self.tolerance,
        )
