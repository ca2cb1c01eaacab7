"""ReliOcc on a network that is not ours: train it with L_au + L_ru, calibrate it offline, score it.

``OtherNet`` below has its own layers and its own voxel layout (channel-first volumes ordered (Z, Y, X),
as several codebases store them), a 1x1x1 ``Conv3d`` completion head, and lifts image features onto the
voxels by projecting their centres into the camera. It uses ReliOcc only through ``reliocc.api``:

1. train for ``--steps`` steps on the train split with cross entropy + 4 L_au + 6 L_ru (the paper's alpha,
   beta) and a sigma head on its voxel features;
2. freeze it, collect its logits and features on the calib split, fit ReliOcc-Cal (1.5 L_au + 1.0 L_ru
   + 4.0 NLL) for ``--calib-steps`` steps;
3. score the val split with ``OccupancyMetrics``: its softmax (PRR also ranked by its sigma) and the
   calibrated probabilities; write the summary as JSON and, with ``--predictions``, the calibrated val
   predictions in the official format (``FFFFFF.label`` + ``FFFFFF.conf.npz``) at the label grid: the
   model grid's probabilities repeated over each 1:N block (VoxFormer likewise upsamples its 128x128x16
   output to 256x256x32), scored there too (``reliocc_cal_label_grid``).

    python examples/foreign_network.py --data data/dataset --out foreign_network.json [--steps 40]

The data comes through our loader (``reliocc.data.dataset.open_split``); your network would use its own.
Nothing draws from a global random generator: weights, noise and pairs come from named generators.
"""

from __future__ import annotations

import argparse
import json
import math
import time
from pathlib import Path

import torch
import torch.nn.functional as F
from torch import nn

from reliocc import api
from reliocc.data.dataset import collate_samples, open_split

SIGMA_HIDDEN = 8
"""Hidden units of the sigma head (the online ReliOcc model's ``sigma_hidden``)."""


class OtherNet(nn.Module):
    """A small camera SSC network of its own: 2D encoder -> projection of voxel centres -> 3D convs -> head.

    Volumes are (B, D, Z, Y, X). ``forward`` returns (logits (B, 20, Z, Y, X), features (B, D, Z, Y, X)).
    """

    def __init__(self, grid_shape: tuple[int, int, int], voxel_m: float, origin: tuple[float, float, float],
                 *, width: int = 16, features: int = 16) -> None:
        super().__init__()
        self.encoder = nn.Sequential(nn.Conv2d(3, width, 3, stride=2, padding=1), nn.ReLU(),
                                     nn.Conv2d(width, 2 * width, 3, stride=2, padding=1), nn.ReLU())
        self.lift = nn.Conv3d(2 * width + 3, features, 1)
        self.context = nn.Sequential(nn.Conv3d(features, features, 3, padding=1), nn.ReLU(),
                                     nn.Conv3d(features, features, 3, padding=1))
        self.head = nn.Conv3d(features, api.NUM_CLASSES, 1)
        x, y, z = (torch.arange(n, dtype=torch.float32) for n in grid_shape)
        centres = torch.stack(torch.meshgrid(z, y, x, indexing="ij")[::-1], dim=-1)  # (Z, Y, X, 3) as (x, y, z)
        centres = (centres + 0.5) * voxel_m + torch.tensor(origin)
        self.register_buffer("centres", centres, persistent=False)
        self.register_buffer("extent", torch.tensor([n * voxel_m for n in grid_shape]), persistent=False)

    def reset_parameters(self, generator: torch.Generator) -> None:
        """He-uniform weights and zero biases, drawn from ``generator`` (not the global RNG)."""
        for module in self.modules():
            if isinstance(module, (nn.Conv2d, nn.Conv3d)):
                bound = math.sqrt(6.0 / (module.weight[0].numel()))
                module.weight.data.copy_((torch.rand(module.weight.shape, generator=generator) * 2 - 1) * bound)
                module.bias.data.zero_()

    def forward(self, images: torch.Tensor, K: torch.Tensor, velo_to_cam: torch.Tensor) -> tuple[torch.Tensor, torch.Tensor]:
        """images (B, 3, H, W) in [0, 1], K (B, 3, 3) pixels, velo_to_cam (B, 4, 4)."""
        b, _, h, w = images.shape
        maps = self.encoder(images)  # (B, 2 width, H/4, W/4)
        zyx = self.centres.shape[:3]
        points = self.centres.reshape(1, -1, 3).expand(b, -1, 3)
        cam = points @ velo_to_cam[:, :3, :3].transpose(1, 2) + velo_to_cam[:, None, :3, 3]
        depth = cam[..., 2:3]
        uv = (cam @ K.transpose(1, 2))[..., :2] / depth.clamp(min=0.1)
        grid = torch.stack([(uv[..., 0] + 0.5) / w * 2 - 1, (uv[..., 1] + 0.5) / h * 2 - 1], -1)
        sampled = F.grid_sample(maps, grid[:, None], align_corners=False)[:, :, 0]  # (B, 2 width, N)
        seen = (depth[..., 0] > 0.5).float()[:, None]
        position = (points / self.extent).transpose(1, 2)  # (B, 3, N): where the voxel is
        lifted = torch.cat([sampled * seen, position], 1).reshape(b, -1, *zyx)
        features = self.context(F.relu(self.lift(lifted)))
        return self.head(features), features


def to_xyz(volume: torch.Tensor) -> torch.Tensor:
    """(B, C, Z, Y, X) -> (B, C, X, Y, Z), the SemanticKITTI order reliocc.api expects."""
    return volume.permute(0, 1, 4, 3, 2)


def batches(dataset, size: int, order: list[int]):
    for i in range(0, len(order), size):
        yield collate_samples([dataset[j] for j in order[i:i + size]])


def run_net(net: OtherNet, batch) -> tuple[torch.Tensor, torch.Tensor]:
    logits, features = net(batch.images[:, -1], batch.intrinsics, batch.velo_to_cam[:, -1])
    return to_xyz(logits), to_xyz(features)


def summary(result: dict) -> dict:
    """The headline numbers (fractions), None where undefined (so that the JSON is standard)."""
    keys = ("iou", "miou", "ece_sem", "ece_geo", "prr_sem", "prr_geo", "prr_sem_sigma", "prr_geo_sigma")
    return {k: (None if result[k] != result[k] else result[k]) for k in keys if k in result}


def _percent(value: float | None) -> str:
    return "n/a" if value is None else f"{100 * value:.2f}"


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, required=True, help="a reliocc dataset folder (data/dataset)")
    parser.add_argument("--out", type=Path, required=True, help="summary JSON to write")
    parser.add_argument("--steps", type=int, default=40, help="training steps")
    parser.add_argument("--calib-steps", type=int, default=300, help="ReliOcc-Cal steps")
    parser.add_argument("--batch-size", type=int, default=2)
    parser.add_argument("--image-size", type=int, nargs=2, default=(320, 96), metavar=("W", "H"))
    parser.add_argument("--grid-downsample", type=int, default=2)
    parser.add_argument("--seed", type=int, default=0)
    parser.add_argument("--predictions", type=Path, help="also write the calibrated val predictions here")
    args = parser.parse_args()
    torch.set_num_threads(2)
    start = time.perf_counter()
    open_kwargs = {"window": 0, "image_size": tuple(args.image_size), "grid_downsample": args.grid_downsample}
    train, _ = open_split(args.data, "train", **open_kwargs)
    calib, _ = open_split(args.data, "calib", **open_kwargs)
    val, _ = open_split(args.data, "val", **open_kwargs)
    grid = train.model_grid
    net = OtherNet(grid.shape, grid.voxel_size, grid.origin)
    sigma_head = api.SigmaHead(net.head.in_channels, hidden=SIGMA_HIDDEN)
    init = api.torch_generator(args.seed, "foreign_network", "init")
    net.reset_parameters(init)
    for layer in sigma_head.net:
        if isinstance(layer, nn.Linear):
            bound = 1 / math.sqrt(layer.in_features)
            layer.weight.data.copy_((torch.rand(layer.weight.shape, generator=init) * 2 - 1) * bound)
            layer.bias.data.zero_()
    head_rows = api.VoxelwiseHead(net.head)
    noise = api.torch_generator(args.seed, "foreign_network", "losses")
    shuffle = api.torch_generator(args.seed, "foreign_network", "order")
    optimiser = torch.optim.AdamW([*net.parameters(), *sigma_head.parameters()], lr=4e-3)

    # 1. Online: the network's own loss + alpha L_au + beta L_ru.
    log = []
    net.train()
    step = 0
    while step < args.steps:
        order = torch.randperm(len(train), generator=shuffle).tolist()
        for batch in batches(train, args.batch_size, order):
            if step >= args.steps:
                break
            logits, features = run_net(net, batch)
            ce = F.cross_entropy(logits, batch.labels, ignore_index=api.IGNORE)
            extra, terms = api.reliocc_losses(logits, features, batch.labels, sigma_head, head_rows, noise)
            loss = ce + extra
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            optimiser.step()
            log.append({"step": step, "loss": float(loss.detach()), "ce": float(ce.detach()), "au": float(terms["au"]),
                        "ru": float(terms["ru"]), "sigma_mean": float(terms["sigma_mean"])})
            step += 1

    # 2. Offline: frozen network, ReliOcc-Cal fitted on the calib split.
    net.eval()
    with torch.no_grad():
        parts = []
        for batch in batches(calib, args.batch_size, list(range(len(calib)))):
            logits, features = run_net(net, batch)
            parts.append(api.voxel_outputs(logits, features, batch.labels))
    outputs = api.concatenate_voxels(parts)
    calibrator, report = api.fit_reliocc_calibration(
        outputs, head_rows, generator=api.torch_generator(args.seed, "foreign_network", "calibration"),
        epochs=10**6, max_steps=args.calib_steps, batch_size=512)

    # 3. Val: our metrics for the raw softmax (+ its sigma) and for the calibrated probabilities.
    raw, calibrated, label_grid = api.OccupancyMetrics(), api.OccupancyMetrics(), api.OccupancyMetrics()
    full = open_split(args.data, "val", **{**open_kwargs, "grid_downsample": 1})[0] if args.predictions else None
    order = list(range(len(val)))
    with torch.no_grad():
        for i, batch in enumerate(batches(val, args.batch_size, order)):
            logits, features = run_net(net, batch)
            sigma = sigma_head(features.permute(0, 2, 3, 4, 1))[..., 0]  # (B, X, Y, Z)
            raw.update(torch.softmax(logits, 1), batch.labels, uncertainty=sigma)
            probs = api.calibrated_probabilities(calibrator, logits, features)
            calibrated.update(probs, batch.labels)
            if full is not None:
                f = args.grid_downsample
                up = probs.repeat_interleave(f, 2).repeat_interleave(f, 3).repeat_interleave(f, 4)
                labels = collate_samples([full[j] for j in order[i * args.batch_size:(i + 1) * args.batch_size]]).labels
                label_grid.update(up, labels)
                for k in range(up.shape[0]):
                    api.write_label_prediction(args.predictions, batch.sequence[k], int(batch.frame[k]), up[k])
    record = {
        "network": "OtherNet", "parameters": sum(p.numel() for p in net.parameters()),
        "grid": list(grid.shape), "train": {"steps": len(log), "first": log[0], "last": log[-1]},
        "calibration": {"voxels": report.voxels, "steps": report.steps, "info": report.info,
                        "first_epoch": report.epoch_losses[0] if report.epoch_losses else None},
        "val": {"softmax": summary(raw.compute()), "reliocc_cal": summary(calibrated.compute()),
                **({"reliocc_cal_label_grid": summary(label_grid.compute())} if full is not None else {})},
        "wall_time_s": round(time.perf_counter() - start, 1),
    }
    args.out.parent.mkdir(parents=True, exist_ok=True)
    args.out.write_text(json.dumps(record, indent=2) + "\n")
    print(f"{'metric':<16}{'softmax':>10}{'ReliOcc-Cal':>13}")
    for key, value in record["val"]["softmax"].items():
        other = record["val"]["reliocc_cal"].get(key)
        print(f"{key:<16}{_percent(value):>10}{_percent(other):>13}")
    print(f"{len(log)} training steps, {report.steps} calibration steps on {report.voxels} voxels, "
          f"{record['wall_time_s']} s -> {args.out}")


if __name__ == "__main__":
    main()
