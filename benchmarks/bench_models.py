"""Speed of the models on the default profile, side by side in one run (medians).

    .venv/bin/python benchmarks/bench_models.py [--params params.yaml] [--steps 20] [--runs 40]

Inputs: random images and, per frame, a stereo depth map of a plausible street (the ground plane,
two facades 9-16 m to the sides, four obstacles facing the car, 20 % holes, the sky = inf, 1.5 %
depth noise, ``stereo.min_depth_m``..``stereo.max_depth_m``: 71 % coverage, median 20 m; the
default world's clean val stereo has 70 %, 24 m), ray-cast from every frame of the window; KITTI
geometry at ``data.image_size``, T = ``data.window`` + 1 frames (the car drives 1 m a frame), the
model grid (``data.synthetic.grid`` / ``data.grid_downsample``) and random labels with
``--valid-fraction`` valid voxels (the default world: 0.72; the uncertainty losses, the
calibrators and MC dropout work at valid voxels only, so their cost scales with it).

Sections (each one a round-robin over its callables in a fresh random order per round, ``--runs`` /
``--steps`` rounds after one warm-up round; ``median`` = median seconds, ``ratio`` = median over
rounds of (row / reference) timed in the same round, with the distribution-free 95 % interval of
that median: a ratio is robust to the load of the shared cores, a median is not). A target
``<= L`` holds when the whole interval is at most L, is missed when the whole interval is above L,
and is not resolved otherwise; ``1.00x`` holds unless the whole interval is above 1.02.

1. Training step (forward + loss + backward + grad clip + AdamW), batch ``train.batch_size``, of
   every online model with the stereo evidence precomputed once per sample as training does
   (``CachedSamples.use_evidence``), ratio to the baseline (target: ReliOcc <= 1.5x); and the
   baseline with the evidence computed every step (the cache's gain).
2. Inference as the pipeline runs it (THE TARGETS' ROWS): ``run_evaluation`` over an in-memory
   ``DataLoader`` of ``--eval-samples`` cached samples (``CachedSamples``, evidence included, batch
   ``evaluate.batch_size``), metrics as ``evaluate`` keeps them (``ece_bins``, ``prr_bins``, the
   per-scan states), one head per call so metric accumulation is counted once in every row;
   seconds per sample. ReliOcc without sigma vs the baseline (target 1.00x), ReliOcc with sigma
   (how ``evaluate`` runs it: PRR by sigma), MC dropout with K = ``models.online.mcd.test_samples``
   passes at valid voxels, and the baseline followed by each calibrator of ``evaluate.calibrators``
   applied at the valid voxels (target <= 1.05x the plain baseline evaluation). ``baseline (again)``
   is the baseline timed a second time: how far its ratio strays from 1 is the run's noise.
3. Bare network: the forward of one batch of ``evaluate.batch_size`` (evidence cached), that forward
   followed by a calibrator at the valid voxels (the rows gathered as ``run_evaluation`` does, then
   the calibrator), and the calibrator alone on rows gathered beforehand (its own cost); seconds
   per sample, ratio to the forward.

Calibrators are unfitted (``models.offline`` initial values): their apply cost does not depend on
the fitted values. The 2 cores of the reference machine are shared: the header prints
``os.getloadavg()`` before and the footer after.
"""

from __future__ import annotations

import argparse
import math
import os
import random
import statistics
import sys
import time
from collections.abc import Callable
from pathlib import Path

import torch
from torch.utils.data import DataLoader

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT))

from pipeline.params import load_params  # noqa: E402
from pipeline.params.data import DataParams  # noqa: E402
from pipeline.params.evaluation import EvaluateParams  # noqa: E402
from pipeline.params.calibration import ModelsParams  # noqa: E402
from reliocc.calibration.registry import CONFIG_SECTIONS, build_calibrator  # noqa: E402
from reliocc.classes import IGNORE, NUM_CLASSES  # noqa: E402
from reliocc.data.dataset import Sample, collate_samples  # noqa: E402
from reliocc.data.grid import VoxelGrid  # noqa: E402
from reliocc.engine.infer import run_evaluation  # noqa: E402
from reliocc.engine.settings import TrainSettings  # noqa: E402
from reliocc.engine.train import CachedSamples  # noqa: E402
from reliocc.losses.objective import Objective  # noqa: E402
from reliocc.models.factory import build_model  # noqa: E402
from reliocc.stereo.settings import StereoSettings  # noqa: E402

# KITTI velodyne -> camera 2 (rows of Tr plus [0, 0, 0, 1]) and P2's intrinsics at 1241 x 376.
TR = torch.tensor(
    [[-0.001858, -0.999966, -0.008040, -0.004784], [-0.006481, 0.008052, -0.999947, -0.073374],
     [0.999977, -0.001806, -0.006496, -0.333997], [0.0, 0.0, 0.0, 1.0]]
)
KITTI_F, KITTI_CX, KITTI_CY, KITTI_W, KITTI_H = 707.09, 601.89, 183.11, 1241.0, 376.0
LIDAR_HEIGHT_M = 1.73
"""Velodyne above the road: the ground plane is z = -1.73 m in the velodyne frame."""
FACADE_M = (9.0, 16.0)
"""Lateral distance of each facade from the car, drawn per sample."""
FACADE_TOP_M = 15.0
OBSTACLES = 4
STEREO_HOLES = 0.2
"""Pixels without a stereo depth besides the sky and the range: untextured or occluded in one camera."""
DEPTH_NOISE = 0.015

Timed = dict[str, tuple[float, list[float]]]  # name -> (median seconds, per-round ratios to the reference)


# ---------------------------------------------------------------------------------------- inputs
def kitti_intrinsics(width: int, height: int) -> torch.Tensor:
    sx, sy = width / KITTI_W, height / KITTI_H
    return torch.tensor([[KITTI_F * sx, 0.0, (KITTI_CX + 0.5) * sx - 0.5],
                         [0.0, KITTI_F * sy, (KITTI_CY + 0.5) * sy - 0.5], [0.0, 0.0, 1.0]])


def velo_to_cam_window(frames: int, step_m: float = 1.0) -> torch.Tensor:
    """(T, 4, 4): frame t's camera stood ``(T-1-t) * step_m`` behind the current one."""
    out = []
    for t in range(frames):
        shift = torch.eye(4)
        shift[0, 3] = (frames - 1 - t) * step_m
        out.append(TR @ shift)
    return torch.stack(out)


def street_depth(K: torch.Tensor, velo_to_cam: torch.Tensor, width: int, height: int, stereo: StereoSettings,
                 g: torch.Generator) -> torch.Tensor:
    """(T, H, W) metres along each pixel's ray to a street seen from every frame, inf = no depth.

    The scene lives in the current velodyne frame (x forward, y left, z up): the road z = -1.73,
    facades y = +left and y = -right up to 15 m, and obstacles (cars, walls) facing the car, planes
    x = x0 over a y and z range. Rays are cast from every frame's camera; then depth noise,
    random stereo holes and the stereo range (outside -> inf)."""
    def uniform(lo: float, hi: float) -> float:
        return lo + (hi - lo) * float(torch.rand((), generator=g))

    left, right = uniform(FACADE_M[0], FACADE_M[1]), uniform(FACADE_M[0], FACADE_M[1])
    obstacles = [(uniform(12.0, 55.0), uniform(-8.0, 8.0), uniform(1.0, 3.0), uniform(1.4, 3.5))  # x0, y centre, half width, height
                 for _ in range(OBSTACLES)]
    v, u = torch.meshgrid(torch.arange(height, dtype=torch.float32), torch.arange(width, dtype=torch.float32), indexing="ij")
    pixels = torch.stack([u, v, torch.ones_like(u)], -1).reshape(-1, 3)
    rays = pixels @ torch.linalg.inv(K).T
    ground = -LIDAR_HEIGHT_M
    maps = []
    for pose in velo_to_cam:
        cam_to_velo = torch.linalg.inv(pose)
        d = rays @ cam_to_velo[:3, :3].T
        d = d / d.norm(dim=-1, keepdim=True)
        o = cam_to_velo[:3, 3]
        best = torch.full((d.shape[0],), float("inf"))

        def hit(axis: int, value: float, bounds: list[tuple[int, float, float]]) -> None:
            with torch.no_grad():
                s = (value - o[axis]) / d[:, axis]
                p = o + s[:, None] * d
                ok = s > 0
                for b_axis, lo, hi in bounds:
                    ok &= (p[:, b_axis] >= lo) & (p[:, b_axis] <= hi)
                best.copy_(torch.where(ok & (s < best), s, best))

        hit(2, ground, [(1, -right, left)])
        hit(1, left, [(2, ground, FACADE_TOP_M)])
        hit(1, -right, [(2, ground, FACADE_TOP_M)])
        for x0, yc, half, top in obstacles:
            hit(0, x0, [(1, yc - half, yc + half), (2, ground, ground + top)])
        maps.append(best.reshape(height, width))
    depth = torch.stack(maps)
    depth = depth * (1.0 + DEPTH_NOISE * torch.randn(depth.shape, generator=g))
    depth[(torch.rand(depth.shape, generator=g) < STEREO_HOLES)] = float("inf")
    depth[(depth < stereo.min_depth_m) | (depth > stereo.max_depth_m)] = float("inf")
    return depth.float()


def make_samples(count: int, frames: int, width: int, height: int, grid: VoxelGrid, stereo: StereoSettings,
                 valid_fraction: float, seed: int) -> list[Sample]:
    g = torch.Generator().manual_seed(seed)
    K = kitti_intrinsics(width, height)
    poses = velo_to_cam_window(frames)
    samples = []
    for i in range(count):
        labels = torch.randint(0, NUM_CLASSES, grid.shape, generator=g)
        labels[torch.rand(labels.shape, generator=g) >= valid_fraction] = IGNORE
        samples.append(Sample(
            images=torch.rand(frames, 3, height, width, generator=g), intrinsics=K.clone(), velo_to_cam=poses.clone(),
            labels=labels, depth=None, sequence=f"{i // 6:02d}", frame=5 * (i % 6),
            stereo=street_depth(K, poses, width, height, stereo, g),
        ))
    return samples


def with_evidence(samples: list[Sample], model: torch.nn.Module) -> CachedSamples:
    """The samples as training and evaluation keep them: decoded once, stereo evidence attached."""
    cached = CachedSamples(samples).use_evidence(model, collate_samples)  # type: ignore[arg-type]
    for i in range(len(cached)):
        cached[i]
    return cached


# ---------------------------------------------------------------------------------------- timing
def round_robin(fns: dict[str, Callable[[], object]], rounds: int, reference: str, warmup: int = 1, seed: int = 0) -> Timed:
    """Each callable timed once per round, in a fresh random order each round (no callable always
    runs first or after the same neighbour), after ``warmup`` rounds: machine noise hits all alike."""
    for _ in range(warmup):
        for fn in fns.values():
            fn()
    order = list(fns)
    shuffle = random.Random(seed)
    times: dict[str, list[float]] = {name: [] for name in fns}
    for _ in range(rounds):
        shuffle.shuffle(order)
        for name in order:
            start = time.perf_counter()
            fns[name]()
            times[name].append(time.perf_counter() - start)
    ref = times[reference]
    return {name: (statistics.median(t), [a / b for a, b in zip(t, ref)]) for name, t in times.items()}


def median_interval(values: list[float]) -> tuple[float, float, float]:
    """(low, median, high): the median and its distribution-free 95 % interval (order statistics
    k and n - 1 - k, k = floor((n - 1.96 sqrt n) / 2))."""
    ordered = sorted(values)
    n = len(ordered)
    k = max(0, math.floor((n - 1.96 * math.sqrt(n)) / 2))
    return ordered[k], statistics.median(ordered), ordered[n - 1 - k]


def at_most(ratios: list[float], limit: float) -> str:
    """Verdict on ``ratio <= limit`` from the median's 95 % interval."""
    lo, _, hi = median_interval(ratios)
    return "holds" if hi <= limit else "MISSED" if lo > limit else "not resolved (interval spans the limit)"


def about_one(ratios: list[float], band: float = 0.02) -> str:
    """Verdict on ``ratio = 1.00`` (within +-band): missed only if the whole interval is above 1 + band."""
    lo, _, hi = median_interval(ratios)
    return "holds" if lo <= 1.0 + band else "MISSED"


def load_average() -> str:
    """``os.getloadavg()``: processes running or waiting over the last 1, 5 and 15 minutes."""
    return " / ".join(f"{x:.2f}" for x in os.getloadavg()) + " (1 / 5 / 15 min)"


def print_table(title: str, rows: list[tuple[str, float, list[float] | None, str]], per: int) -> None:
    print(f"\n{title}")
    print("| what | median | ratio | 95 % interval | note |\n|---|---|---|---|---|")
    for name, seconds, ratios, note in rows:
        ratio = spread = ""
        if ratios is not None:
            lo, mid, hi = median_interval(ratios)
            ratio, spread = f"{mid:.3f}x", f"{lo:.3f}-{hi:.3f}"
        print(f"| {name} | {seconds / per * 1e3:.1f} ms | {ratio} | {spread} | {note} |")


# ---------------------------------------------------------------------------------------- sections
def training_rows(p, grid: VoxelGrid, samples: list[Sample], names: list[str], steps: int) -> list:
    arch, t = p.models.architecture, p.train
    nets = {n: build_model(n, grid, architecture=arch, method=p.models.online[n]).train() for n in names}
    reference = nets.get("baseline") or next(iter(nets.values()))
    cached = with_evidence(samples, reference)  # every model shares the geometry settings: one evidence_key
    batch = collate_samples([cached[i] for i in range(t.batch_size)])
    raw = collate_samples(samples[: t.batch_size])
    assert batch.evidence is not None and raw.evidence is None
    weights = torch.rand(NUM_CLASSES, generator=torch.Generator().manual_seed(0)) + 0.5

    def stepper(model: torch.nn.Module, inputs) -> Callable[[], None]:
        objective = Objective(model, weights, t.occupancy_loss).train()
        params = [q for q in model.parameters() if q.requires_grad]
        optimiser = torch.optim.AdamW(params, lr=t.lr, weight_decay=t.weight_decay)
        noise = torch.Generator().manual_seed(0)

        def step() -> None:
            loss, _ = objective(inputs, noise)
            optimiser.zero_grad(set_to_none=True)
            loss.backward()
            if t.grad_clip > 0:
                torch.nn.utils.clip_grad_norm_(params, t.grad_clip)
            optimiser.step()

        return step

    fns = {n: stepper(net, batch) for n, net in nets.items()}
    if "baseline" in nets:
        uncached = build_model("baseline", grid, architecture=arch, method=p.models.online["baseline"]).train()
        fns["baseline, evidence every step"] = stepper(uncached, raw)
    ref = "baseline" if "baseline" in fns else names[0]
    timed = round_robin(fns, steps, ref)
    rows = []
    for n, (seconds, ratios) in timed.items():
        note = f"target <= 1.5x: {at_most(ratios, 1.5)}" if n == "reliocc" else ""
        if n == "baseline, evidence every step":
            note = "stereo evidence recomputed in every step (no cache)"
        rows.append((f"train step [{n}]", seconds, None if n == ref else ratios, note))
    return rows


def pipeline_rows(p, grid: VoxelGrid, samples: list[Sample], runs: int) -> list:
    arch, e = p.models.architecture, p.evaluate
    nets = {n: build_model(n, grid, architecture=arch, method=p.models.online[n]).eval() for n in ("baseline", "reliocc", "mcd")}
    base = nets[e.calibration_base] if e.calibration_base in nets else build_model(
        e.calibration_base, grid, architecture=arch, method=p.models.online[e.calibration_base]).eval()
    cached = with_evidence(samples, base)
    loader = DataLoader(cached, batch_size=e.batch_size, shuffle=False, collate_fn=collate_samples, num_workers=0)
    metrics = {"ece_bins": e.metrics.ece_bins, "prr_bins": e.metrics.prr_bins}
    states = {"state_prr_bins": e.states.prr_bins, "street_frames": e.states.street_frames}
    k = int(p.models.online["mcd"].test_samples)
    offline = p.models.offline

    def evaluation(model, **kwargs) -> Callable[[], object]:
        return lambda: run_evaluation(model, loader, "cpu", metric_kwargs=metrics, **states, **kwargs)

    fns: dict[str, Callable[[], object]] = {
        "baseline": evaluation(base),
        "baseline (again)": evaluation(base),
        "reliocc, no sigma": evaluation(nets["reliocc"], uncertainty=False),
        "reliocc + sigma (PRR by sigma)": evaluation(nets["reliocc"], uncertainty=True),
        f"mcd, K={k} at valid voxels": evaluation(nets["mcd"], mc_samples=k),
    }
    for name in e.calibrators:
        calibrator = build_calibrator(name, getattr(offline, CONFIG_SECTIONS[name]), NUM_CLASSES, base.feature_dim).eval()
        fns[f"baseline + {name}"] = evaluation(base, calibrators={name: calibrator})
    timed = round_robin(fns, runs, "baseline")
    rows = []
    for n, (seconds, ratios) in timed.items():
        note = ""
        if n == "reliocc, no sigma":
            note = f"target 1.00x (+-2 %): {about_one(ratios)}"
        elif n.startswith("baseline + "):
            note = f"target <= 1.05x: {at_most(ratios, 1.05)}"
        elif n == "baseline (again)":
            note = "the same evaluation again: the run's noise"
        rows.append((n, seconds, None if n == "baseline" else ratios, note))
    return rows


def bare_rows(p, grid: VoxelGrid, samples: list[Sample], runs: int) -> list:
    arch, e = p.models.architecture, p.evaluate
    nets = {n: build_model(n, grid, architecture=arch, method=p.models.online[n]).eval() for n in ("baseline", "reliocc", "mcd")}
    base = nets["baseline"]
    cached = with_evidence(samples, base)
    batch = collate_samples([cached[i] for i in range(e.batch_size)])
    valid = batch.labels != IGNORE
    rows = valid.reshape(valid.shape[0], -1)  # (B, N)
    k = int(p.models.online["mcd"].test_samples)
    depth = torch.from_numpy(grid.centre_range().reshape(-1))
    with torch.no_grad():
        fixed = base(batch, with_sigma=False)

    def gather(out, calibrator) -> dict[str, torch.Tensor | None]:
        """The valid voxels' rows as ``run_evaluation`` gathers them (features / depth only when read)."""
        def valid_rows(volume: torch.Tensor) -> torch.Tensor:
            return volume.reshape(*volume.shape[:2], -1).transpose(1, 2)[rows]

        return {"logits": valid_rows(out.logits),
                "features": valid_rows(out.features) if calibrator.needs_features else None,
                "depth": depth.expand(rows.shape[0], -1)[rows] if calibrator.needs_depth else None}

    fns: dict[str, Callable[[], object]] = {
        "baseline forward": lambda: base(batch, with_sigma=False),
        "reliocc forward, no sigma": lambda: nets["reliocc"](batch, with_sigma=False),
        "reliocc forward + sigma": lambda: nets["reliocc"](batch, with_sigma=True),
        f"mcd, K={k} at valid voxels": lambda: nets["mcd"].mc_probabilities(
            batch, samples=k, generator=torch.Generator().manual_seed(0), voxels=valid),
    }
    for name in e.calibrators:
        calibrator = build_calibrator(name, getattr(p.models.offline, CONFIG_SECTIONS[name]), NUM_CLASSES,
                                      base.feature_dim).eval()
        inputs = gather(fixed, calibrator)

        def forward_apply(calibrator=calibrator) -> None:
            given = gather(base(batch, with_sigma=False), calibrator)
            calibrator(given.pop("logits"), **given)

        def apply_only(calibrator=calibrator, inputs=inputs) -> None:
            calibrator(inputs["logits"], features=inputs["features"], depth=inputs["depth"])

        fns[f"baseline forward + {name}"] = forward_apply
        fns[f"{name} apply alone"] = apply_only
    with torch.no_grad():
        timed = round_robin(fns, runs, "baseline forward")
    return [(n, s, None if n == "baseline forward" else r, "") for n, (s, r) in timed.items()]


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--params", default=str(ROOT / "params.yaml"))
    parser.add_argument("--threads", type=int, default=None, help="torch threads (default: train.threads / evaluate.threads)")
    parser.add_argument("--steps", type=int, default=20, help="timed rounds of training steps")
    parser.add_argument("--runs", type=int, default=40, help="timed rounds of each inference section")
    parser.add_argument("--eval-samples", type=int, default=4, help="samples in the in-memory evaluation loader")
    parser.add_argument("--valid-fraction", type=float, default=0.72, help="valid voxels (default world: 0.72)")
    parser.add_argument("--models", default=None, help="online models trained (default: evaluate.models)")
    parser.add_argument("--sections", default="train,pipeline,bare")
    args = parser.parse_args()
    p = load_params(args.params, (), data=DataParams, models=ModelsParams, train=TrainSettings, evaluate=EvaluateParams,
                    stereo=StereoSettings)
    synth = p.data.synthetic
    grid = VoxelGrid(shape=tuple(synth.grid), voxel_size=51.2 / synth.grid[0]).downsampled(p.data.grid_downsample)
    width, height = p.data.image_size
    frames = p.data.window + 1
    sections = set(args.sections.split(","))
    names = [n for n in (args.models.split(",") if args.models else p.evaluate.models) if n]
    samples = make_samples(max(args.eval_samples, p.train.batch_size, p.evaluate.batch_size), frames, width, height, grid,
                           p.stereo, args.valid_fraction, seed=0)
    stereo = torch.stack([s.stereo for s in samples])
    finite = stereo[torch.isfinite(stereo)]
    print(f"bench_models  {time.strftime('%Y-%m-%d %H:%M')}  torch {torch.__version__}  {os.cpu_count()} shared cores, "
          f"load average {load_average()}")
    print(f"images {width}x{height} x {frames} frames, stereo coverage {float(torch.isfinite(stereo).float().mean()):.2f} "
          f"(median {float(finite.median()):.1f} m), grid {grid.shape} at {grid.voxel_size} m, valid voxels "
          f"{args.valid_fraction:.2f}; train batch {p.train.batch_size}, eval batch {p.evaluate.batch_size}, "
          f"{args.eval_samples} eval samples; {args.steps} training rounds, {args.runs} inference rounds")
    if "train" in sections:
        torch.set_num_threads(args.threads or p.train.threads)
        print(f"\n{torch.get_num_threads()} torch threads")
        print_table("1. training step (per step)", training_rows(p, grid, samples, names, args.steps), per=1)
    torch.set_num_threads(args.threads or p.evaluate.threads)
    if "pipeline" in sections:
        print_table(f"2. inference as evaluated: run_evaluation over {args.eval_samples} cached samples (per sample; "
                    "the targets' rows)", pipeline_rows(p, grid, samples[: args.eval_samples], args.runs),
                    per=args.eval_samples)
    if "bare" in sections:
        print_table(f"3. bare network, one batch of {p.evaluate.batch_size} (per sample)",
                    bare_rows(p, grid, samples, args.runs), per=p.evaluate.batch_size)
    print(f"\nload average at the end {load_average()}")


if __name__ == "__main__":
    main()
