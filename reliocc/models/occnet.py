"""The camera occupancy network: image encoder -> voxel lifting -> BEV-with-height head -> z = W v + b.

    images (B, T, 3, H, W) --ImageEncoder (shared over frames)--> (B, T, F, H/4, W/4)
      --project voxel centres into every frame, sample, pool over frames, + position--> (B, Cl, N)
      --per-voxel MLP--> u (B, Cv, N) --stack heights--> (B, Cv*Z, X, Y)
      --BevNet (2D, three resolutions)--> (B, Cc*Z, X, Y) --split heights--> c (B, Cc, N)
      --v = [ReLU(W_f [u; c] + b_f) ; location log-prior]--> v (B, D, N) --head--> z (B, C, N)

N = X * Y * Z voxels in C order (z fastest), like the label files, so (B, C, N) tensors are
(B, C, X, Y, Z) by a view. Per-voxel layers are ``nn.Linear`` modules applied over the channel
dim (:func:`pointwise`), so ``model.head`` maps (M, D) features to (M, C) logits for the losses
and calibrators exactly as it does inside the network.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Protocol

import torch
import torch.nn.functional as F
from torch import nn

from reliocc.data.grid import VoxelGrid
from reliocc.errors import ConfigError
from reliocc.methods.base import Method
from reliocc.models.config import Architecture
from reliocc.models.bev import BevNet
from reliocc.models.encoder import ImageEncoder
from reliocc.models.initialisation import init_parameters
from reliocc.models.geometry import GEOMETRY_CHANNELS, point_density, ray_evidence, signed_distances, surface_weights
from reliocc.models.lifting import (
    combine_pooled,
    fused_channels,
    pool_frames,
    pool_weighted,
    positional_encoding,
    project_points,
    sample_features,
)
from reliocc.models.outputs import OccOutput
from reliocc.models.uncertainty import SigmaHead, generator_dropout

POSITION_CHANNELS = 4
HEAD_INIT_SCALE = 0.1
"""With ``location_prior`` the head's weights on the learned channels start scaled by this and
its weights on the prior channels start as the identity: the untrained network is the prior."""


class CameraInputs(Protocol):
    """What the network reads from a ``reliocc.data.dataset.Batch``."""

    images: torch.Tensor  # (B, T, 3, H, W) float32 in [0, 1], current frame last
    intrinsics: torch.Tensor  # (B, 3, 3) pixels of the resized image
    velo_to_cam: torch.Tensor  # (B, T, 4, 4) current velodyne -> camera of frame t
    stereo: torch.Tensor | None  # (B, T, H, W) metres along the ray, inf = no depth (``geometry`` models)
    # Optional, from ``OccupancyNet.stereo_evidence`` of an earlier pass (used when evidence_key matches):
    # evidence (B, GEOMETRY_CHANNELS, N), evidence_weights (B, T, N) or None, evidence_key str or None.


def channel_matmul(weight: torch.Tensor, x: torch.Tensor) -> torch.Tensor:
    """(Cout, Cin) @ (B, Cin, N) -> (B, Cout, N) as one bmm (``torch.matmul`` would copy x^T)."""
    return torch.bmm(weight.expand(x.shape[0], -1, -1), x)


def pointwise(layer: nn.Linear, x: torch.Tensor) -> torch.Tensor:
    """Apply a linear layer over the channel dim: (B, Cin, N) -> (B, Cout, N)."""
    out = channel_matmul(layer.weight, x)
    return out if layer.bias is None else out + layer.bias[:, None]


@dataclass(frozen=True, slots=True)
class VoxelContext:
    """The deterministic part of a forward pass (computed once for K MC-dropout passes).

    v = ReLU(W_u u + W_c c + b_f) with [W_u | W_c] = ``fuse.weight``; the dropout layers act on
    c and on v, so ``W_u u + b_f`` is computed once.

    Attributes:
        base: (B, D, N) = W_u u + b_f, the lifted features' share of v before the ReLU.
        columns: (B, Cc, N) per-voxel features c from the BEV network.
        prior: (B, C, N) the location prior's channels of v, or None.
    """

    base: torch.Tensor
    columns: torch.Tensor
    prior: torch.Tensor | None = None


class OccupancyNet(nn.Module):
    """Camera semantic occupancy network with an optional uncertainty head and MC dropout.

    Attributes:
        head: the completion head ``nn.Linear(D, C)``: z = W v + b, shared by the losses and the
            calibrators (call it on (M, D) features).
        uncertainty: ``SigmaHead`` on v for ReliOcc, HAU (scalar) and DUL (per dimension), else None.
        dropout: MC-dropout rate (0 = none), applied to the BEV output and to v.
    """

    def __init__(self, name: str, architecture: Architecture, grid: VoxelGrid, num_classes: int, method: Method) -> None:
        super().__init__()
        if num_classes < 2:
            raise ConfigError(f"num_classes must be >= 2, got {num_classes}")
        self.name = name
        self.architecture = architecture
        self.grid = grid
        self.num_classes = num_classes
        self.method = method
        a = architecture
        z = grid.shape[2]
        centres = torch.from_numpy(grid.centres().reshape(-1, 3))
        self.register_buffer("centres", centres, persistent=False)
        self.register_buffer("position", positional_encoding(centres, grid.origin, grid.extent), persistent=False)
        self.encoder = ImageEncoder(a.encoder_channels, a.image_features, groups=a.norm_groups)
        geometry = GEOMETRY_CHANNELS if a.geometry else 0
        self.lift1 = nn.Linear(fused_channels(a.image_features, a.fusion) + geometry + POSITION_CHANNELS, a.voxel_channels)
        self.lift2 = nn.Linear(a.voxel_channels, a.voxel_channels)
        self.bev = BevNet(z * a.voxel_channels, a.bev_channels, a.bev_blocks, z * a.column_channels, groups=a.norm_groups)
        self.fuse = nn.Linear(a.voxel_channels + a.column_channels, a.feature_dim)
        self.prior_channels = num_classes if a.location_prior else 0
        self.feature_dim = a.feature_dim + self.prior_channels
        """D, the channels of v: the learned ones, then the location prior's."""
        uniform = torch.full((self.prior_channels, grid.num_voxels), -math.log(num_classes))
        self.register_buffer("location_log_prior", uniform)
        self.head = nn.Linear(self.feature_dim, num_classes)
        head = method.sigma_head(self.feature_dim)
        self.uncertainty: SigmaHead | None = None if head is None else SigmaHead(self.feature_dim, **head)
        self.dropout = method.dropout_rate

    def initialise(self, generator: torch.Generator) -> None:
        """Draw every weight from ``generator``; with the location prior, start the head as the prior."""
        init_parameters(self, generator)
        if self.prior_channels:
            with torch.no_grad():
                learned = self.architecture.feature_dim
                self.head.weight[:, :learned].mul_(HEAD_INIT_SCALE)
                self.head.weight[:, learned:].copy_(torch.eye(self.num_classes))
                self.head.bias.zero_()

    def set_location_prior(self, log_prior: torch.Tensor) -> None:
        """Set the (C, X, Y, Z) per-voxel class log-frequencies of the training split (``location_prior``)."""
        if not self.prior_channels:
            raise ConfigError(f"model {self.name!r} has no location prior (models.architecture.location_prior is false)")
        expected = (self.num_classes, *self.grid.shape)
        if tuple(log_prior.shape) != expected or not bool(torch.isfinite(log_prior).all()):
            raise ConfigError(f"location prior must be finite with shape {expected}, got {tuple(log_prior.shape)}")
        self.location_log_prior.copy_(log_prior.reshape(self.num_classes, -1))

    # ------------------------------------------------------------------ pieces
    def _check(self, inputs: CameraInputs) -> None:
        images = inputs.images
        if images.ndim != 5 or images.shape[2] != 3:
            raise ConfigError(f"images must be (B, T, 3, H, W), got {tuple(images.shape)}")
        b, t = images.shape[:2]
        if tuple(inputs.velo_to_cam.shape) != (b, t, 4, 4) or tuple(inputs.intrinsics.shape) != (b, 3, 3):
            raise ConfigError(
                f"expected intrinsics (B, 3, 3) and velo_to_cam (B, T, 4, 4) for images {tuple(images.shape)}, "
                f"got {tuple(inputs.intrinsics.shape)} and {tuple(inputs.velo_to_cam.shape)}"
            )
        if self.architecture.geometry:
            stereo = getattr(inputs, "stereo", None)
            if stereo is None or tuple(stereo.shape) != (b, t, *images.shape[-2:]):
                raise ConfigError(
                    f"model {self.name!r} lifts stereo geometry: batches need stereo depth (B, T, H, W) = "
                    f"{(b, t, *images.shape[-2:])}, got {None if stereo is None else tuple(stereo.shape)} "
                    "(give the dataset its stereo_root: `reliocc stereo dataset` writes it)"
                )

    @property
    def evidence_key(self) -> str:
        """What the stereo evidence depends on besides the inputs: grid, visibility and fusion settings."""
        a = self.architecture
        return f"grid={self.grid.shape}@{self.grid.voxel_size}{tuple(self.grid.origin)} min_depth={a.min_depth_m} fusion={a.fusion}"

    @torch.no_grad()
    def stereo_evidence(self, inputs: CameraInputs) -> tuple[torch.Tensor, torch.Tensor | None]:
        """The stereo geometry channels (B, GEOMETRY_CHANNELS, N) and the per-frame fusion weights
        (B, T, N) (None unless ``fusion: surface``): measured evidence, nothing to learn, so a caller
        may compute it once per sample and pass it back as ``inputs.evidence`` (``evidence_key``)."""
        if getattr(inputs, "evidence", None) is not None and getattr(inputs, "evidence_key", None) == self.evidence_key:
            return inputs.evidence, getattr(inputs, "evidence_weights", None)
        self._check(inputs)
        h, w = inputs.images.shape[-2:]
        grid, visible, _ = project_points(self.centres, inputs.intrinsics, inputs.velo_to_cam, (w, h), self.architecture.min_depth_m)
        s, observed = signed_distances(self.centres, inputs.velo_to_cam, grid, visible, inputs.stereo, self.grid.voxel_size)
        channels = torch.cat([ray_evidence(s, observed),
                              point_density(inputs.stereo, inputs.intrinsics, inputs.velo_to_cam, self.grid)], dim=1)
        return channels, surface_weights(s, observed) if self.architecture.fusion == "surface" else None

    def lift(self, inputs: CameraInputs) -> torch.Tensor:
        """Image features pooled over frames at every voxel, the stereo geometry evidence (with
        ``geometry``) and the voxel's position: (B, Cl, N)."""
        self._check(inputs)
        images = inputs.images
        b, t, _, h, w = images.shape
        a = self.architecture
        grid, visible, _ = project_points(self.centres, inputs.intrinsics, inputs.velo_to_cam, (w, h), a.min_depth_m)
        split = 0 if a.history_grad else t - 1
        n = grid.shape[2]
        parts = []
        weights = None
        if a.geometry:
            evidence, weights = self.stereo_evidence(inputs)
            parts = [evidence]

        def pooled(frames: slice, count: int) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
            fmap = self.encoder(images[:, frames].reshape(b * count, 3, h, w))
            samples = sample_features(fmap, grid[:, frames].reshape(b * count, n, 2)).reshape(b, count, -1, n)
            return pool_frames(samples) if weights is None else pool_weighted(samples, weights[:, frames])

        total, peak, squares = pooled(slice(split, t), t - split)
        if split > 0:  # previous frames: the same encoder, without gradient
            with torch.no_grad():
                past_total, past_peak, past_squares = pooled(slice(0, split), split)
            total, squares = total + past_total, squares + past_squares
            peak = torch.maximum(peak, past_peak)
        fused = combine_pooled(total, peak, squares, visible.sum(dim=1), t, a.fusion)
        return torch.cat([fused, *parts, self.position.expand(b, -1, -1)], dim=1)

    def encode(self, inputs: CameraInputs) -> VoxelContext:
        """Encoder, lifting and BEV network: everything before the MC-dropout layers."""
        voxel = F.relu(pointwise(self.lift2, F.relu(pointwise(self.lift1, self.lift(inputs)))))  # u (B, Cv, N)
        b, cv = voxel.shape[:2]
        x, y, z = self.grid.shape
        bev_in = voxel.reshape(b, cv, x, y, z).permute(0, 1, 4, 2, 3).reshape(b, cv * z, x, y)
        columns = self.bev(bev_in).reshape(b, -1, z, x, y).permute(0, 1, 3, 4, 2).reshape(b, -1, x * y * z)
        base = channel_matmul(self.fuse.weight[:, :cv], voxel) + self.fuse.bias[:, None]
        prior = self.location_log_prior.expand(b, -1, -1) if self.prior_channels else None
        return VoxelContext(base=base, columns=columns, prior=prior)

    def decode(self, context: VoxelContext, *, stochastic: bool, generator: torch.Generator | None) -> tuple[torch.Tensor, torch.Tensor]:
        """Voxel features v (B, D, N) and logits z (B, C, N); dropout on c and on v's learned
        channels only when ``stochastic`` (the location prior is never dropped)."""
        p = self.dropout if stochastic else 0.0
        columns = generator_dropout(context.columns, p, generator)
        cv = self.fuse.in_features - columns.shape[1]
        learned = F.relu(context.base + channel_matmul(self.fuse.weight[:, cv:], columns))
        dropped = generator_dropout(learned, p, generator)
        if context.prior is not None:
            learned, dropped = torch.cat([learned, context.prior], dim=1), torch.cat([dropped, context.prior], dim=1)
        return learned, pointwise(self.head, dropped)

    def sigma_of(self, features: torch.Tensor) -> torch.Tensor | None:
        """Per-voxel scalar uncertainty (B, 1, N) from (B, D, N) features (DUL: mean over dims)."""
        if self.uncertainty is None:
            return None
        sigma = self.uncertainty(features.transpose(1, 2))  # (B, N, 1 or D)
        return sigma.mean(dim=-1, keepdim=True).transpose(1, 2)

    def to_grid(self, per_voxel: torch.Tensor) -> torch.Tensor:
        """(B, C, N) -> (B, C, X, Y, Z) view."""
        return per_voxel.reshape(*per_voxel.shape[:2], *self.grid.shape)

    # ------------------------------------------------------------------ passes
    def forward(
        self,
        inputs: CameraInputs,
        *,
        generator: torch.Generator | None = None,
        sample: bool = False,
        with_sigma: bool = True,
    ) -> OccOutput:
        """One pass. Dropout (MC-dropout models only) is active in training mode or when ``sample``,
        with masks from ``generator``; ``with_sigma=False`` skips the uncertainty head."""
        stochastic = self.dropout > 0 and (self.training or sample)
        context = self.encode(inputs)
        features, logits = self.decode(context, stochastic=stochastic, generator=generator)
        sigma = self.sigma_of(features) if with_sigma else None
        return OccOutput(
            logits=self.to_grid(logits),
            features=self.to_grid(features),
            sigma=None if sigma is None else self.to_grid(sigma),
        )

    @torch.no_grad()
    def mc_probabilities(
        self,
        inputs: CameraInputs,
        *,
        samples: int,
        generator: torch.Generator,
        voxels: torch.Tensor | None = None,
    ) -> torch.Tensor:
        """MC dropout: the mean softmax of ``samples`` stochastic passes, (B, C, X, Y, Z).

        The encoder, lifting and BEV network run once; only the dropout layers and what follows
        them run ``samples`` times, and the softmax is summed in place (never K outputs stored).

        Args:
            voxels: optional (B, X, Y, Z) bool: run the K passes at these voxels only (e.g. the
                valid ones, the only ones metrics read); the others get the dropout-free softmax.
        """
        if self.dropout <= 0:
            raise ConfigError(f"model {self.name!r} has no dropout: mc_samples > 1 needs an MC-dropout model")
        if samples < 1:
            raise ConfigError(f"mc samples must be >= 1, got {samples}")
        context = self.encode(inputs)
        full: torch.Tensor | None = None
        if voxels is not None:
            b, d, n = context.base.shape
            if tuple(voxels.shape) != (b, *self.grid.shape):
                raise ConfigError(f"voxels mask must be (B, X, Y, Z) = {(b, *self.grid.shape)}, got {tuple(voxels.shape)}")
            mask = voxels.reshape(-1)
            _, logits = self.decode(context, stochastic=False, generator=None)
            full = torch.softmax(logits, dim=1)

            def subset(x: torch.Tensor | None) -> torch.Tensor | None:
                return None if x is None else x.transpose(0, 1).reshape(x.shape[1], b * n)[:, mask][None]

            context = VoxelContext(base=subset(context.base), columns=subset(context.columns), prior=subset(context.prior))
        total: torch.Tensor | None = None
        for _ in range(samples):
            _, logits = self.decode(context, stochastic=True, generator=generator)
            probs = torch.softmax(logits, dim=1)
            total = probs if total is None else total.add_(probs)
        assert total is not None
        total.div_(samples)
        if full is None:
            return self.to_grid(total)
        b, c, n = full.shape
        flat = full.transpose(0, 1).reshape(c, b * n)
        flat[:, mask] = total[0]
        return self.to_grid(flat.reshape(c, b, n).transpose(0, 1))
