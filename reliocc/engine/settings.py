"""Training and evaluation settings (``params.train``, ``params.evaluate``): frozen dataclasses, torch-free."""

from __future__ import annotations

from dataclasses import dataclass, field

from reliocc.errors import ConfigError
from reliocc.losses.weights import OccupancyLossWeights


@dataclass(frozen=True, slots=True, kw_only=True)
class ExtraSeeds:
    """``train.extra_seeds``: more training seeds for a few online models (the paper's claim compares baseline
    and ReliOcc: they get ``seeds`` on top of ``train.seeds``, the other models keep ``train.seeds``)."""

    models: tuple[str, ...] = ()
    seeds: tuple[int, ...] = ()

    def __post_init__(self) -> None:
        if len(set(self.seeds)) != len(self.seeds) or any(k < 0 for k in self.seeds):
            raise ConfigError(f"train.extra_seeds.seeds must be distinct integers >= 0, got {list(self.seeds)!r}")
        if len(set(self.models)) != len(self.models):
            raise ConfigError(f"train.extra_seeds.models lists a model twice: {list(self.models)!r}")


@dataclass(frozen=True, slots=True, kw_only=True)
class TrainSettings:
    """Optimisation of an online model (the seed of one run is passed beside it).

    Attributes:
        seeds: the training seeds of the benchmark: every online model is trained once per seed
            (a matrix axis of the train, calibrate and evaluate stages); a single run takes one.
        epochs: passes over the train split.
        lr: AdamW peak learning rate; cosine decay to ``lr * final_lr_ratio`` over all steps.
        final_lr_ratio: see ``lr``.
        weight_decay: AdamW decoupled weight decay.
        batch_size: samples per step and per rank.
        grad_clip: max global gradient norm (0 = off).
        workers: DataLoader worker processes (results do not depend on it).
        threads: torch CPU threads.
        cache_samples: keep decoded samples in memory after their first load.
        occupancy_loss: weights of L_occ's terms.
        val_every: evaluate the val split after every this many epochs for the training log's
            ``val_*`` columns (0 = never); it never feeds back into training.
        extra_seeds: more seeds for some models (default none); :meth:`seeds_of` gives a model's seeds.
    """

    seeds: tuple[int, ...]
    epochs: int
    lr: float
    final_lr_ratio: float
    weight_decay: float
    batch_size: int
    grad_clip: float
    workers: int
    threads: int
    cache_samples: bool
    occupancy_loss: OccupancyLossWeights
    val_every: int
    extra_seeds: ExtraSeeds = field(default_factory=ExtraSeeds)

    def __post_init__(self) -> None:
        if not self.seeds or len(set(self.seeds)) != len(self.seeds) or min(self.seeds) < 0:
            raise ConfigError(f"train.seeds must be distinct integers >= 0, at least one, got {list(self.seeds)!r}")
        if set(self.extra_seeds.seeds) & set(self.seeds):
            raise ConfigError(f"train.extra_seeds.seeds {sorted(set(self.extra_seeds.seeds) & set(self.seeds))} are "
                              "already in train.seeds")
        for key in ("epochs", "batch_size", "threads"):
            if getattr(self, key) < 1:
                raise ConfigError(f"train.{key} must be >= 1, got {getattr(self, key)!r}")
        if not self.lr > 0:
            raise ConfigError(f"train.lr must be > 0, got {self.lr!r}")
        for key in ("weight_decay", "grad_clip", "workers", "val_every"):
            if getattr(self, key) < 0:
                raise ConfigError(f"train.{key} must be >= 0, got {getattr(self, key)!r}")
        if not 0 <= self.final_lr_ratio <= 1:
            raise ConfigError(f"train.final_lr_ratio must be in [0, 1], got {self.final_lr_ratio!r}")

    def seeds_of(self, model: str) -> tuple[int, ...]:
        """The training seeds of ``model``: ``seeds``, plus ``extra_seeds.seeds`` for its models, sorted."""
        extra = self.extra_seeds.seeds if model in self.extra_seeds.models else ()
        return tuple(sorted((*self.seeds, *extra)))


@dataclass(frozen=True, slots=True, kw_only=True)
class EvaluationSettings:
    """How a split is evaluated.

    Attributes:
        batch_size: scans per forward pass.
        workers: DataLoader worker processes (results do not depend on it).
        ece_bins, prr_bins: metric bins (``evaluate.metrics``).
        save_samples: scans per head kept for the figures (0 = none), ``spread_samples`` over the streets.
        seed: master seed of the MC-dropout test masks.
        state_prr_bins: PRR bins of the per-scan states kept for the bootstrap (0 = no states).
        street_frames: a sequence is split into streets of this many frames (0 = one per sequence).
    """

    batch_size: int
    workers: int
    ece_bins: int
    prr_bins: int
    save_samples: int
    seed: int
    state_prr_bins: int = 0
    street_frames: int = 0


EXTERNAL_PLACEHOLDERS = ("dataset", "predictions", "condition", "sequences", "grid")
"""What an external model's command template may name (``reliocc.engine.external.command_line``)."""
