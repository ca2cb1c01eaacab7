"""A foreign SSC model: stereo voxels from a SemanticKITTI tree, written in the official prediction format.

    python examples/foreign_model/run.py --dataset DIR --predictions PRED --sequences 08 [09 ...]
        [--grid 256 256 32] [--history 4] [--label-every 5] [--first-label 0] [--min-depth 2.5] [--ray-stride 2]

Reads ``DIR/sequences/SS/{image_2,image_3,calib.txt,poses.txt}`` (never ``voxels/``: a model does not
see labels) and writes, for every ``--label-every``-th frame from ``--first-label`` on (SemanticKITTI
labels every 5th frame from the first: 000000, 000005, ...; reliocc's synthetic world starts later, at
``data.synthetic.first_label``, so that each labelled frame has its history: frame 7 of a val street), ``PRED/sequences/SS/predictions/FFFFFF.label`` (uint16 raw
ids at the ``--grid`` label grid) and ``FFFFFF.conf.npz`` (``confidence``, ``p_empty``, float16).
``--grid`` must be the label grid of the tree: 256 256 32 for SemanticKITTI, the ``grid.shape`` of a
reliocc synthetic tree's manifest.json (64 64 8 on the tiny profile, 128 128 16 by default).

The method is in ``stereo_voxels.py``. This example imports neither reliocc nor its other packages.
"""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

import numpy as np

from kitti_files import InputError, frame_numbers, read_calibration, read_poses, read_rgb, write_prediction
from stereo_voxels import Camera, Grid, camera_centre_velo, frame_points, predict, transform


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    parser = argparse.ArgumentParser(description="Stereo-voxel SSC predictions in SemanticKITTI's format.")
    parser.add_argument("--dataset", type=Path, required=True, help="SemanticKITTI root holding sequences/SS/")
    parser.add_argument("--predictions", type=Path, required=True, help="output root: sequences/SS/predictions/")
    parser.add_argument("--sequences", nargs="+", required=True, help="sequence names, e.g. 08")
    parser.add_argument("--grid", nargs=3, type=int, default=[256, 256, 32], metavar=("X", "Y", "Z"),
                        help="the tree's label grid (default: SemanticKITTI's 256 256 32)")
    parser.add_argument("--history", type=int, default=4, help="previous frames fused through poses.txt (0: none)")
    parser.add_argument("--label-every", type=int, default=5, help="predict every N-th frame from --first-label on")
    parser.add_argument("--first-label", type=int, default=0, help="the first frame to predict (SemanticKITTI: 0)")
    parser.add_argument("--min-depth", type=float, default=2.5, help="nearest stereo depth searched, metres")
    parser.add_argument("--ray-stride", type=int, default=2, help="every N-th stereo point casts a free-space ray")
    args = parser.parse_args(argv)
    if args.history < 0 or args.label_every < 1 or args.first_label < 0 or args.min_depth <= 0 or args.ray_stride < 1:
        parser.error("expected --history >= 0, --label-every >= 1, --first-label >= 0, --min-depth > 0, --ray-stride >= 1")
    return args


def run_sequence(root: Path, out: Path, sequence: str, grid: Grid, args: argparse.Namespace) -> int:
    seq = root / "sequences" / sequence
    camera = Camera.from_calibration(read_calibration(seq / "calib.txt"))
    left, right = frame_numbers(seq / "image_2"), set(frame_numbers(seq / "image_3"))
    poses = read_poses(seq / "poses.txt") if args.history > 0 else None
    if poses is not None and left and len(poses) <= left[-1]:
        raise InputError(f"{seq / 'poses.txt'}: {len(poses)} poses, but image_2 has frame {left[-1]}")
    available = [f for f in left if f in right]
    have = set(available)
    targets = [f for f in available if f >= args.first_label and (f - args.first_label) % args.label_every == 0]
    cache: dict[int, tuple[np.ndarray, np.ndarray]] = {}
    centre = camera_centre_velo(camera)
    for frame in targets:
        used = [s for s in range(frame - args.history, frame + 1) if s in have] if poses is not None else [frame]
        fused = []
        for s in used:
            if s not in cache:
                cache[s] = frame_points(read_rgb(seq / "image_2" / f"{s:06d}.png"),
                                        read_rgb(seq / "image_3" / f"{s:06d}.png"), camera, args.min_depth)
            pts, rgb = cache[s]
            if s != frame:  # velodyne of frame s -> velodyne of the current frame
                to_current = np.linalg.solve(camera.Tr, np.linalg.solve(poses[frame], poses[s] @ camera.Tr))
                pts, origin = transform(pts, to_current), transform(centre[None], to_current)[0]
            else:
                origin = centre
            fused.append((origin, pts, rgb))
        for old in [s for s in cache if s < frame - args.history]:
            del cache[old]
        raw, confidence, p_empty = predict(fused, grid, args.ray_stride)
        write_prediction(out / "sequences" / sequence / "predictions", frame, raw, confidence, p_empty)
    return len(targets)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    start = time.perf_counter()
    try:
        grid = Grid.of(tuple(args.grid))
        total = 0
        for sequence in args.sequences:
            written = run_sequence(args.dataset, args.predictions, sequence, grid, args)
            if written == 0:
                raise InputError(f"{args.dataset / 'sequences' / sequence}: no stereo frame (image_2 and image_3) "
                                 f"at {args.first_label} + a multiple of {args.label_every}")
            total += written
    except (InputError, ValueError) as exc:
        print(f"error: {exc}", file=sys.stderr)
        return 1
    print(f"{total} frames of {len(args.sequences)} sequence(s) -> {args.predictions} "
          f"(grid {'x'.join(map(str, grid.shape))}, {time.perf_counter() - start:.1f} s)")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
