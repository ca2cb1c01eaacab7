"""Cost of the report's intervals (``reliocc.metrics.bootstrap``) for one (model, condition), before and after:
the two-stage percentile bootstrap (R replicate rows, the previous design) side by side with the street
jackknife t (G + 1 rows, the report's design), in the same run.

Builds S per-scan states with ``tally_batch`` on random model-like scans (C = 20, 15 ECE bins,
10000 fine PRR bins coarsened to 1000, with an uncertainty), then prints the median of several
runs of: drawing R replicate count rows, every metric of the R replicates (with and without the
sigma PRRs), the percentile intervals, one paired difference; every metric of the G + 1 jackknife
rows, the jackknife t intervals, one paired jackknife difference; writing and reading the states file,
plus the file size and the peak numpy memory (tracemalloc) of both.

    .venv/bin/python benchmarks/bench_bootstrap.py                      # 36 scans of 256x256x32, R = 1000
    .venv/bin/python benchmarks/bench_bootstrap.py --grid 128 128 16    # faster set-up

The whole ``reliocc report`` on a default-sized specimen input (16 heads x 9 conditions + 2 references = 146
metrics files with states of 36 scans in 6 streets, PRR 10000 -> 1000 bins; ``tests/reliocc/report_specimen.py``),
timed for the code of any checkout (``--code``: e.g. ``git archive 1c1aa44 | tar -x -C /tmp/before`` for the
previous design), so before and after run on the same input and machine:

    .venv/bin/python benchmarks/bench_bootstrap.py --make-tree /tmp/report_tree      # ~10 min on 2 shared cores
    .venv/bin/python benchmarks/bench_bootstrap.py --report /tmp/report_tree --code /tmp/before
    .venv/bin/python benchmarks/bench_bootstrap.py --report /tmp/report_tree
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
    parser.add_argument("--make-tree", type=Path, help="write the default-sized specimen report input here and stop")
    parser.add_argument("--report", type=Path, help="time reliocc's build_report on this specimen input and stop")
    parser.add_argument("--code", type=Path, help="with --report: the checkout whose reliocc is timed (default: this one)")
    return parser.parse_args()


ARGS = _arguments() if __name__ == "__main__" else None
if ARGS is not None:  # before numpy loads OpenBLAS
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ[var] = str(ARGS.threads)

ROOT = Path(__file__).resolve().parents[1]
REPORT_ONLINE = ("baseline", "reliocc", "reliocc_abs", "reliocc_rel", "hau", "dul", "mcd")
REPORT_OFFLINE = ("temps", "diris", "metac", "depts", "reliocc_cal", "reliocc_cal_noaffine", "reliocc_cal_scale",
                  "reliocc_cal_abs", "reliocc_cal_rel")
REPORT_CONDITIONS = ("clean", "frame_drop-weak", "frame_drop-strong", "sunlight-weak", "sunlight-strong", "fog-weak",
                     "fog-strong", "rain-weak", "rain-strong")


def time_report(tree: Path, code: Path | None) -> None:
    """Time ``build_report`` of the checkout ``code`` on the specimen input ``tree`` (figures included)."""
    import resource

    from reliocc.report.build import ReportSettings, ReportSources, build_report

    settings = ReportSettings(figure_dpi=110, map_samples=0, map_condition="clean", online_models=REPORT_ONLINE,
                              offline_methods=REPORT_OFFLINE, references=("empty", "prior"), conditions=REPORT_CONDITIONS)
    sources = ReportSources(metrics=tree / "metrics", train=tree / "train", samples=tree / "samples", states=tree / "states")
    out = Path(tempfile.mkdtemp(prefix="bench_report."))
    wall, cpu = time.perf_counter(), time.process_time()
    result = build_report(sources, settings, out, repo=out, params_hash="h", params_path="p.yaml")
    import reliocc

    print(f"build_report of {Path(reliocc.__file__).parents[1]}: {result.num_runs} metrics files, wall "
          f"{time.perf_counter() - wall:.1f} s, cpu {time.process_time() - cpu:.1f} s, peak rss "
          f"{resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")


def make_tree(tree: Path) -> None:
    """The default-sized specimen input (made-up numbers in the contract's format, states from real tallies)."""
    sys.path.insert(0, str(ROOT))
    from tests.reliocc.report_specimen import specimen_run, specimen_scans, write_specimen_run_with_states

    rng = np.random.default_rng(0)
    scans, streets = specimen_scans(6, 6)
    sigma = ("reliocc", "hau", "dul", "reliocc_abs", "reliocc_rel")
    for i, model in enumerate(REPORT_ONLINE + REPORT_OFFLINE):
        for condition in REPORT_CONDITIONS:
            skills = np.clip(0.5 + 0.02 * i + rng.normal(0, 0.05, len(scans)), 0.05, 0.95)
            metrics, states = specimen_run(rng, skills, scans, streets, sigma=model in sigma, fine_bins=10000, prr_bins=1000)
            write_specimen_run_with_states(tree / "metrics", tree / "states", model, condition, metrics, states, 0)
    for reference in ("empty", "prior"):
        metrics, states = specimen_run(rng, np.full(len(scans), 0.3), scans, streets, fine_bins=10000, prr_bins=1000)
        write_specimen_run_with_states(tree / "metrics", tree / "states", reference, "clean", metrics, states)


import numpy as np  # noqa: E402
import torch  # noqa: E402

sys.path.insert(0, str(ARGS.code.resolve() if ARGS is not None and ARGS.code is not None else ROOT))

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
        (f"street jackknife: replicate_metrics of G+1={len(set(streets)) + 1} rows, 14 metrics",
         median_ms(lambda: B.street_jackknife(states), args.repeats)),
        (f"street jackknife: intervals, 14 metrics", median_ms(lambda: B.jackknife_intervals(states), args.repeats)),
        (f"street jackknife: paired difference, prr_sem",
         median_ms(lambda: B.jackknife_difference(states, states, "prr_sem"), args.repeats)),
        (f"write_states (with sigma)", median_ms(lambda: S.write_states(folder / "with sigma.npz", states), args.repeats)),
        (f"read_states (with sigma)", median_ms(lambda: S.read_states(folder / "with sigma.npz"), args.repeats)),
    ]
    peak = peak_mib(lambda: B.replicate_metrics(states, counts))
    peak_jackknife = peak_mib(lambda: B.street_jackknife(states))
    print(f"# S={args.scans} scans of {'x'.join(map(str, grid))} in {args.streets} streets, C={NUM_CLASSES}, "
          f"M={ECE_BINS}, K={args.prr_bins} (from {FINE_PRR_BINS}), R={R}; {args.threads} thread(s), numpy "
          f"{np.__version__}, median of {args.repeats}; set-up (tallying the scans) {setup:.0f} s")
    width = max(len(name) for name, _ in rows) + 2
    print(f"{'what':<{width}}{'ms':>10}")
    for name, ms in rows:
        print(f"{name:<{width}}{ms:>10.1f}")
    print(f"{'peak numpy memory of replicate_metrics':<{width}}{peak:>10.1f} MiB")
    print(f"{'peak numpy memory of street_jackknife':<{width}}{peak_jackknife:>10.1f} MiB")
    for name, size in sized.items():
        print(f"{'states file, ' + name:<{width}}{size / 1024:>10.1f} KiB ({size / 1024 / args.scans:.1f} KiB per scan)")
    raw = sum(getattr(states, k).nbytes for k in S.TALLY_KEYS)
    print(f"{'in memory (int64 arrays), with sigma':<{width}}{raw / 1024:>10.1f} KiB")
    for path in folder.iterdir():
        path.unlink()
    folder.rmdir()


if __name__ == "__main__":
    if ARGS.make_tree is not None:
        make_tree(ARGS.make_tree)
    elif ARGS.report is not None:
        time_report(ARGS.report, ARGS.code)
    else:
        main(ARGS)
