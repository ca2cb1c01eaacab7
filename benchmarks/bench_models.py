"""Speed of the models on the default profile, side by side in one run (medians).

    .venv/bin/python benchmarks/bench_models.py [--params params.yaml] [--threads 2] [--steps 8] [--runs 8]

Rows:
- training step (forward + loss + backward + AdamW) of each online model, ratio to the baseline
  (target: ReliOcc <= 1.5);
- inference per sample of the plain pass: ReliOcc (uncertainty head skipped, as evaluated) vs the
  baseline (target 1.00 within noise), and with sigma computed;
- MC dropout with K = models.online.mcd.test_samples (paper: 40) passes;
- the baseline followed by each offline calibrator (target <= 1.05), when reliocc.calibration
  and its params are available (otherwise the row says why it was skipped).

Inputs are random images with KITTI geometry at ``data.image_size``, T = window + 1 frames and the
model grid (``data.synthetic.grid`` / ``data.grid_downsample``): the cost does not depend on
the pixel values. Run on an otherwise idle machine: the 2 cores are shared.
"""

from __future__ import annotations

import argparse
import statistics
import sys
import time
from pathlib import Path
from types import SimpleNamespace

import torch

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline.params import load_params  # noqa: E402
from reliocc.classes import NUM_CLASSES  # noqa: E402
from reliocc.data.grid import VoxelGrid  # noqa: E402
from reliocc.losses.objective import Objective
from reliocc.models.factory import build_model

TR = torch.tensor(
    [[-0.001858, -0.999966, -0.008040, -0.004784], [-0.006481, 0.008052, -0.999947, -0.073374],
     [0.999977, -0.001806, -0.006496, -0.333997], [0.0, 0.0, 0.0, 1.0]]
)


VALID_FRACTION = 0.41
"""Share of valid (label != 255) voxels in the default synthetic split: the uncertainty losses
work on valid voxels only, so their cost scales with it."""


def make_batch(batch: int, frames: int, width: int, height: int, grid: VoxelGrid, seed: int = 0) -> SimpleNamespace:
    g = torch.Generator().manual_seed(seed)
    sx, sy = width / 1241.0, height / 376.0
    K = torch.tensor([[707.09 * sx, 0, (601.89 + 0.5) * sx - 0.5], [0, 707.09 * sy, (183.11 + 0.5) * sy - 0.5], [0, 0, 1.0]])
    v2c = []
    for t in range(frames):
        shift = torch.eye(4)
        shift[0, 3] = float(frames - 1 - t)
        v2c.append(TR @ shift)
    labels = torch.randint(0, NUM_CLASSES, (batch, *grid.shape), generator=g)
    labels[torch.rand(labels.shape, generator=g) >= VALID_FRACTION] = 255
    return SimpleNamespace(
        images=torch.rand(batch, frames, 3, height, width, generator=g),
        intrinsics=K.expand(batch, 3, 3).clone(),
        velo_to_cam=torch.stack(v2c).expand(batch, frames, 4, 4).clone(),
        labels=labels,
    )


def median_time(fn, runs: int, warmup: int = 2) -> float:
    for _ in range(warmup):
        fn()
    times = []
    for _ in range(runs):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return statistics.median(times)


def interleaved_medians(fns: dict[str, object], runs: int, warmup: int = 2) -> dict[str, float]:
    """Median seconds of each callable, timed in alternation so that machine noise hits all alike."""
    for fn in fns.values():
        for _ in range(warmup):
            fn()
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(runs):
        for name, fn in fns.items():
            start = time.perf_counter()
            fn()
            times[name].append(time.perf_counter() - start)
    return {name: statistics.median(t) for name, t in times.items()}


def train_step_time(name: str, p, grid: VoxelGrid, batch: SimpleNamespace, steps: int) -> float:
    model = build_model(name, p.models.architecture.model_dump(), grid, method=p.models.online[name].model_dump()).train()
    objective = Objective(model, torch.rand(NUM_CLASSES) + 0.5)
    optimiser = torch.optim.AdamW(model.parameters(), lr=1e-4)
    generator = torch.Generator().manual_seed(0)

    def step() -> None:
        loss, _ = objective(batch, generator)
        optimiser.zero_grad(set_to_none=True)
        loss.backward()
        optimiser.step()

    return median_time(step, steps)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default=str(ROOT / "params.yaml"))
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: train.threads)")
    parser.add_argument("--steps", type=int, default=8, help="timed training steps per model")
    parser.add_argument("--runs", type=int, default=12, help="timed inference runs per row")
    parser.add_argument("--models", default="baseline,reliocc,reliocc_abs,reliocc_rel,hau,dul,mcd")
    args = parser.parse_args()
    p = load_params(args.params)
    torch.set_num_threads(args.threads or p.train.threads)
    synth = p.data.synthetic
    grid = VoxelGrid(shape=tuple(synth.grid), voxel_size=51.2 / synth.grid[0]).downsampled(p.data.grid_downsample)
    width, height = p.data.image_size
    frames = p.data.window + 1
    print(f"torch {torch.__version__}, {torch.get_num_threads()} threads, images {width}x{height} x {frames} frames, "
          f"grid {grid.shape}, train batch {p.train.batch_size}")
    rows: list[tuple[str, float, str]] = []

    train_batch = make_batch(p.train.batch_size, frames, width, height, grid)
    names = [n for n in args.models.split(",") if n]
    step = {n: train_step_time(n, p, grid, train_batch, args.steps) for n in names}
    base = step.get("baseline")
    for n in names:
        ratio = f"{step[n] / base:.2f}x baseline" if base else ""
        rows.append((f"train step [{n}]", step[n], ratio + ("  (target <= 1.5)" if n == "reliocc" else "")))

    one = make_batch(1, frames, width, height, grid, seed=1)
    arch = p.models.architecture.model_dump()
    nets = {n: build_model(n, arch, grid, method=p.models.online[n].model_dump()).eval() for n in ("baseline", "reliocc", "mcd")}
    with torch.no_grad():
        infer = interleaved_medians({
            "baseline": lambda: nets["baseline"](one, with_sigma=False),
            "reliocc": lambda: nets["reliocc"](one, with_sigma=False),
            "reliocc_sigma": lambda: nets["reliocc"](one, with_sigma=True),
        }, args.runs)
        k = int(p.models.online["mcd"].test_samples)
        generator = torch.Generator().manual_seed(0)
        valid = one.labels != 255  # evaluation runs the K passes at valid voxels only
        infer["mcd"] = median_time(
            lambda: nets["mcd"].mc_probabilities(one, samples=k, generator=generator, voxels=valid), max(2, args.runs // 2), warmup=1
        )
    b = infer["baseline"]
    rows.append(("infer/sample [baseline]", b, ""))
    rows.append(("infer/sample [reliocc]", infer["reliocc"], f"{infer['reliocc'] / b:.2f}x baseline  (target 1.00)"))
    rows.append(("infer/sample [reliocc + sigma map]", infer["reliocc_sigma"], f"{infer['reliocc_sigma'] / b:.2f}x baseline"))
    rows.append((f"infer/sample [mcd, K={k}, valid voxels]", infer["mcd"], f"{infer['mcd'] / b:.2f}x baseline"))
    rows += calibrated_rows(p, nets["baseline"], one, b, args.runs)

    width_name = max(len(r[0]) for r in rows)
    print(f"{'what':<{width_name}}  {'median':>10}  note")
    for name, seconds, note in rows:
        print(f"{name:<{width_name}}  {seconds * 1e3:>8.1f}ms  {note}")


def calibrated_rows(p, baseline, one, base_time: float, runs: int) -> list[tuple[str, float, str]]:
    """Baseline + each offline calibrator over all voxels (unfitted parameters: same cost), each
    timed in alternation with the plain baseline."""
    try:
        from reliocc.calibration import CALIBRATORS, CONFIG_SECTIONS, build_calibrator
    except ImportError as exc:  # the calibration package is optional for this benchmark
        return [("infer/sample [baseline + calibrator]", float("nan"), f"skipped: reliocc.calibration not importable ({exc})")]
    rows = []
    offline = p.models.offline.model_dump() if hasattr(p.models.offline, "model_dump") else dict(p.models.offline)
    depth = torch.from_numpy(baseline.grid.centre_range().reshape(-1))
    for name in CALIBRATORS:
        section = offline.get(CONFIG_SECTIONS[name])
        if section is None:
            rows.append((f"infer/sample [baseline + {name}]", float("nan"), "skipped: no models.offline section"))
            continue
        calibrator = build_calibrator(name, section, NUM_CLASSES, baseline.feature_dim).eval()

        def run(calibrator=calibrator) -> None:
            out = baseline(one, with_sigma=False)
            logits = out.logits.movedim(1, -1).reshape(-1, NUM_CLASSES)
            features = out.features.movedim(1, -1).reshape(-1, out.features.shape[1])
            calibrator(logits, features=features, depth=depth)

        with torch.no_grad():
            timed = interleaved_medians({"base": lambda: baseline(one, with_sigma=False), "cal": run}, runs)
        ratio = timed["cal"] / timed["base"]
        rows.append((f"infer/sample [baseline + {name}]", timed["cal"], f"{ratio:.2f}x baseline  (target <= 1.05)"))
    return rows


if __name__ == "__main__":
    main()
