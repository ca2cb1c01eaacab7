"""What one frame pair costs in a condition@ stage: both cameras corrupted, then their stereo depth.

For ``--frames`` val frame pairs of a dataset folder (``data/dataset`` after ``dvc repro data``),
each cell is the median wall time in milliseconds over ``--repeats`` rounds, cells timed
round-robin in one run on ONE thread (OpenCV and torch): ``corrupt`` = the corruption of
``image_2`` and ``image_3`` (records sampled, depth read, both backends' outputs as uint8),
``stereo`` = ``stereo_depth`` of the corrupted pair, ``pair`` = both; PNG decoding and writing are
the stage's own extra (measured once, last line). The stereo column is the 15 ms target's.

Run: ``.venv/bin/python benchmarks/bench_condition.py --data data/dataset [--repeats 15] [--frames 4]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np
import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import corruptions  # noqa: E402
from pipeline.params import load_params  # noqa: E402
from pipeline.params.corruptions import CorruptionsParams  # noqa: E402
from reliocc.data import semantickitti as sk  # noqa: E402
from reliocc.data.manifest import resolve_tree, splits_for  # noqa: E402
from reliocc.stereo.depth import stereo_depth  # noqa: E402
from reliocc.stereo.settings import StereoSettings  # noqa: E402

CAMERAS = ("image_2", "image_3")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT / "data" / "dataset")
    ap.add_argument("--params", type=Path, default=ROOT / "params.yaml")
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--frames", type=int, default=4)
    args = ap.parse_args()
    cv2.setNumThreads(1)
    torch.set_num_threads(1)
    p = load_params(args.params, (), corruptions=CorruptionsParams, stereo=StereoSettings)
    root, manifest = resolve_tree(args.data)
    sequence = splits_for(root, manifest, "val")[0]
    calib = sk.read_calib(sk.sequence_dir(root, sequence) / "calib.txt")
    frames = sk.list_frames(root, sequence)[: args.frames]
    start = time.perf_counter()
    clean = {c: np.stack([sk.read_image(sk.image_path(root, sequence, f, c)) for f in frames]) for c in CAMERAS}
    depth = {c: np.stack([sk.read_depth(sk.depth_path(root, sequence, f, c)) for f in frames]) for c in CAMERAS}
    read_ms = (time.perf_counter() - start) * 1000 / len(frames)
    intrinsics = {"image_2": calib.K2, "image_3": calib.K3}
    cells = {condition: {"corrupt": [], "stereo": [], "pair": []} for condition in p.corruptions.conditions()}

    def one_round(condition: str) -> None:
        name, severity_name, table = p.corruptions.condition(condition)
        rig = corruptions.sample_rig(name, severity_name, table, seed=p.corruptions.seed, sequence=sequence, frames=frames)
        t0 = time.perf_counter()
        out = {c: corruptions.apply(clean[c], rig[c], depth=depth[c], intrinsics=intrinsics[c]) for c in CAMERAS}
        t1 = time.perf_counter()
        for i in range(len(frames)):
            stereo_depth(out["image_2"][i], out["image_3"][i], calib.K2, calib.stereo_baseline_m, p.stereo)
        t2 = time.perf_counter()
        n = len(frames)
        cells[condition]["corrupt"].append((t1 - t0) * 1000 / n)
        cells[condition]["stereo"].append((t2 - t1) * 1000 / n)
        cells[condition]["pair"].append((t2 - t0) * 1000 / n)

    load = os.getloadavg()[0]
    for _ in range(args.repeats):
        for condition in cells:
            one_round(condition)
    h, w = clean["image_2"].shape[1:3]
    print(f"{len(frames)} val frame pairs of sequence {sequence} ({w}x{h}), {args.repeats} rounds, one thread, "
          f"load {load:.1f} -> {os.getloadavg()[0]:.1f}; median ms per frame pair")
    print("| condition | corrupt (2 cameras) | stereo | pair |\n|---|---|---|---|")
    for condition, times in cells.items():
        print(f"| {condition} | " + " | ".join(f"{statistics.median(times[k]):.1f}" for k in ("corrupt", "stereo", "pair")) + " |")
    print(f"reading both cameras' PNG + depth PNG of a pair (once, not in the table): {read_ms:.1f} ms")


if __name__ == "__main__":
    main()
