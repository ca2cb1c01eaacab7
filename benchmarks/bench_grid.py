"""What the 0.4 m stored label grid would cost against the 0.8 m model grid, side by side in one run.

    .venv/bin/python benchmarks/bench_grid.py [--params params.yaml] [--streets 30] [--steps 5]

1. Labels (the generator's ground truth of the first ``--streets`` val scans, no images): the
   0.8 m model grid's labels (stored grid / 2, SemanticKITTI's 1:N rule) repeated onto the 0.4 m
   stored grid and scored against the 0.4 m labels over its valid voxels (an ignored 0.8 m voxel
   predicts empty): the ceiling a perfect 0.8 m predictor reaches at 0.4 m, completion IoU, mIoU
   (classes present) and the IoU of the thin classes. Also the class shares of the occupied valid
   voxels on both grids.
2. Compute: one baseline training step (forward + loss + backward + AdamW, batch ``train.batch_size``,
   stereo evidence cached as training does) on the 0.8 m and on the 0.4 m model grid, the same
   random inputs (``bench_models.make_samples``), round-robin; median seconds and the median ratio
   with its distribution-free 95 % interval (``bench_models.median_interval``). The 2 cores are
   shared: only the ratio means something.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np
import torch

ROOT = Path(__file__).resolve().parent.parent
sys.path.insert(0, str(ROOT))
sys.path.insert(0, str(ROOT / "benchmarks"))

from bench_models import make_samples, median_interval, round_robin, with_evidence  # noqa: E402
from pipeline.params import load_params  # noqa: E402
from pipeline.params.data import DataParams  # noqa: E402
from pipeline.params.models import NetworkParams  # noqa: E402
from reliocc.classes import CLASS_NAMES, IGNORE, NUM_CLASSES, remap_lut  # noqa: E402
from reliocc.data.dataset import collate_samples  # noqa: E402
from reliocc.data.downsample import downsample_labels  # noqa: E402
from reliocc.data.grid import VoxelGrid  # noqa: E402
from reliocc.engine.settings import TrainSettings  # noqa: E402
from reliocc.losses.objective import Objective  # noqa: E402
from reliocc.models.factory import build_model  # noqa: E402
from reliocc.stereo.settings import StereoSettings  # noqa: E402

THIN = ("pole", "trunk", "fence", "traffic-sign", "person", "bicycle")


def label_rows(config, streets: int) -> None:
    from reliocc.data.synthetic.labels import label_frames
    from reliocc.data.synthetic.lidar import LidarSpec
    from reliocc.data.synthetic.writer import build_sequence_world

    lut = remap_lut()
    confusion = np.zeros((NUM_CLASSES, NUM_CLASSES), dtype=np.int64)
    fine_support = np.zeros(NUM_CLASSES, dtype=np.int64)
    coarse_support = np.zeros(NUM_CLASSES, dtype=np.int64)
    grid = config.stored_grid
    for i in range(min(streets, config.sequences["val"])):
        world = build_sequence_world(config, "val", i)
        for fl in label_frames(world, grid, config.labelled_frames("val"), LidarSpec.for_voxel(grid.voxel_size),
                               fine_step=config.world_voxel):
            fine = lut[fl.raw].astype(np.uint8)
            fine[fl.invalid] = IGNORE
            coarse = downsample_labels(fine, 2)
            coarse_support += np.bincount(coarse[coarse != IGNORE].astype(np.int64), minlength=256)[:NUM_CLASSES]
            up = coarse.repeat(2, 0).repeat(2, 1).repeat(2, 2)
            up = np.where(up == IGNORE, 0, up).astype(np.int64)
            valid = fine != IGNORE
            truth = fine[valid].astype(np.int64)
            fine_support += np.bincount(truth, minlength=NUM_CLASSES)
            confusion += np.bincount(truth * NUM_CLASSES + up[valid], minlength=NUM_CLASSES ** 2).reshape(NUM_CLASSES, -1)
    tp = np.diag(confusion)
    iou = tp / np.maximum(confusion.sum(0) + confusion.sum(1) - tp, 1)
    occ_t, occ_p = confusion[1:].sum(), confusion[:, 1:].sum()
    occ_tp = confusion[1:, 1:].sum()
    print(f"\n1. labels: {streets} val scans, 0.8 m labels repeated onto the 0.4 m grid vs the 0.4 m labels")
    present = fine_support[1:] > 0
    print(f"   completion IoU {occ_tp / (occ_t + occ_p - occ_tp):.3f}  precision {occ_tp / occ_p:.3f}  "
          f"recall {occ_tp / occ_t:.3f}  mIoU {iou[1:][present].mean():.3f} ({present.sum()} classes present)")
    print("   thin classes IoU: " + ", ".join(f"{n} {iou[CLASS_NAMES.index(n)]:.3f}" for n in THIN))
    fs, cs = fine_support[1:] / fine_support[1:].sum(), coarse_support[1:] / coarse_support[1:].sum()
    print("   share of occupied (0.4 m / 0.8 m): " + ", ".join(
        f"{CLASS_NAMES[c + 1]} {100 * fs[c]:.1f}/{100 * cs[c]:.1f}" for c in np.argsort(-fs)))


def compute_rows(p, steps: int) -> None:
    arch, t = p.models.architecture, p.train
    width, height = p.data.image_size
    synth = p.data.synthetic
    stored = VoxelGrid(shape=tuple(synth.grid), voxel_size=51.2 / synth.grid[0])
    weights = torch.rand(NUM_CLASSES, generator=torch.Generator().manual_seed(0)) + 0.5
    fns = {}
    for name, grid in (("0.8 m", stored.downsampled(2)), ("0.4 m", stored)):
        samples = make_samples(t.batch_size, p.data.window + 1, width, height, grid, p.stereo, 0.72, seed=0)
        net = build_model("baseline", grid, architecture=arch, method=p.models.online["baseline"]).train()
        cached = with_evidence(samples, net)
        batch = collate_samples([cached[i] for i in range(t.batch_size)])
        objective = Objective(net, weights, t.occupancy_loss).train()
        params = [q for q in net.parameters() if q.requires_grad]
        optimiser = torch.optim.AdamW(params, lr=t.lr, weight_decay=t.weight_decay)

        def step(objective=objective, optimiser=optimiser, params=params, batch=batch) -> None:
            loss, _ = objective(batch, torch.Generator().manual_seed(0))
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            if t.grad_clip > 0:
                torch.nn.utils.clip_grad_norm_(params, t.grad_clip)
            optimiser.step()

        fns[f"{name} grid {tuple(grid.shape)}"] = step
    ref = next(iter(fns))
    timed = round_robin(fns, steps, ref)
    print(f"\n2. baseline training step, batch {t.batch_size}, {torch.get_num_threads()} torch threads, {steps} rounds")
    for name, (seconds, ratios) in timed.items():
        if name == ref:
            print(f"   {name}: median {seconds:.2f} s")
        else:
            lo, mid, hi = median_interval(ratios)
            print(f"   {name}: median {seconds:.2f} s, {mid:.2f}x the 0.8 m step (95 % [{lo:.2f}, {hi:.2f}])")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--params", default=str(ROOT / "params.yaml"))
    ap.add_argument("--streets", type=int, default=30)
    ap.add_argument("--steps", type=int, default=5)
    ap.add_argument("--sections", default="labels,compute")
    args = ap.parse_args()
    p = load_params(args.params, (), data=DataParams, models=NetworkParams, train=TrainSettings, stereo=StereoSettings)
    torch.set_num_threads(p.train.threads)
    print(f"bench_grid  {time.strftime('%Y-%m-%d %H:%M')}  torch {torch.__version__}, shared cores")
    if "labels" in args.sections:
        label_rows(p.data.synthetic, args.streets)
    if "compute" in args.sections:
        compute_rows(p, args.steps)


if __name__ == "__main__":
    main()
