"""Stereo depth error by range on a tree with rendered depth (accuracy, not speed), printing a table.

    .venv/bin/python benchmarks/stereo_by_range.py [--data data/dataset] [--split val] [--every 10]

For every `--every`-th frame of the split's sequences: `params.yaml`'s matcher on (image_2,
image_3) against `depth_2` converted to depth along the optical axis; per 10 m range bin the
median absolute disparity error (pixels of the stored image), the share of pixels whose depth is
within one model voxel (`data.synthetic.grid` voxel x `data.grid_downsample`) of the truth, and the
coverage.
Depth error grows as z^2 / (f B) for a constant disparity error: this shows where the
stereo resolves the model grid.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

import numpy as np
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from reliocc.data.manifest import grid_from_manifest, resolve_tree, splits_for  # noqa: E402
from reliocc.data.semantickitti import depth_path, image_path, list_frames, read_calib, read_depth, read_image, sequence_dir  # noqa: E402
from reliocc.schema import parse  # noqa: E402
from reliocc.stereo.matcher import disparity  # noqa: E402
from reliocc.stereo.settings import StereoSettings  # noqa: E402

BINS_M = 10.0


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--data", type=Path, default=ROOT / "data" / "dataset")
    parser.add_argument("--split", default="val")
    parser.add_argument("--every", type=int, default=10)
    parser.add_argument("--params", type=Path, default=ROOT / "params.yaml")
    args = parser.parse_args()
    params = yaml.safe_load(args.params.read_text())
    settings = parse(StereoSettings, params["stereo"], "stereo")
    root, manifest = resolve_tree(args.data)
    voxel = grid_from_manifest(manifest).voxel_size * params["data"]["grid_downsample"]
    errors: dict[int, list[np.ndarray]] = {}
    counts: dict[int, list[int]] = {}
    frames_done = 0
    for sequence in splits_for(root, manifest, args.split):
        calib = read_calib(sequence_dir(root, sequence) / "calib.txt")
        fb = calib.K2[0, 0] * calib.stereo_baseline_m
        for frame in list_frames(root, sequence)[:: args.every]:
            left = read_image(image_path(root, sequence, frame, "image_2"))
            right = read_image(image_path(root, sequence, frame, "image_3"))
            d = disparity(left, right, settings)
            ray = read_depth(depth_path(root, sequence, frame))
            h, w = ray.shape
            u, v = np.meshgrid(np.arange(w), np.arange(h))
            directions = np.stack([u, v, np.ones_like(u)], -1) @ np.linalg.inv(calib.K2).T
            z = ray / np.linalg.norm(directions, axis=-1)
            for b in range(6):
                m = (z >= BINS_M * b) & (z < BINS_M * (b + 1))
                have = m & np.isfinite(d) & (d > 0)
                errors.setdefault(b, []).append(np.abs(d[have] - fb / z[have]))
                c = counts.setdefault(b, [0, 0])
                c[0] += int(have.sum())
                c[1] += int(m.sum())
            frames_done += 1
    print(f"{frames_done} frames of the {args.split} split, voxel {voxel:.2f} m, matcher {settings.mode}")
    print("| range | median disparity error | depth within one voxel | coverage |")
    print("|---|---|---|---|")
    for b in range(6):
        e = np.concatenate(errors[b]) if errors.get(b) else np.zeros(0)
        if not e.size:
            continue
        mid = BINS_M * (b + 0.5)
        within = np.mean(e < voxel * fb / mid**2)  # a depth step of one voxel at the bin's middle, in pixels
        print(f"| {BINS_M * b:.0f}-{BINS_M * (b + 1):.0f} m | {np.median(e):.2f} px | {100 * within:.0f} % | "
              f"{100 * counts[b][0] / max(counts[b][1], 1):.0f} % |")


if __name__ == "__main__":
    main()
