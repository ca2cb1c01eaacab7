"""Cost of every condition on a stereo frame PAIR, both backends on CPU, and the noise estimator's accuracy.

Prints two tables in one run.

1. Median milliseconds per frame pair (``image_2`` + ``image_3``, 610 x 185 RGB each, with their
   depth), one thread, the steady state of a sequence (per-sequence maps cached), side by side:

   - ``opencv``: ``corruptions.apply(..., backend="opencv")`` for both cameras (the reference);
   - ``opencv, no sensor noise``: the same with ``sensor_noise: false`` (what item 2 costs);
   - ``kornia cpu``: ``corruptions.apply(..., backend="kornia", device="cpu")``, uint8 in and out;
   - ``kornia cuda``: the same on CUDA, when torch sees a device.

   All cells are timed round-robin (one call of every cell per repeat), so on a shared machine every
   cell sees the same load.

2. The sensor-noise estimator (``corruptions.sensor.estimate_sigma``) on frames with known added
   Gaussian noise: ``estimate / truth - 1`` (truth = sqrt(sigma^2 + 1/12), the rounding included),
   mean of the three channels and two noise draws, for the estimator as shipped (flattest 10 %) and
   with Tai & Yang's share (flattest 90 %, i.e. the 10 % strongest edges dropped). Content: a flat
   grey frame, the test street (piecewise flat), the street with a surface grain, and noise-free
   renders of the project's generator when its API is importable.

Run: ``.venv/bin/python benchmarks/bench_corruptions.py [--repeats N] [--params P]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import cv2
import numpy as np
import torch
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import corruptions  # noqa: E402
from corruptions import sensor  # noqa: E402
from tests.corruptions.scene import stereo_street, street_scene  # noqa: E402

HEIGHT, WIDTH = 185, 610
SIGMAS = (1.0, 2.0, 4.0, 8.0)


class Cell:
    """One timed call ``fn()``, reported as the median ms per call."""

    def __init__(self, fn: Callable[[], object], sync: Callable[[], None] | None = None) -> None:
        self.fn, self.sync, self.times = fn, sync, []  # type: ignore[var-annotated]

    def run(self) -> None:
        start = time.perf_counter()
        self.fn()
        if self.sync is not None:
            self.sync()
        self.times.append(time.perf_counter() - start)

    def median_ms(self) -> str:
        return f"{statistics.median(self.times) * 1000.0:.2f}"


def levels(path: Path) -> dict[str, dict[str, Any]]:
    """``{corruption: {severity: table}}`` of a params file, through the library alone."""
    section = yaml.safe_load(path.read_text())["corruptions"]
    return {name: {s: corruptions.severity_from_mapping(name, v) for s, v in section[name].items()} for name in corruptions.names()}


def pair_rows(tables: dict[str, dict[str, Any]]) -> tuple[list[str], list[tuple[str, list[Cell | None]]]]:
    """One row per condition: the cost of corrupting both cameras of one stored frame."""
    pair = stereo_street(1, HEIGHT, WIDTH)
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    header = ["condition (ms per pair)", "opencv", "opencv, no sensor noise"] + [f"kornia {d}" for d in devices]
    conditions = [("clean", "none", corruptions.CleanSeverity())]
    conditions += [(name, sev, table) for name, by_sev in tables.items() for sev, table in by_sev.items()]
    rows = []
    for name, sev, table in conditions:
        rig = corruptions.sample_rig(name, sev, table, seed=0, sequence="bench", frames=[0])
        quiet = rig
        if hasattr(table, "sensor_noise"):
            table_q = dataclasses.replace(table, sensor_noise=False)
            quiet = corruptions.sample_rig(name, sev, table_q, seed=0, sequence="bench", frames=[0])

        def both(records: dict[str, corruptions.Record], backend: str, device: str | None = None) -> None:
            for camera, (frames, depth, k) in pair.items():
                corruptions.apply(frames, records[camera], depth=depth, intrinsics=k, backend=backend, device=device)

        cells: list[Cell | None] = [
            Cell(lambda r=rig: both(r, "opencv")),
            Cell(lambda r=quiet: both(r, "opencv")) if quiet is not rig else None,
        ]
        for device in devices:
            sync = torch.cuda.synchronize if device == "cuda" else None
            cells.append(Cell(lambda r=rig, d=device: both(r, "kornia", d), sync))
        label = "clean" if name == "clean" else f"{name}-{sev}"
        rows.append((label, cells))
    return header, rows


def noisy(clean: np.ndarray, sigma: float, seed: int) -> np.ndarray:
    rng = np.random.Generator(np.random.PCG64(seed))
    return np.clip(np.rint(clean.astype(np.float64) + rng.normal(0.0, sigma, clean.shape)), 0, 255).astype(np.uint8)


def clean_renders() -> dict[str, np.ndarray]:
    """Noise-free renders (val sequence 0, frames 0 and 4, left camera) of the project's generator, if importable."""
    try:
        from reliocc.data.synthetic.config import SyntheticConfig
        from reliocc.data.synthetic.render import Renderer
        from reliocc.data.synthetic.rig import kitti_calib
        from reliocc.data.synthetic.writer import build_sequence_world

        config = SyntheticConfig(seed=0, sequences={"train": 0, "calib": 0, "val": 1}, frames_per_sequence=8,
                                 label_every=5, image_width=WIDTH, image_height=HEIGHT, grid=(64, 64, 8))
        world = build_sequence_world(config, "val", 0)
        world = dataclasses.replace(world, lighting=dataclasses.replace(world.lighting, noise_sigma=0.0))
        renderer = Renderer.for_world(world, kitti_calib(WIDTH, HEIGHT), WIDTH, HEIGHT)
        return {f"render frame {f} (noise-free)": renderer.render(f, np.random.default_rng(0))[0] for f in (0, 4)}
    except Exception as exc:  # noqa: BLE001 - the generator is another package; the table says why it is missing
        print(f"(renders skipped: {type(exc).__name__}: {exc})".splitlines()[0])
        return {}


def estimator_rows() -> tuple[list[str], list[list[str]]]:
    contents = {
        "flat grey 128": np.full((HEIGHT, WIDTH, 3), 128, np.uint8),
        "street, piecewise flat": street_scene(HEIGHT, WIDTH, noise_sigma=0.0)[0],
        "street + grain 0.1": street_scene(HEIGHT, WIDTH, noise_sigma=0.0, texture=0.1)[0],
        "street + grain 0.2": street_scene(HEIGHT, WIDTH, noise_sigma=0.0, texture=0.2)[0],
        **clean_renders(),
    }
    shipped = sensor.FLAT_FRACTION
    header = ["content", *(f"sigma {s:g}" for s in SIGMAS), *(f"sigma {s:g}, keep 90 %" for s in SIGMAS)]
    rows = []
    for label, clean in contents.items():
        row = [label]
        for fraction in (shipped, 0.9):
            sensor.FLAT_FRACTION = fraction
            for sigma in SIGMAS:
                truth = math.sqrt(sigma**2 + 1.0 / 12.0)
                estimate = np.mean([sensor.estimate_sigma(noisy(clean, sigma, s)).mean() for s in range(2)])
                row.append(f"{estimate / truth - 1.0:+.1%}")
        sensor.FLAT_FRACTION = shipped
        rows.append(row)
    return header, rows


def table(header: list[str], rows: list[list[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---" for _ in header) + "|"]
    lines += ["| " + " | ".join(row) + " |" for row in rows]
    return "\n".join(lines)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=21)
    parser.add_argument("--params", type=Path, default=ROOT / "params.yaml")
    args = parser.parse_args()
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    header, rows = pair_rows(levels(args.params))
    cells = [cell for _, row in rows for cell in row if cell is not None]
    for cell in cells:  # warm-up (imports, caches of the per-sequence maps)
        cell.fn()
    for _ in range(args.repeats):
        for cell in cells:
            cell.run()
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"median ms per stereo frame pair (2 x {WIDTH}x{HEIGHT} RGB + depth), 1 thread, {args.repeats} round-robin "
          f"repeats; torch {torch.__version__}, kornia {__import__('kornia').__version__}, OpenCV {cv2.__version__}, "
          f"numpy {np.__version__}; load average {load:.1f} on {os.cpu_count()} cores")
    print(table(header, [[label] + [c.median_ms() if c is not None else "" for c in row] for label, row in rows]))
    print()
    print(f"noise estimator: estimate / truth - 1 at {WIDTH}x{HEIGHT}, shipped = flattest {sensor.FLAT_FRACTION:.0%} of pixels")
    print(table(*estimator_rows()))


if __name__ == "__main__":
    main()
