"""Speed of the data part: the synthetic generator's pieces and the dataset's sample loading.

Prints one table, rows timed round-robin in one run, medians over ``--repeats``, with wall and
process-CPU milliseconds (CPU is what an unloaded core takes; this machine's 2 cores are shared):

- ``render frame``: one camera frame of a default-profile sequence (ray casting, shading, noise);
- ``cast, small boxes batched`` vs ``cast, one box at a time``: the exact ray cast of that frame,
  with the vectorised pass for boxes covering <= 64 pixels (what the renderer uses) and without;
- ``lidar scan``: the four range images of one sensor pose (the sweep casts ~20 per sequence);
- ``ground truth / sequence``: voxels, invalid mask and scan occupancy of one default sequence;
- ``downsample 256x256x32 1:2``: the SemanticKITTI rule on a full-size real grid;
- ``dataset sample``: one ``OccupancyDataset`` item (5 frames resized to data.image_size + labels),
  read from a generated tiny tree.

Run: ``.venv/bin/python benchmarks/bench_data.py [--repeats R] [--params P]``.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline.params import load_params  # noqa: E402
from pipeline.params.data import DataParams  # noqa: E402
from reliocc.data.dataset import OccupancyDataset  # noqa: E402
from reliocc.data.downsample import downsample_labels  # noqa: E402
from reliocc.data.synthetic.config import SyntheticConfig  # noqa: E402
from reliocc.data.synthetic.writer import generate_dataset  # noqa: E402
from reliocc.data.synthetic import raycast  # noqa: E402
from reliocc.data.synthetic.labels import label_frames  # noqa: E402
from reliocc.data.synthetic.lidar import LidarSpec, Scanner  # noqa: E402
from reliocc.data.synthetic.render import Renderer  # noqa: E402
from reliocc.data.synthetic.rig import camera_view, kitti_calib  # noqa: E402
from reliocc.data.synthetic.writer import build_sequence_world  # noqa: E402


def _timed(fn) -> tuple[float, float]:
    w, c = time.perf_counter(), time.process_time()
    fn()
    return (time.perf_counter() - w) * 1000, (time.process_time() - c) * 1000


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=5)
    ap.add_argument("--params", default=str(ROOT / "params.yaml"))
    args = ap.parse_args()
    params = load_params(args.params, data=DataParams)
    config = params.data.synthetic
    world = build_sequence_world(config, "train", 0)
    frame = config.frames_of("train") // 2
    calib = kitti_calib(config.image_width, config.image_height)
    renderer = Renderer.for_world(world, calib, config.image_width, config.image_height)
    view = camera_view(calib, world.world_from_velo(frame), config.image_width, config.image_height)
    boxes = world.boxes_at(frame)
    grid = config.stored_grid
    lidar = LidarSpec.for_voxel(grid.voxel_size)
    scanner = Scanner(lidar)
    real_labels = np.random.default_rng(0).choice(np.array([0, 0, 0, 9, 13, 15, 255], np.uint8), (256, 256, 32))

    tmp = Path(tempfile.mkdtemp(prefix="bench_data_"))
    tiny = SyntheticConfig(seed=0, sequences={"train": 1, "calib": 0, "val": 0}, frames_per_sequence=6, first_label=1,
                           image_width=config.image_width, image_height=config.image_height, grid=tuple(config.grid))
    generate_dataset(tmp / "tree", tiny)
    ds = OccupancyDataset(tmp / "tree", ["00"], window=params.data.window, image_size=params.data.image_size,
                          grid_downsample=params.data.grid_downsample, cache_labels=False)

    rows = {
        "render frame": lambda: renderer.render(frame, np.random.default_rng(0)),
        "cast, small boxes batched": lambda: raycast.cast(view, boxes, floor_z=world.floor_z),
        "cast, one box at a time": lambda: raycast.cast(view, boxes, floor_z=world.floor_z, small_area=-1),
        "lidar scan (4 faces)": lambda: scanner.ranges(world.static, world.poses[frame]),
        "ground truth / sequence": lambda: list(label_frames(world, grid, config.labelled_frames("train"), lidar,
                                                              fine_step=config.world_voxel)),
        "downsample 256x256x32 1:2": lambda: downsample_labels(real_labels, 2),
        "dataset sample": lambda: ds[1],
    }
    times: dict[str, list[tuple[float, float]]] = {k: [] for k in rows}
    for _ in range(args.repeats):
        for name, fn in rows.items():
            times[name].append(_timed(fn))
    print(f"data benchmarks ({args.repeats} repeats, medians; image {config.image_width}x{config.image_height}, "
          f"grid {'x'.join(map(str, grid.shape))}, {len(boxes)} boxes in view frame)")
    print(f"{'':30s} {'wall ms':>10s} {'cpu ms':>10s}")
    for name, values in times.items():
        print(f"{name:30s} {statistics.median(v[0] for v in values):10.1f} {statistics.median(v[1] for v in values):10.1f}")


if __name__ == "__main__":
    main()
