"""Cost of the two-stage bootstrap (``reliocc.metrics.bootstrap``) for one (model, condition).

Builds S per-scan states with ``tally_batch`` on random model-like scans (C = 20, 15 ECE bins,
10000 fine PRR bins coarsened to 1000, with an uncertainty), then prints the median of several
runs of: drawing R replicate count rows, every metric of the R replicates (with and without the
sigma PRRs), the percentile intervals, one paired difference, writing and reading the states file,
plus the file size and the peak numpy memory (tracemalloc) of the replicate metrics.

    .venv/bin/python benchmarks/bench_bootstrap.py                      # 36 scans of 256x256x32, R = 1000
    .venv/bin/python benchmarks/bench_bootstrap.py --grid 128 128 16    # faster set-up
"""

from __future__ import annotations

import argparse
import os
import statistics
import sys
import tempfile
import time
import tracemalloc
from pathlib import Path


def _arguments() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--scans", type=int, default=36)
    parser.add_argument("--streets", type=int, default=6, help="scans are dealt round-robin to this many streets")
    parser.add_argument("--grid", type=int, nargs=3, default=[256, 256, 32])
    parser.add_argument("--replicates", type=int, default=1000)
    parser.add_argument("--prr-bins", type=int, default=1000, help="coarse PRR bins kept per scan")
    parser.add_argument("--repeats", type=int, default=5)
    parser.add_argument("--threads", type=int, default=1, help="BLAS and torch threads")
    return parser.parse_args()


ARGS = _arguments() if __name__ == "__main__" else None
if ARGS is not None:  # before numpy loads OpenBLAS
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(ARGS.threads)

import numpy as np  # noqa: E402
import torch  # noqa: E402

sys.path.insert(0, str(Path(__file__).resolve().parents[1]))

from reliocc.metrics import bootstrap as B  # noqa: E402
from reliocc.metrics import scan_states as S  # noqa: E402
from reliocc.metrics import results  # noqa: E402
from reliocc.metrics.statistics import Tallies, tally_batch  # noqa: E402

NUM_CLASSES, ECE_BINS, FINE_PRR_BINS = 20, 15, 10000


def scan_tallies(index: int, grid: tuple[int, int, int]) -> dict[str, np.ndarray]:
    """Tallies of one random scan: sharp softmax outputs whose argmax matches the label ~75 % of the time."""
    g = torch.Generator().manual_seed(1000 + index)
    labels = torch.randint(0, NUM_CLASSES, (1, *grid), generator=g, dtype=torch.uint8)
    labels[torch.rand(1, *grid, generator=g) < 0.5] = 0  # mostly empty space, as in SemanticKITTI
    logits = torch.randn(1, NUM_CLASSES, *grid, generator=g).mul_(1.5)
    agree = (torch.rand(1, *grid, generator=g) < 0.75).unsqueeze(1)
    boost = torch.zeros_like(logits).scatter_(1, labels.long().unsqueeze(1), 4.0)
    logits.add_(boost * agree)
    probs = torch.softmax(logits, 1)
    del logits, boost
    labels[torch.rand(1, *grid, generator=g) < 0.1] = 255
    sigma = torch.rand(1, *grid, generator=g).add_(0.01)
    out = Tallies.zeros(NUM_CLASSES, ECE_BINS, FINE_PRR_BINS)
    distance = torch.linspace(0.0, 50.0, labels[0].numel()).reshape(grid)  # every voxel with its range
    tally_batch(probs, labels, sigma, out, tolerance=1e-3, voxel_range=distance)
    return results.as_arrays(out.tensors())


def median_ms(fn, repeats: int) -> float:
    times = []
    for _ in range(repeats):
        start = time.perf_counter()
        fn()
        times.append(time.perf_counter() - start)
    return 1e3 * statistics.median(times)


def peak_mib(fn) -> float:
    tracemalloc.start()
    fn()
    peak = tracemalloc.get_traced_memory()[1]
    tracemalloc.stop()
    return peak / 2**20


def main(args: argparse.Namespace) -> None:
    torch.set_num_threads(args.threads)
    grid = tuple(args.grid)
    start = time.perf_counter()
    tallies = [scan_tallies(i, grid) for i in range(args.scans)]
    streets = [f"{i % args.streets:02d}" for i in range(args.scans)]
    scans = [f"{s}/{i:06d}" for i, s in enumerate(streets)]
    states = S.ScanStates.from_tallies(tallies, scans, streets, prr_bins=args.prr_bins)
    plain = S.ScanStates(
        states.scans, states.streets, **{k: getattr(states, k) for k in S.TALLY_KEYS if k != "prr_sigma_tally"},
        prr_sigma_tally=np.zeros_like(states.prr_sigma_tally), with_uncertainty=np.zeros(args.scans, bool),
    )
    with_sigma, without_sigma = len(B.metric_names(states)), len(B.metric_names(plain))
    setup = time.perf_counter() - start
    R = args.replicates
    counts = B.bootstrap_counts(scans, streets, R, seed=0)
    folder = Path(tempfile.mkdtemp(prefix="bench_bootstrap."))
    sized = {}
    for name, s in (("with sigma", states), ("without sigma", plain)):
        S.write_states(folder / f"{name}.npz", s)
        sized[name] = (folder / f"{name}.npz").stat().st_size
    rows = [
        (f"bootstrap_counts (R={R})", median_ms(lambda: B.bootstrap_counts(scans, streets, R, seed=0), args.repeats)),
        (f"replicate_metrics, {with_sigma} metrics (with sigma)", median_ms(lambda: B.replicate_metrics(states, counts), args.repeats)),
        (f"replicate_metrics, {without_sigma} metrics (no sigma)", median_ms(lambda: B.replicate_metrics(plain, counts), args.repeats)),
        (f"replicate_metrics, iou + miou only", median_ms(lambda: B.replicate_metrics(states, counts, names=["iou", "miou"]), args.repeats)),
        (f"intervals, {with_sigma} metrics", median_ms(lambda: B.intervals(states, counts), args.repeats)),
        (f"paired_difference, prr_sem", median_ms(lambda: B.paired_difference(states, states, counts, "prr_sem"), args.repeats)),
        (f"write_states (with sigma)", median_ms(lambda: S.write_states(folder / "with sigma.npz", states), args.repeats)),
        (f"read_states (with sigma)", median_ms(lambda: S.read_states(folder / "with sigma.npz"), args.repeats)),
    ]
    peak = peak_mib(lambda: B.replicate_metrics(states, counts))
    print(f"# S={args.scans} scans of {'x'.join(map(str, grid))} in {args.streets} streets, C={NUM_CLASSES}, "
          f"M={ECE_BINS}, K={args.prr_bins} (from {FINE_PRR_BINS}), R={R}; {args.threads} thread(s), numpy "
          f"{np.__version__}, median of {args.repeats}; set-up (tallying the scans) {setup:.0f} s")
    width = max(len(name) for name, _ in rows) + 2
    print(f"{'what':<{width}}{'ms':>10}")
    for name, ms in rows:
        print(f"{name:<{width}}{ms:>10.1f}")
    print(f"{'peak numpy memory of replicate_metrics':<{width}}{peak:>10.1f} MiB")
    for name, size in sized.items():
        print(f"{'states file, ' + name:<{width}}{size / 1024:>10.1f} KiB ({size / 1024 / args.scans:.1f} KiB per scan)")
    raw = sum(getattr(states, k).nbytes for k in S.TALLY_KEYS)
    print(f"{'in memory (int64 arrays), with sigma':<{width}}{raw / 1024:>10.1f} KiB")
    for path in folder.iterdir():
        path.unlink()
    folder.rmdir()


if __name__ == "__main__":
    main(ARGS)
