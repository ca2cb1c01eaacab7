"""Coverage of the report's 95 % intervals by simulation at the val design (``reliocc.metrics.coverage``).

For every row (statistic, streets G, scans per street n, training seeds k, intra-street correlation ICC)
it simulates val splits and prints the share whose interval covers the true value, for the method the
report uses (``jackknife-t``: the street jackknife, with seeds Banerjee's combination) and two others
for comparison (``satterthwaite``: the same variances with one Welch-Satterthwaite t; ``percentile``: the
previous two-stage percentile bootstrap), with the mean widths relative to the chosen method's. The last
line is the chosen method's smallest coverage over the rows.

The design's defaults come from the params file (streets = ``data.synthetic.sequences.val``, scans per
street = ``frames_per_sequence // label_every``, seeds = ``train.seeds`` + ``train.extra_seeds.seeds``);
street counts 6, 12, 24 and the design's are simulated, ICCs 0.3 to 0.9, and with ``--states`` the ICCs of
the run's per-scan metrics (the committed design: ``dvc pull artifacts/states`` or ``make repro`` first):

    .venv/bin/python benchmarks/bench_coverage.py                          # the current params.yaml
    .venv/bin/python benchmarks/bench_coverage.py --states artifacts/states  # + the ICCs of the run's states
    .venv/bin/python benchmarks/bench_coverage.py --streets 6 --scans 6 --seeds 1 --icc 0.7 --statistics mean
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
ICC_METRICS = ("iou", "miou", "prr_sem", "ece_sem", "prr_geo", "ece_geo")


def _arguments() -> argparse.Namespace:
    parser = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    parser.add_argument("--params", type=Path, default=ROOT / "params.yaml", help="design defaults from this file")
    parser.add_argument("--streets", type=int, nargs="+", help="street counts G (default: 6 12 24 and the design's)")
    parser.add_argument("--scans", type=int, help="scans per street n (default: the design's)")
    parser.add_argument("--seeds", type=int, nargs="+", help="training seeds k (default: 1 and the design's, or 3)")
    parser.add_argument("--icc", type=float, nargs="+", help="intra-street correlations (default: 0.3 0.5 0.7 0.9)")
    parser.add_argument("--seed-sd", type=float, default=2.0,
                        help="seed sd per model in street standard errors (the review: seed sd ~ half-width ~ 2 se)")
    parser.add_argument("--statistics", nargs="+", default=["mean", "ratio", "difference"])
    parser.add_argument("--states", type=Path, help="a states folder (artifacts/states): add the ICCs of its clean runs")
    parser.add_argument("--simulations", type=int, default=2000)
    parser.add_argument("--seed", type=int, default=0)
    return parser.parse_args()


ARGS = _arguments() if __name__ == "__main__" else None
if ARGS is not None:  # before numpy loads OpenBLAS
    for var in ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(var, "1")
    sys.path.insert(0, str(ROOT))

import numpy as np  # noqa: E402


def design_of(params: Path) -> dict:
    """Streets, scans per street and seeds of the params file's val split (None where it does not say)."""
    from pipeline.params import load_params, read_tree
    from pipeline.params.data import DataParams

    tree = read_tree(params)
    train = tree.get("train") or {}
    data = load_params(params, data=DataParams).data
    streets = scans = None
    if data.root is None:
        streets = data.synthetic.sequences["val"] or None
        scans = len(data.synthetic.labelled_frames("val")) or None
    extra = (train.get("extra_seeds") or {}).get("seeds") or []
    return {"streets": streets, "scans": scans, "seeds": len(train.get("seeds") or [0]) + len(extra)}


def states_iccs(folder: Path) -> dict[str, float]:
    """Metric -> the median over the clean runs of ``folder`` of the one-way ICC of its per-scan values."""
    from reliocc.metrics.bootstrap import point_metrics
    from reliocc.metrics.coverage import one_way_icc
    from reliocc.metrics.scan_states import read_states

    found: dict[str, list[float]] = {}
    for path in sorted(folder.glob("clean/**/*.npz")):
        states = read_states(path)
        per_scan = [point_metrics(states.take([i]), names=ICC_METRICS) for i in range(states.num_scans)]
        for metric in ICC_METRICS:
            icc = one_way_icc(np.array([p[metric] for p in per_scan]), states.streets)
            if np.isfinite(icc):
                found.setdefault(metric, []).append(icc)
        print(f"# {path.relative_to(folder)}: {states.num_scans} scans in {len(set(states.streets))} streets")
    return {m: float(np.median(v)) for m, v in found.items()}


def main(args: argparse.Namespace) -> None:
    from reliocc.metrics.coverage import CHOSEN, METHODS, Design, simulate_coverage

    design = design_of(args.params) if args.params.is_file() else {"streets": None, "scans": None, "seeds": 1}
    streets = args.streets or sorted({6, 12, 24} | ({design["streets"]} if design["streets"] else set()))
    scans = args.scans or design["scans"] or 6
    seeds = args.seeds or sorted({1, design["seeds"] if design["seeds"] > 1 else 3})
    iccs = list(args.icc or [0.3, 0.5, 0.7, 0.9])
    print(f"# design of {args.params.name}: {design['streets']} val streets x {design['scans']} scans, "
          f"{design['seeds']} seed(s) for the compared models; simulated: n = {scans} scans per street, "
          f"seed sd {args.seed_sd:g} street se, {args.simulations} splits per row")
    if args.states is not None:
        measured = states_iccs(args.states)
        print("# ICC of the per-scan metrics (median over the clean runs): "
              + ", ".join(f"{m} {v:.2f}" for m, v in measured.items()))
        iccs = sorted(set(iccs) | {round(v, 2) for v in measured.values()})
    others = [m for m in METHODS if m != CHOSEN]
    header = (f"{'statistic':<11}{'streets':>8}{'scans':>6}{'seeds':>6}{'icc':>6}{CHOSEN:>13}"
              + "".join(f"{m:>15}{'width':>7}" for m in others))
    print(header)
    start, lowest = time.perf_counter(), 1.0
    for statistic in args.statistics:
        for k in seeds:
            for g in streets:
                for icc in iccs:
                    found = simulate_coverage(Design(streets=g, scans=scans, seeds=k, icc=icc, seed_sd=args.seed_sd,
                                                     statistic=statistic),
                                              simulations=args.simulations, seed=args.seed)
                    chosen = found[CHOSEN]
                    lowest = min(lowest, chosen.coverage)
                    cells = "".join(f"{found[m].coverage:>15.3f}{found[m].width / chosen.width:>6.2f}x" for m in others)
                    print(f"{statistic:<11}{g:>8}{scans:>6}{k:>6}{icc:>6.2f}{chosen.coverage:>13.3f}{cells}")
    print(f"# {time.perf_counter() - start:.0f} s; width: mean interval width relative to {CHOSEN}'s")
    print(f"min coverage: {lowest:.3f}")


if __name__ == "__main__":
    main(ARGS)
