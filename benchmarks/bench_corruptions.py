"""Speed of every corruption and severity on one CPU thread, for a 1220 x 370 RGB frame (KITTI size).

Prints one table of median milliseconds per frame, side by side in one run:

- ``numpy first``: the first frame of a new sequence (sampling, its per-sequence maps, apply);
- ``numpy next``: a further frame of the same sequence (per-sequence maps cached);
- ``no depth``: a further frame without depth (the depth-free fallback of fog and rain);
- ``torch x16``: the torch backend on a batch of 16 frames, per frame, on CPU (and CUDA when present);
- albumentations 2.0.8's RandomFog / RandomRain / RandomSunFlare, when that package is importable.

All cells are timed round-robin (one call of every cell per repeat), so on a shared machine every
cell sees the same load. Targets on the project's 2-core machine: fog <= 10 ms, rain <= 10 ms,
sunlight <= 8 ms, frame drop <= 1 ms per frame.

Run: ``.venv/bin/python benchmarks/bench_corruptions.py [--repeats N] [--params P]``.
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import cv2
import numpy as np
import torch
import yaml

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

import corruptions  # noqa: E402
from corruptions import torch_ops  # noqa: E402
from pipeline.params.corruptions import CorruptionsParams  # noqa: E402
from tests.corruptions.scene import street_scene  # noqa: E402

HEIGHT, WIDTH = 370, 1220
BATCH = 16


class Cell:
    """One timed call ``fn(i)`` (``i`` = repeat index), reported as ms per ``per`` frames."""

    def __init__(self, fn: Callable[[int], object], per: int = 1, sync: Callable[[], None] | None = None) -> None:
        self.fn, self.per, self.sync, self.times = fn, per, sync, []  # type: ignore[var-annotated]

    def run(self, i: int) -> None:
        start = time.perf_counter()
        self.fn(i)
        if self.sync is not None:
            self.sync()
        self.times.append(time.perf_counter() - start)

    def median_ms(self) -> str:
        return f"{statistics.median(self.times) * 1000.0 / self.per:.2f}"


def corruption_rows(params: CorruptionsParams) -> tuple[list[str], list[tuple[str, list[Cell | None]]]]:
    image, distance, intrinsics = street_scene(HEIGHT, WIDTH)
    frames, depth = image[None], distance[None]
    batch, batch_depth = np.repeat(frames, BATCH, axis=0), np.repeat(depth, BATCH, axis=0)
    devices = ["cpu"] + (["cuda"] if torch.cuda.is_available() else [])
    header = ["condition", "numpy first", "numpy next", "no depth"] + [f"torch x{BATCH} {d}" for d in devices]
    rows: list[tuple[str, list[Cell | None]]] = []
    for condition in params.conditions():
        name, severity = corruptions.parse_condition(condition)
        table = params.severity(name, severity)

        def record_for(sequence: str, n: int = 1, name=name, severity=severity, table=table) -> corruptions.Record:
            return corruptions.sample(name, severity, table, seed=0, sequence=sequence, frames=list(range(n)))

        warm, warm16 = record_for("bench"), record_for("bench", BATCH)
        cells: list[Cell | None] = [
            Cell(lambda i, r=record_for: corruptions.apply(frames, r(f"first-{i}"), depth=depth, intrinsics=intrinsics)),
            Cell(lambda i, w=warm: corruptions.apply(frames, w, depth=depth, intrinsics=intrinsics)),
            Cell(lambda i, w=warm: corruptions.apply(frames, w, intrinsics=intrinsics)),
        ]
        for device in devices:
            x = torch_ops.to_tensor(batch, device)
            d = torch.from_numpy(batch_depth).to(device)
            sync = torch.cuda.synchronize if device == "cuda" else None
            cells.append(Cell(lambda i, x=x, d=d, w=warm16: corruptions.apply_torch(x, w, depth=d, intrinsics=intrinsics), BATCH, sync))
        rows.append((condition, cells))
    return header, rows


def albumentations_rows(width: int) -> list[tuple[str, list[Cell | None]]]:
    """albumentations 2.0.8's weather transforms (its own seeded Compose), when importable."""
    try:
        import albumentations as A
    except ImportError:
        return []
    image = street_scene(HEIGHT, WIDTH)[0]
    transforms = {
        "RandomFog": A.RandomFog(fog_coef_range=(0.3, 1.0), p=1.0),
        "RandomRain": A.RandomRain(p=1.0),
        "RandomSunFlare overlay": A.RandomSunFlare(method="overlay", p=1.0),
        "RandomSunFlare physics": A.RandomSunFlare(method="physics_based", p=1.0),
    }
    rows = []
    for label, transform in transforms.items():
        pipeline = A.Compose([transform], seed=0)
        rows.append((f"albumentations {A.__version__} {label}", [None, Cell(lambda i, p=pipeline: p(image=image))] + [None] * (width - 3)))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeats", type=int, default=21)
    parser.add_argument("--params", type=Path, default=ROOT / "params.yaml")
    args = parser.parse_args()
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    params = CorruptionsParams.model_validate(yaml.safe_load(args.params.read_text())["corruptions"])
    header, rows = corruption_rows(params)
    rows += albumentations_rows(len(header))
    cells = [cell for _, row in rows for cell in row if cell is not None]
    for cell in cells:  # warm-up (imports, caches of the "next" cells)
        cell.fn(-1)
    for i in range(args.repeats):
        for cell in cells:
            cell.run(i)
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else float("nan")
    print(f"median ms per frame, {WIDTH}x{HEIGHT} RGB, 1 thread, {args.repeats} round-robin repeats; torch {torch.__version__}, "
          f"OpenCV {cv2.__version__}, numpy {np.__version__}; load average {load:.1f} on {os.cpu_count()} cores")
    print("| " + " | ".join(header) + " |")
    print("|" + "|".join("---" for _ in header) + "|")
    for label, row in rows:
        print("| " + " | ".join([label] + [c.median_ms() if c is not None else "" for c in row]) + " |")


if __name__ == "__main__":
    main()
