"""What every online method is: frozen settings from params, and hooks the network and the objective call.

``method`` (a ``Literal`` in each subclass) is the params key that selects the class. The hooks'
defaults are the plain network: no sigma head, no dropout, one test pass, no extra loss term.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, ClassVar

import torch

from reliocc.errors import ConfigError

LossTerm = tuple[str, float, torch.Tensor]
"""(term name, its weight in the total, its value): the objective adds ``weight * value`` in order."""


def positive(where: str, **values: float) -> None:
    for key, value in values.items():
        if not value > 0:
            raise ConfigError(f"{where}.{key} must be > 0, got {value!r}")


def non_negative(where: str, **values: float) -> None:
    for key, value in values.items():
        if not value >= 0:
            raise ConfigError(f"{where}.{key} must be >= 0, got {value!r}")


@dataclass(frozen=True, kw_only=True)
class Method:
    """Base of the online methods: what is trained beside L_occ.

    Class attributes:
        has_sigma: the network has a sigma head on v (its uncertainty is then reported).
        test_time_keys: settings that change evaluation only (not the trained weights): checkpoint
            checks ignore them.
        references: True for the fitted reference predictors (``reliocc.methods.references``).
        sensor: what the network reads: ``camera`` (images and stereo depth, ``reliocc.models.occnet``) or
            ``lidar`` (the scan's voxelised occupancy, ``reliocc.models.lidar``).
    """

    has_sigma: ClassVar[bool] = False
    sensor: ClassVar[str] = "camera"
    test_time_keys: ClassVar[tuple[str, ...]] = ()
    reference: ClassVar[bool] = False

    def to_dict(self) -> dict[str, Any]:
        return asdict(self)

    def training_dict(self) -> dict[str, Any]:
        return {k: v for k, v in self.to_dict().items() if k not in self.test_time_keys}

    def sigma_head(self, feature_dim: int) -> dict[str, int] | None:
        """Keyword arguments of the ``SigmaHead`` on v (``hidden``, ``out_dim``), or None for no head."""
        return None

    @property
    def dropout_rate(self) -> float:
        """MC-dropout rate of the network (0: none)."""
        return 0.0

    @property
    def test_passes(self) -> int:
        """Stochastic passes averaged at test time (1: one deterministic pass)."""
        return 1

    def loss_terms(self) -> tuple[str, ...]:
        """Names of the terms :meth:`losses` returns, in log order (L_occ's come first, from the objective)."""
        return ()

    def losses(self, *, logits: torch.Tensor, labels: torch.Tensor, features: torch.Tensor, sigma: torch.Tensor,
               head: torch.nn.Module, class_weights: torch.Tensor | None, generator: torch.Generator) -> list[LossTerm]:
        """The extra terms on the batch's valid voxels: logits (N, C), labels (N,), features v (N, D),
        sigma (N, 1) or (N, D) from the sigma head (only called when ``has_sigma``), the completion head."""
        return []
