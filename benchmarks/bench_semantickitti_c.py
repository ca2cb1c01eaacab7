"""SemanticKITTI-C at KITTI's size: how fast ``reliocc corrupt tree`` writes it, and how much disk it takes.

    python benchmarks/bench_semantickitti_c.py [--frames 10] [--repeats 3] [--params params.yaml] [--keep DIR]

Renders one val street of our world at 1241 x 376 (both cameras, the generator's own PNGs), then writes
its corrupted trees with ``reliocc.conditions.tree.write_trees`` exactly as ``corrupt tree`` does: every
frame, both cameras, PNG decode and encode included, each image's sha256, the records. Two sources:

- ``rendered``: the world's own depth (``depth_2/``, ``depth_3/``), as on our synthetic trees;
- ``stereo``: the same tree without them, so fog and rain (and snow) take the SGBM depth of each clean
  pair, as on a real SemanticKITTI download.

Prints, per condition (written alone, one process): milliseconds per frame (both cameras) and bytes per
frame; then every condition of ``evaluate.conditions`` at once (the clean frames and their depth read
once for all) with ``--jobs 1`` and ``--jobs 2`` (median of the repeats); and the projection for
sequence 08 (815 frames) with the eight corrupted conditions and clean. Every row gives the wall time and
the CPU time (this process and its workers, user + system): on a shared machine the wall time holds the
other jobs' load, the CPU time much less of it, so the projection is given both ways (measured wall, and
CPU time / 2 for two idle cores).
"""

from __future__ import annotations

import argparse
import resource
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline.params import load_params, read_tree  # noqa: E402
from pipeline.params.corruptions import CorruptionsParams  # noqa: E402
from reliocc.conditions.tree import Condition, write_trees  # noqa: E402
from reliocc.data import semantickitti as sk  # noqa: E402
from reliocc.stereo.settings import StereoSettings  # noqa: E402

SEQUENCE_08_FRAMES = 815


def make_world(folder: Path, frames: int) -> Path:
    """One val street of ``frames`` frames at 1241 x 376 (the generator's default world otherwise)."""
    from reliocc.data.synthetic.config import SyntheticConfig
    from reliocc.data.synthetic.writer import generate_dataset

    config = SyntheticConfig(seed=0, sequences={"train": 0, "calib": 0, "val": 1}, frames_per_sequence=frames,
                             label_every=5, image_width=1241, image_height=376, grid=(64, 64, 8))
    generate_dataset(folder / "world", config, workers=1)
    return folder / "world"


def without_depth(world: Path, folder: Path) -> Path:
    real = folder / "real"
    shutil.copytree(world, real, ignore=shutil.ignore_patterns("depth_*", "manifest.json"))
    return real


def cpu_seconds() -> float:
    """User + system CPU seconds of this process and of its finished children (the ``--jobs`` workers)."""
    own, children = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + children.ru_utime + children.ru_stime


def timed(root: Path, out: Path, conditions: list[Condition], frames: dict, seed: int, stereo: StereoSettings,
          jobs: int, repeats: int) -> tuple[float, float, int]:
    """(median wall seconds, median CPU seconds, bytes of the images written) of writing ``conditions``."""
    wall, cpu = [], []
    for _ in range(repeats):
        shutil.rmtree(out, ignore_errors=True)
        start, start_cpu = time.perf_counter(), cpu_seconds()
        write_trees(root, {c.name: out / c.name for c in conditions}, conditions, frames, seed=seed, stereo=stereo,
                    jobs=jobs)
        wall.append(time.perf_counter() - start)
        cpu.append(cpu_seconds() - start_cpu)
    size = sum(p.stat().st_size for p in out.rglob("*.png"))
    return statistics.median(wall), statistics.median(cpu), size


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--frames", type=int, default=10)
    ap.add_argument("--repeats", type=int, default=3)
    ap.add_argument("--params", type=Path, default=ROOT / "params.yaml")
    ap.add_argument("--keep", type=Path, default=None, help="keep the rendered world here (and reuse it)")
    args = ap.parse_args()
    p = load_params(args.params, corruptions=CorruptionsParams, stereo=StereoSettings)
    names = list((read_tree(args.params).get("evaluate") or {}).get("conditions") or {})
    conditions = [Condition(name=n, corruption=c, severity_name=s, table=t)
                  for n, (c, s, t) in ((n, p.corruptions.condition(n)) for n in names)]
    with tempfile.TemporaryDirectory(prefix="reliocc-bench-skc-") as scratch:
        work = Path(scratch)
        world = args.keep / "world" if args.keep and (args.keep / "world").is_dir() else None
        if world is None:
            start = time.perf_counter()
            world = make_world(args.keep or work, args.frames)
            print(f"rendered {args.frames} frames x 2 cameras at 1241x376 in {time.perf_counter() - start:.0f} s")
        sources = {"rendered": world, "stereo": without_depth(world, work)}
        sequence = sorted(p.name for p in (world / "sequences").iterdir())[0]
        frames = {sequence: sk.folder_frames(world / "sequences" / sequence)}
        n = len(frames[sequence])
        print(f"\n{n} frames of 1241x376, both cameras, PNG I/O and sha256 included; median of {args.repeats}\n")
        print(f"{'source':<9} {'condition':<18} {'wall ms/frame':>13} {'CPU ms/frame':>12} {'MB/frame':>9}")
        per_condition: dict[str, dict[str, tuple[float, float, int]]] = {}
        for label, root in sources.items():
            for condition in conditions:
                wall, cpu, size = timed(root, work / "out", [condition], frames, p.corruptions.seed, p.stereo, 1,
                                        args.repeats)
                per_condition.setdefault(label, {})[condition.name] = (wall, cpu, size)
                print(f"{label:<9} {condition.name:<18} {1000 * wall / n:>13.1f} {1000 * cpu / n:>12.1f} "
                      f"{size / n / 1e6:>9.2f}")
        print(f"\n{'source':<9} {'all conditions':<18} {'jobs':>4} {'wall ms/frame':>13} {'CPU ms/frame':>12}")
        together: dict[tuple[str, int], tuple[float, float]] = {}
        for label, root in sources.items():
            for jobs in (1, 2):
                wall, cpu, _ = timed(root, work / "out", conditions, frames, p.corruptions.seed, p.stereo, jobs,
                                     args.repeats)
                together[(label, jobs)] = (wall, cpu)
                print(f"{label:<9} {len(conditions):>2} conditions{'':<6} {jobs:>4} {1000 * wall / n:>13.1f} "
                      f"{1000 * cpu / n:>12.1f}")
        print(f"\nsequence 08 ({SEQUENCE_08_FRAMES} frames, both cameras, {len(conditions)} conditions incl. clean):")
        for label in sources:
            size = sum(size for _, _, size in per_condition[label].values()) / n * SEQUENCE_08_FRAMES
            wall, cpu = together[(label, 2)]
            print(f"  {label:<9} --jobs 2: {wall / n * SEQUENCE_08_FRAMES / 60:5.1f} min measured, "
                  f"{cpu / 2 / n * SEQUENCE_08_FRAMES / 60:5.1f} min on 2 idle cores (CPU / 2), {size / 1e9:5.2f} GB "
                  f"of images (clean {per_condition[label]['clean'][2] / n * SEQUENCE_08_FRAMES / 1e9:.2f} GB of it)")


if __name__ == "__main__":
    main()
