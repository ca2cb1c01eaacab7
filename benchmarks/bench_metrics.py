"""Speed and memory of ``OccupancyMetrics.update`` on SemanticKITTI-sized scans.

Prints, in one run and on one CPU thread by default, the median time of:
  * ``torch.softmax`` over one (1, 20, 256, 256, 32) float32 tensor (the yardstick; target <= 1.5x),
  * one full ``update`` (every metric of ``specs.METRIC_SPECS``: confusion, ECE by range, PRR, AUROC,
    AURC and adaptive-ECE histograms, NLL and Brier sums, class-wise tallies), without and with an
    uncertainty, the voxel range given (the grid's centre distances) as the evaluation gives it,
  * torchmetrics' ``MulticlassCalibrationError(n_bins=15)`` update + compute, when it is importable,
and the peak extra resident memory after 1 and after N scans (the scan reused), measured in a fresh
subprocess per row as the kernel's resident-set high-water mark (``VmHWM`` in /proc/self/status,
reset through /proc/self/clear_refs once the inputs exist) minus the resident set at that moment.

    .venv/bin/python benchmarks/bench_metrics.py                      # defaults: 5 repeats, 1 vs 50 scans, both scans
    .venv/bin/python benchmarks/bench_metrics.py --grid 128 128 16    # a smaller grid
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import time
from pathlib import Path

import torch

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from reliocc.data.grid import VoxelGrid
from reliocc.metrics.accumulators import OccupancyMetrics

NUM_CLASSES = 20


def make_scan(
    grid: tuple[int, int, int], device: str, seed: int = 0, kind: str = "random"
) -> tuple[torch.Tensor, torch.Tensor, torch.Tensor]:
    """(probs (1, C, X, Y, Z) float32, labels (1, X, Y, Z) uint8 with 10% ignore, sigma (1, X, Y, Z)).

    ``random`` (the yardstick of the metrics issues): probabilities Exp(1)^4 normalised, labels
    uniform, top-1 confidence about 0.3 with ~3 classes above 1/15 per voxel. ``model``: like a
    trained SSC network, 70 % of the voxels empty, logits N(0, 1.5^2) plus 6 on the label for 75 % of
    the voxels (top-1 confidence ~0.9, ~1.2 classes above 1/15 per voxel). Built in place, so the
    process's peak memory before any update is the scan itself.
    """
    g = torch.Generator(device="cpu").manual_seed(seed)
    labels = torch.randint(0, NUM_CLASSES, (1, *grid), generator=g, dtype=torch.uint8)
    if kind == "random":
        probs = torch.empty(1, NUM_CLASSES, *grid).exponential_(generator=g)
        probs.pow_(4)  # sharper than Dirichlet(1)
    elif kind == "model":
        labels[torch.rand(1, *grid, generator=g) < 0.7] = 0
        probs = torch.empty(1, NUM_CLASSES, *grid).normal_(generator=g).mul_(1.5)
        agree = torch.rand(1, *grid, generator=g) < 0.75
        probs.scatter_add_(1, labels.long().unsqueeze(1), agree.unsqueeze(1).float().mul_(6.0))
        probs.sub_(probs.amax(1, keepdim=True)).exp_()
    else:
        raise ValueError(f"unknown scan kind {kind!r}; expected random or model")
    probs.div_(probs.sum(1, keepdim=True))
    labels[torch.rand(1, *grid, generator=g) < 0.1] = 255
    sigma = torch.rand(1, *grid, generator=g).add_(0.01)
    return probs.to(device), labels.to(device), sigma.to(device)


def voxel_range(grid: tuple[int, int, int], device: str) -> torch.Tensor:
    """(X, Y, Z) distance of each voxel centre from the velodyne origin on the SemanticKITTI grid extent."""
    shape = VoxelGrid(shape=grid, voxel_size=51.2 / grid[0])
    return torch.from_numpy(shape.centre_range()).to(device)


def _clock(fn, device: str) -> tuple[float, float]:
    """Wall and process-CPU seconds of one call."""
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    start, start_cpu = time.perf_counter(), time.process_time()
    fn()
    if device.startswith("cuda"):
        torch.cuda.synchronize()
    return time.perf_counter() - start, time.process_time() - start_cpu


def time_rows(args: argparse.Namespace, kind: str) -> list[tuple[str, tuple[float, float]]]:
    """Median wall and process-CPU milliseconds of each row, the rows interleaved repeat by repeat (a busy
    machine then slows the yardstick and the updates alike); CPU time is the steadier of the two."""
    probs, labels, sigma = make_scan(tuple(args.grid), args.device, kind=kind)
    distance = voxel_range(tuple(args.grid), args.device)
    logits = probs.log()
    metrics = OccupancyMetrics(NUM_CLASSES, 15, args.prr_bins)
    with_sigma = OccupancyMetrics(NUM_CLASSES, 15, args.prr_bins)
    rows = [
        ("torch.softmax over the scan", lambda: torch.softmax(logits, 1)),
        ("OccupancyMetrics.update (every metric)", lambda: metrics.update(probs, labels, voxel_range=distance)),
        ("  ... with an uncertainty (+ sigma rankings)",
         lambda: with_sigma.update(probs, labels, sigma, voxel_range=distance)),
    ]
    try:
        from torchmetrics.classification import MulticlassCalibrationError
    except ImportError:
        pass
    else:
        def torchmetrics_ece() -> None:
            ece = MulticlassCalibrationError(num_classes=NUM_CLASSES, n_bins=15, norm="l1", ignore_index=255)
            ece = ece.to(args.device)
            ece.update(probs, labels.long())
            ece.compute()

        rows.append(("torchmetrics MulticlassCalibrationError (sem ECE only)", torchmetrics_ece))
    for _, fn in rows:  # warm up
        fn()
    times: list[list[tuple[float, float]]] = [[] for _ in rows]
    for _ in range(args.repeats):
        for i, (_, fn) in enumerate(rows):
            times[i].append(_clock(fn, args.device))
    return [(name, (1e3 * statistics.median(w for w, _ in t), 1e3 * statistics.median(c for _, c in t)))
            for (name, _), t in zip(rows, times)]


def _status_kib(field: str) -> int:
    for line in Path("/proc/self/status").read_text().splitlines():
        if line.startswith(field + ":"):
            return int(line.split()[1])
    raise RuntimeError(f"{field} not in /proc/self/status")


def memory_child(args: argparse.Namespace) -> None:
    """Print the peak extra RSS (MiB) of ``args.memory_child`` updates, the scan reused."""
    probs, labels, sigma = make_scan(tuple(args.grid), args.device, kind=args.scan)
    distance = voxel_range(tuple(args.grid), args.device)
    Path("/proc/self/clear_refs").write_text("5")  # reset the high-water mark to the current RSS
    before = _status_kib("VmRSS")
    if args.memory_of == "torchmetrics":
        from torchmetrics.classification import MulticlassCalibrationError

        metric = MulticlassCalibrationError(num_classes=NUM_CLASSES, n_bins=15, ignore_index=255)
        for _ in range(args.memory_child):
            metric.update(probs, labels.long())
    else:
        metrics = OccupancyMetrics(NUM_CLASSES, 15, args.prr_bins)
        for _ in range(args.memory_child):
            metrics.update(probs, labels, sigma if args.memory_of == "sigma" else None, voxel_range=distance)
        metrics.compute()
    after = _status_kib("VmHWM")
    print(json.dumps({"extra_mib": (after - before) / 1024.0, "scan_mib": probs.numel() * 4 / 2**20}))


def memory_rows(args: argparse.Namespace) -> list[tuple[str, list[float]]]:
    rows = []
    kinds = ["plain", "sigma"]
    try:
        import torchmetrics  # noqa: F401

        kinds.append("torchmetrics")
    except ImportError:
        pass
    for kind in kinds:
        extra = []
        last = args.scans if kind != "torchmetrics" else min(args.scans, args.torchmetrics_scans)
        counts = sorted({1, min(5, last), last})
        for count in counts:
            cmd = [
                sys.executable, __file__, "--memory-child", str(count), "--memory-of", kind,
                "--grid", *map(str, args.grid), "--prr-bins", str(args.prr_bins), "--threads", str(args.threads),
                "--device", args.device, "--scan", args.scan,
            ]
            out = subprocess.run(cmd, capture_output=True, text=True, check=True).stdout
            extra.append(json.loads(out.strip().splitlines()[-1])["extra_mib"])
        rows.append((f"{kind}: after " + " / ".join(map(str, counts)) + " scans", extra))
    return rows


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--grid", type=int, nargs=3, default=[256, 256, 32])
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--scans", type=int, default=50, help="scans for the memory comparison (vs 1)")
    parser.add_argument("--torchmetrics-scans", type=int, default=10, help="torchmetrics is slow: fewer scans")
    parser.add_argument("--prr-bins", type=int, default=10000)
    parser.add_argument("--threads", type=int, default=1)
    parser.add_argument("--device", default="cpu")
    parser.add_argument("--kinds", nargs="+", default=["random", "model"], choices=["random", "model"],
                        help="scans to time: the issues' random yardstick and a trained-model-like one")
    parser.add_argument("--scan", default="random", choices=["random", "model"], help="the scan of the memory rows")
    parser.add_argument("--skip-memory", action="store_true")
    parser.add_argument("--memory-child", type=int, default=0, help=argparse.SUPPRESS)
    parser.add_argument("--memory-of", default="plain", help=argparse.SUPPRESS)
    args = parser.parse_args()
    torch.set_num_threads(args.threads)
    if args.memory_child:
        memory_child(args)
        return

    grid = "x".join(map(str, args.grid))
    for kind in args.kinds:
        print(f"# {kind} scan: {NUM_CLASSES} x {grid} float32, {args.threads} thread(s), device {args.device}, "
              f"torch {torch.__version__}, median of {args.repeats} (rows interleaved)")
        rows = time_rows(args, kind)
        base_wall, base_cpu = rows[0][1]
        width = max(len(name) for name, _ in rows) + 2
        print(f"{'what':<{width}}{'wall ms':>10}{'x softmax':>11}{'cpu ms':>10}{'x softmax':>11}")
        for name, (wall, cpu) in rows:
            print(f"{name:<{width}}{wall:>10.1f}{wall / base_wall:>11.2f}{cpu:>10.1f}{cpu / base_cpu:>11.2f}")
    if args.skip_memory:
        return
    print()
    mem = memory_rows(args)
    print("peak extra resident memory, MiB (VmHWM - VmRSS once the scan exists; a fresh process each):")
    for name, values in mem:
        print(f"  {name:<36}" + "".join(f"{v:>10.1f}" for v in values))


if __name__ == "__main__":
    main()
