"""Speed and accuracy of the stereo depth stage (``reliocc.stereo``) on pairs of the default synthetic world.

Pairs: cameras 2 (left, P2) and 3 (right, P3) of ``--frames`` frames (5, 15, 25, ...) of train and
val sequences 0 and 1 of params.yaml's synthetic world, rendered as ``reliocc data generate`` writes
them (each camera its own sensor-noise stream) at ``data.synthetic`` size (610 x 185) and at the
models' input size ``data.image_size`` (320 x 96).
Reference: the rendered depth along camera 2's rays, pixels nearer than 51.2 m (the grid's depth).

1. Speed: milliseconds of one ``stereo_depth`` call (grey conversion, StereoSGBM, depth along the
   ray) on ONE OpenCV thread, wall and process CPU (what an unloaded core takes; this machine's
   cores are shared), medians over ``--repeats`` (>= 15), cells timed round-robin in one run, and
   the fastest wall time (``min ms``, nearest an idle core); with each setting's accuracy over all
   pairs of that size. The load average before and after the timing is printed.
2. Defaults: one setting changed at a time from ``StereoSettings()``, accuracy on the train and
   the val pairs (610 x 185) separately: the measurements behind the defaults' docstring.
3. Analytic pairs: the textured planes of ``tests/reliocc/test_stereo.py`` (exact reference depth)
   with the defaults: coverage and relative error per scene.

Accuracy columns: ``cover`` = share of reference pixels with a stereo depth, ``med`` = median
|d - d_ref| / d_ref over those (``reliocc.stereo.summary``), ``w5`` = share of reference pixels
within 5 %, ``>20%`` = share of the covered pixels off by more than 20 %, ``sky`` = share of the
valid stereo pixels where the rendered depth is none (sky: a depth that should not be there).

Run: ``.venv/bin/python benchmarks/bench_stereo.py [--repeats R] [--frames N] [--params P]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import os
import statistics
import sys
import time
from pathlib import Path

import cv2
import numpy as np

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import yaml  # noqa: E402

from reliocc.data.synthetic.config import SENSOR_STREAMS, SyntheticConfig, sequence_rng  # noqa: E402
from reliocc.data.synthetic.render import Renderer  # noqa: E402
from reliocc.data.synthetic.rig import kitti_calib  # noqa: E402
from reliocc.data.synthetic.writer import build_sequence_world  # noqa: E402
from reliocc.stereo.depth import stereo_depth  # noqa: E402
from reliocc.stereo.diagnostics import depth_errors, summary  # noqa: E402
from reliocc.stereo.settings import StereoSettings  # noqa: E402

MAX_RANGE_M = 51.2
Pair = tuple[np.ndarray, np.ndarray, np.ndarray]  # left, right, reference depth


def world_config(params_path: str) -> tuple[SyntheticConfig, tuple[int, int]]:
    """The synthetic world of params.yaml (``data.synthetic``, its dataclass's keys) and ``data.image_size``.

    Read with yaml, not the pipeline's loader, so the benchmark depends on the library only.
    """
    with open(params_path) as f:
        data = yaml.safe_load(f)["data"]
    keys = {field.name for field in dataclasses.fields(SyntheticConfig)}
    values = {k: tuple(v) if isinstance(v, list) else v for k, v in data["synthetic"].items() if k in keys}
    return SyntheticConfig(**values), tuple(data["image_size"])


def render_pairs(config: SyntheticConfig, size: tuple[int, int], split: str, frames: int
                 ) -> tuple[list[Pair], np.ndarray, float]:
    """Stereo pairs of sequences 0 and 1 of ``split`` at ``size`` (W, H), rendered as the generator
    writes ``image_2`` / ``image_3`` (each camera's own sensor-noise stream); with K and the baseline."""
    calib = kitti_calib(*size)
    pairs = []
    for sequence in (0, 1):
        renderer = Renderer.for_world(build_sequence_world(config, split, sequence), calib, *size, cameras=(2, 3))
        for frame in range(5, 5 + 10 * frames, 10):
            rngs = {c: sequence_rng(config.seed, split, sequence, SENSOR_STREAMS[c], frame) for c in (2, 3)}
            views = renderer.render_cameras(frame, rngs)
            pairs.append((views[2][0], views[3][0], views[2][1]))
    return pairs, calib.K2, calib.stereo_baseline_m


def accuracy(pairs: list[Pair], K: np.ndarray, baseline: float, settings: StereoSettings) -> dict[str, float]:
    tallies, over, covered, on_sky, valid_pixels = [], 0, 0, 0, 0
    for left, right, reference in pairs:
        depth, valid = stereo_depth(left, right, K, baseline, settings)
        tallies.append(depth_errors(depth, valid, reference, MAX_RANGE_M))
        both = valid & (reference < MAX_RANGE_M)
        over += int((np.abs(depth[both] - reference[both]) > 0.2 * reference[both]).sum())
        covered += int(both.sum())
        on_sky += int((valid & ~np.isfinite(reference)).sum())
        valid_pixels += int(valid.sum())
    out = summary(tallies)
    out["over_20pct"] = over / covered if covered else float("nan")
    out["on_sky"] = on_sky / valid_pixels if valid_pixels else float("nan")
    return out


def _cells(a: dict[str, float]) -> str:
    return (f"{a['coverage']:6.3f} {100 * a['median_relative_error']:5.2f}% {a['within_5pct']:6.3f} "
            f"{a['over_20pct']:6.3f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--repeats", type=int, default=15)
    ap.add_argument("--frames", type=int, default=6, help="frames per sequence (2 sequences per split)")
    ap.add_argument("--params", default=str(ROOT / "params.yaml"))
    args = ap.parse_args()
    config, small = world_config(args.params)
    full = (config.image_width, config.image_height)
    cv2.setNumThreads(1)
    print(f"bench_stereo  {time.strftime('%Y-%m-%d %H:%M')}  {os.cpu_count()} shared cores, load average "
          + " / ".join(f"{x:.2f}" for x in os.getloadavg()) + " (1 / 5 / 15 min)")
    base = StereoSettings()
    data = {}
    for size in (full, small):
        for split in ("train", "val"):
            data[size, split] = render_pairs(config, size, split, args.frames)
    n_pairs = len(data[full, "train"][0])

    timed = {
        "default (sgbm_3way, block 5)": (full, base),
        "mode sgbm": (full, dataclasses.replace(base, mode="sgbm")),
        "mode hh": (full, dataclasses.replace(base, mode="hh")),
        "mode hh4": (full, dataclasses.replace(base, mode="hh4")),
        "block 3": (full, dataclasses.replace(base, block_size=3)),
        "block 7": (full, dataclasses.replace(base, block_size=7)),
        "notes/stereo.md (P 200/800, cap 63, speckle 50)": (full, dataclasses.replace(
            base, p1=200, p2=800, pre_filter_cap=63, speckle_window_size=50)),
        "default": (small, base),
        "48 disparities": (small, dataclasses.replace(base, num_disparities=48)),
        "32 disparities (min_depth_m 3.3)": (small, dataclasses.replace(base, num_disparities=32, min_depth_m=3.3)),
    }
    wall: dict[str, list[float]] = {k: [] for k in timed}
    cpu: dict[str, list[float]] = {k: [] for k in timed}
    load_before = os.getloadavg()[0]
    for r in range(args.repeats):
        for name, (size, settings) in timed.items():
            pairs, K, baseline = data[size, ("train", "val")[r % 2]]
            left, right, _ = pairs[(r // 2) % len(pairs)]
            w, c = time.perf_counter(), time.process_time()
            stereo_depth(left, right, K, baseline, settings)
            wall[name].append((time.perf_counter() - w) * 1e3)
            cpu[name].append((time.process_time() - c) * 1e3)
    load_after = os.getloadavg()[0]

    print(f"OpenCV {cv2.__version__}, {cv2.getNumThreads()} thread; {args.repeats} repeats; "
          f"{2 * n_pairs} pairs per size (train + val), reference < {MAX_RANGE_M} m; "
          f"load average {load_before:.1f} on {os.cpu_count()} cores before timing, {load_after:.1f} after")
    hits = np.concatenate([ref[np.isfinite(ref)] for split in ("train", "val") for _, _, ref in data[full, split][0]])
    K, baseline = data[full, "train"][1:]
    reach = K[0, 0] * baseline / base.max_disparity
    print(f"{full[0]}x{full[1]}: f*B = {K[0, 0] * baseline:.1f} px m, {base.num_disparities} disparities reach "
          f"{reach:.2f} m; nearest rendered depth {hits.min():.2f} m, {np.mean(hits < reach):.2%} of the hits "
          f"nearer than {reach:.2f} m, {np.mean(hits < 4.0):.2%} nearer than 4 m")
    print(f"{'setting':48s} {'size':>8s} {'wall ms':>8s} {'cpu ms':>7s} {'min ms':>7s} {'cover':>6s} {'med':>6s} "
          f"{'w5':>6s} {'>20%':>6s} {'sky':>6s}")
    for name, (size, settings) in timed.items():
        pairs = data[size, "train"][0] + data[size, "val"][0]
        K, baseline = data[size, "train"][1:]
        a = accuracy(pairs, K, baseline, settings)
        print(f"{name:48s} {size[0]:>4d}x{size[1]:<3d} {statistics.median(wall[name]):8.1f} "
              f"{statistics.median(cpu[name]):7.1f} {min(wall[name]):7.1f} {_cells(a)} {a['on_sky']:6.3f}")

    variants = {
        "default": base,
        "mode sgbm": dataclasses.replace(base, mode="sgbm"),
        "mode hh4": dataclasses.replace(base, mode="hh4"),
        "block 3": dataclasses.replace(base, block_size=3),
        "block 7": dataclasses.replace(base, block_size=7),
        "p1/p2 200/800 (8/32 x 5^2)": dataclasses.replace(base, p1=200, p2=800),
        "p1/p2 400/1600": dataclasses.replace(base, p1=400, p2=1600),
        "pre_filter_cap 15": dataclasses.replace(base, pre_filter_cap=15),
        "pre_filter_cap 63": dataclasses.replace(base, pre_filter_cap=63),
        "uniqueness 5": dataclasses.replace(base, uniqueness_ratio=5),
        "uniqueness 15": dataclasses.replace(base, uniqueness_ratio=15),
        "speckle window 0 (off)": dataclasses.replace(base, speckle_window_size=0),
        "speckle window 50": dataclasses.replace(base, speckle_window_size=50),
        "speckle window 200": dataclasses.replace(base, speckle_window_size=200),
        "disp12_max_diff -1 (off)": dataclasses.replace(base, disp12_max_diff=-1),
        "disp12_max_diff 2": dataclasses.replace(base, disp12_max_diff=2),
        "48 disparities (min_depth_m 4.1)": dataclasses.replace(base, num_disparities=48, min_depth_m=4.1),
        "80 disparities": dataclasses.replace(base, num_disparities=80),
    }
    print(f"\none change from the defaults, {full[0]}x{full[1]}, {n_pairs} train / {n_pairs} val pairs")
    print(f"{'setting':34s} | {'train: cover':>12s} {'med':>6s} {'w5':>6s} {'>20%':>6s} | {'val: cover':>10s} "
          f"{'med':>6s} {'w5':>6s} {'>20%':>6s}")
    for name, settings in variants.items():
        cells = [_cells(accuracy(*data[full, split], settings)) for split in ("train", "val")]
        print(f"{name:34s} |       {cells[0]} |     {cells[1]}")
    analytic_table()


def analytic_table() -> None:
    """Section 3: the test suite's analytic scenes, measured rather than asserted."""
    from tests.reliocc.test_stereo import B, K, MARGIN, fronto, ground, make_pair, occluded_in_right, reference_depth

    base = StereoSettings()

    def row(name: str, depth: np.ndarray, valid: np.ndarray, ref: np.ndarray, region: np.ndarray) -> None:
        keep = region & valid & np.isfinite(ref)
        err = np.abs(depth[keep] - ref[keep]) / ref[keep]
        stats = f"{np.median(err) * 100:6.2f}% {np.percentile(err, 95) * 100:6.2f}%" if err.size else f"{'-':>7s} {'-':>7s}"
        print(f"{name:46s} {region.sum():7d} {valid[region].mean():6.3f} {stats}")

    print("\nanalytic pairs (tests/reliocc/test_stereo.py), defaults, 610x185, columns >= "
          f"{MARGIN} unless said")
    print(f"{'scene / region':46s} {'pixels':>7s} {'valid':>6s} {'med':>7s} {'p95':>7s}")
    right_of_band = np.zeros((185, 610), bool)
    right_of_band[:, MARGIN:] = True
    for z in (5.3, 11.0, 20.0):
        left, right, ref = make_pair([fronto(z)], seed=int(10 * z))
        row(f"plane facing the cameras, {z:g} m, d {K[0, 0] * B / z:.1f} px",
            *stereo_depth(left, right, K, B, base), ref, right_of_band)
    left, right, ref = make_pair([ground()], seed=7)
    depth, valid = stereo_depth(left, right, K, B, base)
    for low, high in ((6, 15), (15, 25), (25, 40)):
        row(f"road 1.65 m below, {low}-{high} m", depth, valid, ref, right_of_band & (ref >= low) & (ref < high))
    planes = [fronto(20.0), fronto(8.0, low=(1.0, -1.5), high=(3.4, 1.0))]
    left, right, ref = make_pair(planes, seed=3)
    occluded = occluded_in_right(planes)
    box = np.isclose(ref, reference_depth([planes[1]]))
    for name, settings in (("", base), (", no LR check", dataclasses.replace(base, disp12_max_diff=-1))):
        depth, valid = stereo_depth(left, right, K, B, settings)
        row(f"box at 8 m: box{name}", depth, valid, ref, box)
        row(f"box at 8 m: wall at 20 m{name}", depth, valid, ref, right_of_band & ~box & ~occluded)
        row(f"box at 8 m: wall hidden from right{name}", depth, valid, ref, occluded)
    for z in (2.5, 100.0):
        left, right, ref = make_pair([fronto(z)], seed=1)
        row(f"plane at {z:g} m (outside 3.02..60 m)", *stereo_depth(left, right, K, B, base), ref,
            right_of_band)


if __name__ == "__main__":
    main()
