"""Cost of every condition per KITTI-size frame and per stereo frame PAIR, both backends on CPU, and the noise estimator's accuracy.

Prints three tables in one run.

0. Median milliseconds per 1241 x 376 frame (KITTI's full width, one camera, with its depth), one
   thread (``cv2.setNumThreads(1)``, ``torch.set_num_threads(1)``), opencv backend, for every
   condition and severity of the params file: the optics alone (``sensor_noise: false``) and with
   the sensor noise (the default), the median wall-clock time with its distribution-free 95 %
   interval, the median CPU time of the thread, the median number of minor page faults per call
   (each one costs microseconds in a virtual machine), and the verdict on the target of 10 ms (holds when
   the whole interval is below it); then the sensor model's two pieces alone (the noise-level
   estimate and the noise field). Timed in rounds together with the pair table below, every cell
   once per round in a fresh random order, so the cells see the same load.

1. Median milliseconds per frame pair (``image_2`` + ``image_3``, 610 x 185 RGB each, with their
   depth), one thread, the steady state of a sequence (per-sequence maps cached), side by side:

   - ``opencv``: ``corruptions.apply(..., backend="opencv")`` for both cameras (the reference);
   - ``opencv, no sensor noise``: the same with ``sensor_noise: false`` (what item 2 costs);
   - ``kornia cpu``: ``corruptions.apply(..., backend="kornia", device="cpu")``, uint8 in and out;
   - ``kornia cuda``: the same on CUDA, when torch sees a device.

   All cells are timed in the same rounds (one call of every cell per round, in a fresh random order), so on a
   shared machine every cell sees the same load.

2. The sensor-noise estimator (``corruptions.sensor.estimate_sigma``) on frames with known added
   Gaussian noise: ``estimate / truth - 1`` (truth = sqrt(sigma^2 + 1/12), the rounding included),
   mean of the three channels and two noise draws, for the estimator as shipped (flattest 10 %) and
   with Tai & Yang's share (flattest 90 %, i.e. the 10 % strongest edges dropped). Content: a flat
   grey frame, the test street (piecewise flat), the street with a surface grain, and noise-free
   renders of the project's generator when its API is importable.

With ``--against REV`` the first table is followed by the same frames corrupted by git revision
REV's ``corruptions`` package (a temporary copy imported under another name), timed in the same
rounds, and the ratio per round.

Run: ``.venv/bin/python benchmarks/bench_corruptions.py [--repeats N] [--params P] [--kitti-only] [--against REV]``.
"""

from __future__ import annotations

import argparse
import dataclasses
import math
import os
import random
import resource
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
KITTI_HEIGHT, KITTI_WIDTH = 376, 1241
TARGET_MS = 10.0
SIGMAS = (1.0, 2.0, 4.0, 8.0)
DRAWS = 6  # noise draws per estimator cell (one draw of a 610 x 185 frame scatters by about 1 %)


class Cell:
    """One timed call ``fn()``: wall-clock and this thread's CPU time per call, reported as medians in ms."""

    def __init__(self, fn: Callable[[], object], sync: Callable[[], None] | None = None) -> None:
        self.fn, self.sync, self.times, self.cpu, self.faults = fn, sync, [], [], []  # type: ignore[var-annotated]

    def run(self) -> None:
        faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
        start, cpu = time.perf_counter(), time.thread_time()
        self.fn()
        if self.sync is not None:
            self.sync()
        self.times.append(time.perf_counter() - start)
        self.cpu.append(time.thread_time() - cpu)
        self.faults.append(resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults)

    def faults_per_call(self) -> str:
        return f"{statistics.median(self.faults):.0f}"

    def median_ms(self) -> str:
        return f"{statistics.median(self.times) * 1000.0:.2f}"

    def interval_ms(self) -> str:
        """``median [low, high]``: the median wall-clock ms and its distribution-free 95 % interval."""
        lo, mid, hi = median_interval(self.times)
        return f"{mid * 1e3:.2f} [{lo * 1e3:.2f}, {hi * 1e3:.2f}]"

    def cpu_ms(self) -> str:
        return f"{statistics.median(self.cpu) * 1000.0:.2f}"

    def verdict(self, limit_s: float) -> str:
        """``holds`` / ``MISSED`` / ``not resolved`` for ``median <= limit`` from the median's 95 % interval."""
        lo, _, hi = median_interval(self.times)
        return "holds" if hi <= limit_s else "MISSED" if lo > limit_s else "not resolved"


def ratio_interval(before: Cell, after: Cell) -> str:
    """``median [low, high]`` of after / before thread CPU time, round by round (robust to the machine's load)."""
    lo, mid, hi = median_interval([b / a for a, b in zip(before.cpu, after.cpu)])
    return f"{mid:.2f} [{lo:.2f}, {hi:.2f}]"


def median_interval(values: list[float]) -> tuple[float, float, float]:
    """(low, median, high): the median and its distribution-free 95 % interval (order statistics
    k and n - 1 - k, k = floor((n - 1.96 sqrt n) / 2))."""
    ordered = sorted(values)
    n = len(ordered)
    k = max(0, math.floor((n - 1.96 * math.sqrt(n)) / 2))
    return ordered[k], statistics.median(ordered), ordered[n - 1 - k]


def load_average() -> str:
    """``os.getloadavg()``: processes running or waiting over the last 1, 5 and 15 minutes."""
    return " / ".join(f"{x:.2f}" for x in os.getloadavg()) if hasattr(os, "getloadavg") else "n/a"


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


def kitti_rows(tables: dict[str, dict[str, Any]]) -> tuple[list[str], list[tuple[str, list[Cell | None]]]]:
    """One row per condition: one 1241 x 376 frame with its depth, optics alone and with the sensor noise."""
    frame, depth, k = street_scene(KITTI_HEIGHT, KITTI_WIDTH)
    frames, depth = frame[None], depth[None]
    header = ["condition (ms per 1241x376 frame)", "optics alone", "with sensor noise"]
    rows = []
    for name, by_sev in tables.items():
        for sev, table in by_sev.items():
            full = corruptions.sample(name, sev, table, seed=0, sequence="bench", frames=[0])
            optics = full
            if hasattr(table, "sensor_noise"):
                optics = corruptions.sample(name, sev, dataclasses.replace(table, sensor_noise=False), seed=0,
                                            sequence="bench", frames=[0])

            def one(record: corruptions.Record) -> None:
                corruptions.apply(frames, record, depth=depth, intrinsics=k)

            cells: list[Cell | None] = [Cell(lambda r=optics: one(r)), Cell(lambda r=full: one(r)) if optics is not full else None]
            rows.append((f"{name}-{sev}", cells))
    return header, rows


def import_revision(revision: str) -> Any:
    """The ``corruptions`` package of git ``revision``, imported as ``corruptions_<revision>`` (a temporary copy
    with its imports renamed), to time it side by side with the working tree's."""
    import re
    import subprocess
    import tarfile
    import tempfile

    name = "corruptions_" + re.sub(r"\W", "_", revision)
    folder = Path(tempfile.mkdtemp(prefix="bench_corruptions_"))
    archive = subprocess.run(["git", "-C", str(ROOT), "archive", revision, "corruptions"], capture_output=True, check=True).stdout
    with tarfile.open(fileobj=__import__("io").BytesIO(archive)) as tar:
        tar.extractall(folder, filter="data")
    (folder / "corruptions").rename(folder / name)
    for path in (folder / name).glob("*.py"):
        text = re.sub(r"\b(from|import) corruptions\b", rf"\1 {name}", path.read_text())
        path.write_text(re.sub(r'"corruptions\.', f'"{name}.', text))
    sys.path.insert(0, str(folder))
    return __import__(name)


def against_rows(revision: str, tables: dict[str, dict[str, Any]]) -> list[tuple[str, Cell, Cell]]:
    """Per condition: the working tree's and ``revision``'s opencv backend on one 1241 x 376 frame with noise."""
    old = import_revision(revision)
    frame, depth, k = street_scene(KITTI_HEIGHT, KITTI_WIDTH)
    frames, depth = frame[None], depth[None]
    section = yaml.safe_load((ROOT / "params.yaml").read_text())["corruptions"]
    rows = []
    for name, by_sev in tables.items():
        if name not in old.names():
            continue
        for sev, table in by_sev.items():
            new_record = corruptions.sample(name, sev, table, seed=0, sequence="bench", frames=[0])
            old_record = old.sample(name, sev, old.severity_from_mapping(name, section[name][sev]), seed=0, sequence="bench", frames=[0])
            rows.append((f"{name}-{sev}",
                         Cell(lambda r=old_record: old.apply(frames, r, depth=depth, intrinsics=k)),
                         Cell(lambda r=new_record: corruptions.apply(frames, r, depth=depth, intrinsics=k))))
    return rows


def noise_cells() -> dict[str, Cell]:
    """The sensor model's own pieces on one 1241 x 376 frame: the level estimate and the field."""
    frame = street_scene(KITTI_HEIGHT, KITTI_WIDTH)[0]
    return {
        "estimate_sigma (noise level)": Cell(lambda: sensor.estimate_sigma(frame)),
        "noise_bytes + one lookup per value (field)": Cell(
            lambda: [sensor.scaled_field(plane, 2.0) for plane in sensor.noise_bytes(7, KITTI_HEIGHT, KITTI_WIDTH)]),
    }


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
                estimate = np.mean([sensor.estimate_sigma(noisy(clean, sigma, s)).mean() for s in range(DRAWS)])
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
    parser.add_argument("--kitti-only", action="store_true", help="Only the 1241x376 table (no pair or estimator table).")
    parser.add_argument("--against", metavar="REV", help="Also time git revision REV's corruptions package side by side "
                        "(1241x376 with noise, ratio per round).")
    args = parser.parse_args()
    torch.set_num_threads(1)
    cv2.setNumThreads(1)
    tables = levels(args.params)
    kitti_header, kitti = kitti_rows(tables)
    pieces = noise_cells()
    header, rows = ([], []) if args.kitti_only else pair_rows(tables)
    against = against_rows(args.against, tables) if args.against else []
    cells = [cell for _, row in kitti + rows for cell in row if cell is not None] + list(pieces.values())
    cells += [cell for _, old, new in against for cell in (old, new)]
    before = load_average()
    for cell in cells:  # warm-up (imports, caches of the per-sequence maps)
        cell.fn()
    shuffle = random.Random(0)
    for _ in range(args.repeats):  # every cell once per round, in a fresh random order each round
        shuffle.shuffle(cells)
        for cell in cells:
            cell.run()
    versions = f"OpenCV {cv2.__version__}, numpy {np.__version__}; load average {before} before, {load_average()} after, {os.cpu_count()} cores"
    print(f"ms per {KITTI_WIDTH}x{KITTI_HEIGHT} frame (one camera + depth, the test street), opencv backend, 1 thread, "
          f"{args.repeats} rounds (random order per round): median wall-clock [95 % interval], median thread CPU; {versions}")
    kitti_table = []
    for label, (optics, full) in kitti:
        worst = full if full is not None else optics
        kitti_table.append([label, optics.interval_ms(), full.interval_ms() if full is not None else "",
                            worst.cpu_ms(), worst.faults_per_call(), worst.verdict(TARGET_MS / 1000.0)])
    print(table([*kitti_header, "CPU ms (all of it)", "page faults", f"<= {TARGET_MS:g} ms"], kitti_table))
    print()
    print(table(["sensor model piece (ms per 1241x376 frame)", "wall-clock", "CPU"],
                [[label, cell.interval_ms(), cell.cpu_ms()] for label, cell in pieces.items()]))
    if against:
        print()
        print(table(["condition (1241x376, with noise)", f"{args.against} wall ms", "now wall ms", f"{args.against} CPU ms",
                     "now CPU ms", "now / then CPU, median per round [95 %]"],
                    [[label, old.median_ms(), new.median_ms(), old.cpu_ms(), new.cpu_ms(), ratio_interval(old, new)]
                     for label, old, new in against]))
    if args.kitti_only:
        return
    print()
    print(f"median ms per stereo frame pair (2 x {WIDTH}x{HEIGHT} RGB + depth), 1 thread, the same {args.repeats} "
          f"rounds; torch {torch.__version__}, kornia {__import__('kornia').__version__}")
    print(table(header, [[label] + [c.median_ms() if c is not None else "" for c in row] for label, row in rows]))
    print()
    print(f"noise estimator: estimate / truth - 1 at {WIDTH}x{HEIGHT}, shipped = flattest {sensor.FLAT_FRACTION:.0%} of pixels")
    print(table(*estimator_rows()))


if __name__ == "__main__":
    main()
