"""What one frame pair costs in a condition@ stage: both cameras corrupted, then their stereo depth.

For ``--frames`` val frame pairs of a dataset folder (evenly spread over the frames the val samples
of its first val sequence read, as ``write_corrupted_val`` corrupts them), each cell is the median
wall time in milliseconds per frame pair over ``--repeats`` rounds, conditions timed in a fresh
random order each round, on ONE thread (OpenCV and torch):

- ``corrupt``: both cameras' records drawn (``corruptions.sample_rig``) and applied to the decoded
  frames of ``image_2`` and ``image_3`` with their own depth and intrinsics (K2 / K3), with the
  backend of ``corruptions.backend``, as ``reliocc.conditions.frames.corrupt_window`` does per chunk;
  the stage copies the ``clean`` frames' files instead (its cost is the I/O line);
- ``stereo``: ``stereo_depth`` of the corrupted pair with params.yaml's ``stereo`` settings (the
  stereo-depth docs give ~15 ms per 610x185 pair on one idle core);
- ``pair``: both.

The stage's own I/O per frame pair is measured apart on the clean frames (last lines): decoding
both cameras' PNGs and depth PNGs, and writing both corrupted PNGs and the stereo depth PNG into
``--out`` (never into the dataset, which is only read). The header prints ``os.getloadavg()``
(the reference machine's 2 cores are shared) and the footer prints it again.

Run: ``.venv/bin/python benchmarks/bench_condition.py --data data/dataset [--repeats 15] [--frames 4]
[--out /tmp/bench_cond]`` (``--data``: a dataset folder with ``manifest.json``, e.g. after
``dvc repro data``).
"""

from __future__ import annotations

import argparse
import os
import random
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
from pipeline.params.data import DataParams  # noqa: E402
from reliocc.data import semantickitti as sk  # noqa: E402
from reliocc.conditions.tree import val_frames  # noqa: E402
from reliocc.stereo.depth import stereo_depth  # noqa: E402
from reliocc.stereo.settings import StereoSettings  # noqa: E402

CAMERAS = corruptions.STEREO_CAMERAS


def load_average() -> str:
    return " / ".join(f"{x:.2f}" for x in os.getloadavg()) + " (1 / 5 / 15 min)"


def spread(frames: list[int], count: int) -> list[int]:
    """``count`` frames evenly spread over ``frames`` (all of them when there are fewer)."""
    if count >= len(frames):
        return list(frames)
    return [frames[round(i * (len(frames) - 1) / max(count - 1, 1))] for i in range(count)]


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--data", type=Path, default=ROOT / "data" / "dataset", help="dataset folder (read only)")
    ap.add_argument("--params", type=Path, default=ROOT / "params.yaml")
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--frames", type=int, default=4)
    ap.add_argument("--out", type=Path, default=Path("/tmp/bench_cond"), help="scratch folder for the written PNGs")
    args = ap.parse_args()
    if not (args.data / "manifest.json").is_file():
        sys.exit(f"{args.data}: no dataset (manifest.json); give --data a dataset folder (`dvc repro data` writes data/dataset)")
    if args.out.resolve().is_relative_to(args.data.resolve()):
        sys.exit(f"--out {args.out} is inside the dataset {args.data}: give a scratch folder elsewhere")
    cv2.setNumThreads(1)
    torch.set_num_threads(1)
    p = load_params(args.params, (), data=DataParams, corruptions=CorruptionsParams, stereo=StereoSettings)
    backend = p.corruptions.backend
    root, wanted = val_frames(args.data, p.data.window)
    sequence = next(iter(wanted))
    frames = spread(wanted[sequence], args.frames)
    calib = sk.read_calib(sk.sequence_dir(root, sequence) / "calib.txt")
    intrinsics = {"image_2": calib.K2, "image_3": calib.K3}
    print(f"bench_condition  {time.strftime('%Y-%m-%d %H:%M')}  {os.cpu_count()} shared cores, load average {load_average()}")

    start = time.perf_counter()
    clean = {c: np.stack([sk.read_image(sk.image_path(root, sequence, f, c)) for f in frames]) for c in CAMERAS}
    depth = {c: np.stack([sk.read_depth(sk.depth_path(root, sequence, f, c)) for f in frames]) for c in CAMERAS}
    read_ms = (time.perf_counter() - start) * 1000 / len(frames)
    conditions = p.corruptions.conditions()
    cells = {condition: {"corrupt": [], "stereo": [], "pair": []} for condition in conditions}
    last: dict[str, np.ndarray] = {}

    def one_round(condition: str) -> None:
        name, severity_name, table = p.corruptions.condition(condition)
        t0 = time.perf_counter()
        rig = corruptions.sample_rig(name, severity_name, table, seed=p.corruptions.seed, sequence=sequence, frames=frames)
        out = {c: corruptions.apply(clean[c], rig[c], depth=depth[c], intrinsics=intrinsics[c], backend=backend)
               for c in CAMERAS}
        t1 = time.perf_counter()
        for i in range(len(frames)):
            last["depth"], _ = stereo_depth(out["image_2"][i], out["image_3"][i], calib.K2, calib.stereo_baseline_m,
                                            p.stereo)
        t2 = time.perf_counter()
        n = len(frames)
        cells[condition]["corrupt"].append((t1 - t0) * 1000 / n)
        cells[condition]["stereo"].append((t2 - t1) * 1000 / n)
        cells[condition]["pair"].append((t2 - t0) * 1000 / n)

    for condition in conditions:  # warm-up
        one_round(condition)
        for times in cells[condition].values():
            times.clear()
    order = list(conditions)
    shuffle = random.Random(0)
    for _ in range(args.repeats):
        shuffle.shuffle(order)
        for condition in order:
            one_round(condition)

    targets = {c: sk.image_path(args.out, sequence, frames[0], c).parent for c in CAMERAS}
    targets["stereo"] = sk.stereo_path(args.out, sequence, frames[0]).parent
    for folder in targets.values():
        folder.mkdir(parents=True, exist_ok=True)
    start = time.perf_counter()
    for i, f in enumerate(frames):
        for c in CAMERAS:
            sk.write_image(sk.image_path(args.out, sequence, f, c), clean[c][i])
        sk.write_depth(sk.stereo_path(args.out, sequence, f), last["depth"])
    write_ms = (time.perf_counter() - start) * 1000 / len(frames)

    h, w = clean["image_2"].shape[1:3]
    print(f"{len(frames)} val frame pairs (frames {', '.join(map(str, frames))}) of sequence {sequence} ({w}x{h}), "
          f"backend {backend}, {args.repeats} rounds, one thread; median ms per frame pair")
    print("| condition | corrupt (2 cameras) | stereo | pair |\n|---|---|---|---|")
    for condition, times in cells.items():
        print(f"| {condition} | " + " | ".join(f"{statistics.median(times[k]):.1f}" for k in ("corrupt", "stereo", "pair")) + " |")
    print(f"stage I/O per frame pair (once, not in the table): reading both cameras' PNG + depth PNG {read_ms:.1f} ms, "
          f"writing both PNGs + the stereo depth PNG {write_ms:.1f} ms (into {args.out})")
    print(f"load average at the end {load_average()}")


if __name__ == "__main__":
    main()
