"""How honest the synthetic world is: class shares, the per-voxel prior's IoU and precision, pose statistics.

    python benchmarks/bench_world.py DATASET [--json OUT]        # a generated tree (reliocc data generate)
    python benchmarks/bench_world.py --params P [--set k=v ...]   # generate it first into a temporary folder (timed)
    python benchmarks/bench_world.py --params P --truth-only      # labels and poses only, no images (quick, same numbers)

Everything is measured the way the evaluation does it, on the model grid (stored grid /
``data.grid_downsample``, SemanticKITTI's 1:N rule) over valid voxels:

- class shares of the occupied val voxels (``class_voxels`` of the metrics: ground-truth support);
- the ``prior`` reference (per-voxel most frequent training class, ``reliocc.models.trivial``'s
  rule): completion IoU, precision, recall, mIoU and per-class IoU on val;
- per val street: the heading change over its poses (degrees); per val scan: the spread of the
  ground surface across the grid (the 5th to 95th percentile of the height of the top ground
  voxel of each column, stored grid, metres; also for road voxels only).
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from reliocc.classes import CLASS_NAMES, IGNORE, NUM_CLASSES  # noqa: E402
from reliocc.data.downsample import downsample_labels  # noqa: E402
from reliocc.data.manifest import grid_from_manifest, resolve_tree, splits_for  # noqa: E402
from reliocc.data.semantickitti import frame_name, list_labelled_frames, read_poses, read_voxels, sequence_dir  # noqa: E402
from reliocc.metrics.functional import class_iou, mean_iou, occupancy_scores  # noqa: E402

GROUND = [CLASS_NAMES.index(n) for n in ("road", "parking", "sidewalk", "other-ground", "terrain")]
ROAD = CLASS_NAMES.index("road")


class _Tree:
    """Scans (stored-grid training ids, 255 = ignore) and camera-0 poses of a generated tree."""

    def __init__(self, dataset: Path) -> None:
        self.root, self.manifest = resolve_tree(dataset)
        self.grid = grid_from_manifest(self.manifest)

    def sequences(self, split: str) -> list[str]:
        return splits_for(self.root, self.manifest, split)

    def scans(self, split: str):
        for seq in self.sequences(split):
            for frame in list_labelled_frames(self.root, seq):
                yield read_voxels(sequence_dir(self.root, seq) / "voxels" / frame_name(frame), self.grid)

    def poses(self, seq: str) -> np.ndarray:
        return read_poses(sequence_dir(self.root, seq) / "poses.txt")


class _Truth:
    """The same, computed from the generator without writing a tree (no images)."""

    def __init__(self, config) -> None:
        from reliocc.classes import remap_lut
        from reliocc.data.synthetic.labels import label_frames
        from reliocc.data.synthetic.lidar import LidarSpec
        from reliocc.data.synthetic.rig import kitti_calib
        from reliocc.data.synthetic import transforms as tf
        from reliocc.data.synthetic.writer import build_sequence_world

        self.grid = config.stored_grid
        lut = remap_lut()
        self._scans: dict[str, list[np.ndarray]] = {}
        self._poses: dict[str, np.ndarray] = {}
        self._seqs: dict[str, list[str]] = {}
        tr_inv = tf.inverse(kitti_calib(config.image_width, config.image_height).Tr)
        for name, split, index in config.sequence_plan():
            if split == "calib":
                continue
            world = build_sequence_world(config, split, index)
            self._seqs.setdefault(split, []).append(name)
            cam0 = tf.matmul(world.poses, tr_inv)
            self._poses[name] = tf.matmul(tf.inverse(cam0[0]), cam0)
            for fl in label_frames(world, self.grid, config.labelled_frames(split), LidarSpec.for_voxel(self.grid.voxel_size),
                                   fine_step=config.world_voxel):
                train = lut[fl.raw]
                train[fl.invalid] = IGNORE
                self._scans.setdefault(name, []).append(train.astype(np.uint8))

    def sequences(self, split: str) -> list[str]:
        return self._seqs.get(split, [])

    def scans(self, split: str):
        for seq in self.sequences(split):
            yield from self._scans[seq]

    def poses(self, seq: str) -> np.ndarray:
        return self._poses[seq]


def _ground_spread(stored: np.ndarray, voxel: float, classes: list[int]) -> float:
    """p95 - p5 of the height of the top voxel of ``classes`` in each column (metres; nan if < 20 columns)."""
    is_ground = np.isin(stored, classes)
    has = is_ground.any(axis=2)
    if has.sum() < 20:
        return float("nan")
    top = stored.shape[2] - 1 - np.argmax(is_ground[:, :, ::-1], axis=2)
    z = top[has] * voxel
    return float(np.percentile(z, 95) - np.percentile(z, 5))


def _heading_change(poses: np.ndarray) -> float:
    """Largest minus smallest heading (degrees, unwrapped) of camera 0's optical axis (z) over a street."""
    forward = poses[:, :3, 2]                       # camera z = forward, in frame 0's camera frame
    heading = np.unwrap(np.arctan2(forward[:, 0], forward[:, 2]))
    return float(np.degrees(heading.max() - heading.min()))


def measure(source, factor: int) -> dict:
    grid = source.grid
    counts = None
    for stored in source.scans("train"):
        model = downsample_labels(stored, factor)
        if counts is None:
            counts = np.zeros((NUM_CLASSES,) + model.shape, dtype=np.int64)
        valid = model != IGNORE
        idx = np.nonzero(valid)
        np.add.at(counts, (model[idx].astype(np.int64),) + idx, 1)
    # the prior's rule: argmax of (n_c + 1/C) / (n + 1), ties and never-valid voxels -> the lowest id (EMPTY)
    prior = np.argmax(counts + 1.0 / NUM_CLASSES, axis=0)
    confusion = np.zeros((NUM_CLASSES, NUM_CLASSES), dtype=np.int64)
    spreads, road_spreads = [], []
    for stored in source.scans("val"):
        model = downsample_labels(stored, factor)
        valid = model != IGNORE
        confusion += np.bincount(model[valid].astype(np.int64) * NUM_CLASSES + prior[valid],
                                 minlength=NUM_CLASSES ** 2).reshape(NUM_CLASSES, NUM_CLASSES)
        spreads.append(_ground_spread(stored, grid.voxel_size, GROUND))
        road_spreads.append(_ground_spread(stored, grid.voxel_size, [ROAD]))
    occ = occupancy_scores(confusion)
    iou, support = class_iou(confusion)
    miou, miou_present, present = mean_iou(confusion, list(range(1, NUM_CLASSES)))
    occupied = support[1:].sum()
    shares = {CLASS_NAMES[c]: float(support[c] / occupied) for c in range(1, NUM_CLASSES)}
    headings = [_heading_change(source.poses(seq)) for seq in source.sequences("val")]
    spreads_a, road_a = np.asarray(spreads), np.asarray(road_spreads)
    return {
        "model_grid": list(counts.shape[1:]),
        "val_streets": len(headings), "val_scans": len(spreads),
        "class_voxels": {CLASS_NAMES[c]: int(support[c]) for c in range(NUM_CLASSES)},
        "shares_of_occupied": shares,
        "ground_share": float(sum(shares[CLASS_NAMES[c]] for c in GROUND)),
        "prior": {"iou": occ["iou"][0], "precision": occ["precision"][0], "recall": occ["recall"][0],
                  "miou": miou[0], "miou_present": miou_present[0],
                  "class_iou": {CLASS_NAMES[c]: float(iou[c]) for c in range(1, NUM_CLASSES)}},
        "heading_change_deg": headings,
        "streets_turning_15deg": float(np.mean(np.asarray(headings) >= 15.0)),
        "ground_spread_m": [round(v, 3) for v in spreads],
        "scans_ground_spread_1m": float(np.mean(np.nan_to_num(spreads_a) >= 1.0)),
        "scans_road_spread_1m": float(np.mean(np.nan_to_num(road_a) >= 1.0)),
    }


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("dataset", nargs="?", type=Path)
    ap.add_argument("--params", type=Path, default=None)
    ap.add_argument("--set", action="append", default=[], dest="sets")
    ap.add_argument("--factor", type=int, default=2, help="model grid = stored grid / factor (data.grid_downsample)")
    ap.add_argument("--json", type=Path, default=None)
    ap.add_argument("--truth-only", action="store_true", help="labels and poses from the generator, no images written")
    args = ap.parse_args()
    timing = None
    with tempfile.TemporaryDirectory() as tmp:
        dataset = args.dataset
        if args.truth_only:
            from pipeline.params import load_params
            from pipeline.params.data import DataParams

            params = load_params(args.params or ROOT / "params.yaml", args.sets, data=DataParams)
            start = time.perf_counter()
            source = _Truth(params.data.synthetic)
            result = measure(source, args.factor)
            result["truth_s"] = time.perf_counter() - start
        elif dataset is None:
            if args.params is None:
                ap.error("give a DATASET or --params")
            dataset = Path(tmp) / "world"
            cmd = [sys.executable, "-m", "pipeline", "data", "generate", "--params", str(args.params), "--out", str(dataset)]
            for s in args.sets:
                cmd += ["--set", s]
            start = time.perf_counter()
            before = _children_cpu()
            subprocess.run(cmd, check=True, cwd=ROOT)
            timing = {"wall_s": time.perf_counter() - start, "cpu_s": _children_cpu() - before}
        if not args.truth_only:
            result = measure(_Tree(dataset), args.factor)
            result["dataset"] = str(dataset)
        if timing is not None:
            result["generation"] = timing
            result["size_mb"] = sum(p.stat().st_size for p in dataset.rglob("*") if p.is_file()) / 1e6
    p = result["prior"]
    print(f"val: {result['val_streets']} streets, {result['val_scans']} scans; model grid {result['model_grid']}")
    print(f"prior: IoU {100 * p['iou']:.2f} %  precision {100 * p['precision']:.2f} %  recall {100 * p['recall']:.2f} %  "
          f"mIoU {100 * p['miou']:.2f} %")
    print(f"ground share {100 * result['ground_share']:.1f} %  vegetation {100 * result['shares_of_occupied']['vegetation']:.1f} %  "
          f"fence {100 * result['shares_of_occupied']['fence']:.1f} %")
    print("shares: " + ", ".join(f"{k} {100 * v:.1f}" for k, v in result["shares_of_occupied"].items()))
    print(f"streets turning >= 15 deg: {100 * result['streets_turning_15deg']:.0f} %; scans whose ground spreads >= 1 m: "
          f"{100 * result['scans_ground_spread_1m']:.0f} % (road only: {100 * result['scans_road_spread_1m']:.0f} %)")
    if timing is not None:
        print(f"generation: {timing['wall_s']:.1f} s wall, {timing['cpu_s']:.1f} s CPU, {result['size_mb']:.0f} MB")
    if args.json is not None:
        args.json.write_text(json.dumps(result, indent=1) + "\n")


def _children_cpu() -> float:
    import resource
    r = resource.getrusage(resource.RUSAGE_CHILDREN)
    return r.ru_utime + r.ru_stime


if __name__ == "__main__":
    main()
