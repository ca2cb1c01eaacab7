"""Bootstrap intervals of every number of the report, from the per-scan states (``docs/statistics.md``).

One count matrix per set of val scans: ``bootstrap_counts(scans, streets, R, seed, stream=("report",))``,
so every model, condition and training seed evaluated on the same scans (the val frames are the same
under every condition) is resampled with the same rows. Each (model, condition, seed)'s replicate
metrics are computed once (R values per metric, ``replicate_metrics``) and every interval,
paired difference and paired ratio is read off those arrays: the difference of two heads' arrays
under the same rows is exactly ``paired_difference``.

Points are the metrics files' values (with several seeds their mean); intervals are percentile
intervals of the replicate values of the seed mean (the mean over seeds of each row). A (model,
condition) without states for every seed of its point, or whose states do not reproduce its metrics
file's IoU and mIoU, has no interval and is listed (:attr:`Stats.absent`, :attr:`Stats.problems`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from corruptions.registry import CLEAN
from reliocc.classes import CLASS_NAMES
from reliocc.metrics.bootstrap import (
    Interval,
    bootstrap_counts,
    is_higher_better,
    metric_names,
    percentile_interval,
    replicate_metrics,
)
from reliocc.metrics.bootstrap import verdict as interval_verdict
from reliocc.metrics.formulas import class_iou
from reliocc.metrics.scan_states import ScanStates, read_states
from reliocc.report.estimates import BETTER, Difference, Estimate, Quantity, combine_verdicts, divide, subtract
from reliocc.report.inputs import ReportInputs
from reliocc.report.seeds import SeedSpread, t_interval

Run = tuple[str, str]
STREAM = ("report",)
CHECKED = ("iou", "miou")
"""Metrics whose states value must equal the metrics file's (both exact; the PRRs differ by the bin coarsening)."""
MATCH_TOLERANCE = 1e-9


@dataclass(frozen=True, slots=True, kw_only=True)
class BootstrapSettings:
    """``report.bootstrap``: replicates R, the seed of the named stream ``("bootstrap", "report")``, the level."""

    replicates: int = 1000
    seed: int = 0
    level: float = 0.95

    def facts(self) -> dict:
        return {"replicates": self.replicates, "seed": self.seed, "level": self.level,
                "generator": f"reliocc.seeds.numpy_rng({self.seed}, 'bootstrap', {', '.join(map(repr, STREAM))})",
                "resampling": "streets with replacement, then scans with replacement within each drawn street",
                "interval": "percentile", "numpy": np.__version__}


@dataclass(frozen=True, slots=True)
class _Replicates:
    """One run's seed-mean replicate values per metric, and the scan set (key of its count matrix)."""

    scan_set: tuple[tuple[str, str], ...]
    values: dict[str, np.ndarray]


def class_iou_key(name: str) -> str:
    """The quantity name of one class's IoU, e.g. ``class_iou(car)``."""
    return f"class_iou({name})"


def _point(record, metric: str) -> float:
    if metric.startswith("class_iou("):
        value = record.metrics.get("per_class_iou", {}).get(metric[len("class_iou("):-1])
        return float(value) if isinstance(value, (int, float)) else math.nan
    return record.value(metric)


def _class_ious(states: ScanStates, rows: np.ndarray) -> dict[str, np.ndarray]:
    """``class_iou(name)`` -> (rows,) IoU of each semantic class of each row's exact int64 confusion, by the metrics'
    own batched formula ``formulas.class_iou`` (TP / (TP + FP + FN), 0 for a class neither present nor predicted);
    nothing without the SemanticKITTI classes."""
    classes = states.num_classes
    if classes != len(CLASS_NAMES):
        return {}
    ious = class_iou((rows @ states.confusion.reshape(states.num_scans, -1)).reshape(-1, classes, classes))
    return {class_iou_key(CLASS_NAMES[c]): ious[:, c] for c in range(1, classes)}


class Stats:
    """Intervals, paired differences and ratios for the runs of ``inputs`` from their states.

    ``states``: (model, condition) -> seed -> states file or ``ScanStates`` (default
    ``inputs.state_paths``). Without states every number comes without interval.
    """

    def __init__(self, inputs: ReportInputs, states: Mapping[Run, Mapping[int | None, Path | ScanStates]] | None = None,
                 settings: BootstrapSettings | None = None) -> None:
        self.inputs = inputs
        self.settings = settings or BootstrapSettings()
        self._sources = {run: dict(by_seed) for run, by_seed in (inputs.state_paths if states is None else states).items()}
        self._counts: dict[tuple, np.ndarray] = {}
        self._runs: dict[Run, _Replicates | None] = {}
        self._problems: dict[Run, str] = {}
        self._absent: dict[Run, list[int | None]] = {}

    # ---------------------------------------------------------------- replicate values
    def _resolve(self, run: Run) -> Run:
        """A reference's clean run stands for a condition it has no file for (as ``inputs.reference_run``)."""
        model, condition = run
        if model in self.inputs.roles.references and run not in self.inputs.runs:
            return (model, CLEAN)
        return run

    def _counts_for(self, states: ScanStates) -> tuple[tuple, np.ndarray]:
        pairs = tuple(sorted(zip(states.scans, states.streets)))
        if pairs not in self._counts:
            scans, streets = zip(*pairs)
            self._counts[pairs] = bootstrap_counts(scans, streets, self.settings.replicates, self.settings.seed,
                                                   stream=STREAM)
        order = {scan: i for i, (scan, _) in enumerate(pairs)}
        return pairs, self._counts[pairs][:, [order[s] for s in states.scans]]

    def _states(self, source: Path | ScanStates) -> ScanStates:
        return source if isinstance(source, ScanStates) else read_states(source)

    def _compute(self, run: Run) -> _Replicates | None:
        records = self.inputs.seed_runs.get(run, {})
        sources = self._sources.get(run, {})
        if not records:
            return None
        lacking = [k for k in records if k not in sources]
        if lacking:
            self._absent[run] = lacking
            return None
        per_seed, scan_set = [], None
        for seed, record in records.items():
            states = self._states(sources[seed])
            pairs, counts = self._counts_for(states)
            if scan_set is not None and pairs != scan_set:
                self._problems[run] = "states of its seeds hold different scans"
                return None
            scan_set = pairs
            rows = np.vstack([counts, np.ones((1, states.num_scans), np.int64)])  # last row: the point
            values = replicate_metrics(states, rows, names=metric_names(states))
            values.update(_class_ious(states, rows))
            for key in (k for k in CHECKED if k in record.metrics):
                point, expected = values[key][-1], record.value(key)
                if not (math.isnan(point) and math.isnan(expected)) and not abs(point - expected) <= MATCH_TOLERANCE:
                    self._problems[run] = (f"states do not match the metrics file{'' if seed is None else f' (seed {seed})'}: "
                                           f"{key} {point:.6f} vs {expected:.6f}")
                    return None
            per_seed.append({k: v[:-1] for k, v in values.items()})
        names = set.intersection(*(set(v) for v in per_seed))
        return _Replicates(scan_set, {k: np.mean([v[k] for v in per_seed], axis=0) for k in sorted(names)})

    def replicates(self, run: Run, metric: str) -> tuple[tuple, np.ndarray] | None:
        """(scan set, (R,) seed-mean replicate values) of ``metric`` for ``run``; None without states."""
        run = self._resolve(run)
        if run not in self._runs:
            self._runs[run] = self._compute(run)
        reps = self._runs[run]
        if reps is None or metric not in reps.values:
            return None
        return reps.scan_set, reps.values[metric]

    # ---------------------------------------------------------------- quantities
    def quantity(self, run: Run, metric: str) -> Quantity:
        """``metric`` of ``run`` (a metric key, or ``class_iou(name)``): the point, the per-seed values and the
        seed-mean replicates (None without states)."""
        record = self.inputs.runs.get(self._resolve(run))
        point = _point(record, metric) if record is not None else math.nan
        seeds = {k: _point(r, metric) for k, r in self.inputs.seed_runs.get(self._resolve(run), {}).items()}
        found = self.replicates(run, metric) if math.isfinite(point) else None
        return Quantity(point, seeds, *(found if found is not None else (None, None)))

    def rate(self, model: str, condition: str, metric: str) -> Quantity:
        """The resilience rate ``metric``(condition) / ``metric``(clean) of ``model``, paired."""
        return self.quantity((model, condition), metric).combine(self.quantity((model, CLEAN), metric), divide)

    def mean_rate(self, model: str, conditions: Sequence[str], metric: str) -> Quantity:
        """mRR over ``conditions``: the mean of the defined rates (as ``resilience.mean_resilience``); its replicates
        only when every condition has paired states."""
        rates = [self.rate(model, c, metric) for c in conditions]
        return Quantity.mean([q for q in rates if math.isfinite(q.point)], complete=len(rates))

    def estimate(self, quantity: Quantity) -> Estimate:
        """The number shown: point, percentile interval of the replicates, spread over seeds (two or more)."""
        seeded = {k: v for k, v in quantity.seeds.items() if k is not None}
        spread = SeedSpread(values=seeded) if len(seeded) > 1 else None
        if quantity.replicates is None or not math.isfinite(quantity.point):
            return Estimate(value=quantity.point, spread=spread)
        interval = percentile_interval(quantity.point, quantity.replicates, self.settings.level)
        return Estimate(value=quantity.point, low=interval.low, high=interval.high, spread=spread)

    def value(self, run: Run, metric: str) -> Estimate:
        return self.estimate(self.quantity(run, metric))

    def judge(self, quantity: Quantity, metric: str, *, null: float = 0.0) -> tuple[Estimate, tuple[float, float], int, str]:
        """(estimate, seed t-interval, seeds, verdict) of a difference (``null`` 0) or ratio (``null`` 1) ``quantity``:
        "better"/"worse" only where its bootstrap interval and, with two or more seeds, its t-interval exclude
        ``null`` on the same side (``combine_verdicts``)."""
        estimate = self.estimate(quantity)
        seeded = [v for k, v in sorted(quantity.seeds.items()) if k is not None]
        higher = metric.startswith("class_iou(") or is_higher_better(metric)
        verdicts = [interval_verdict(Interval(estimate.value, estimate.low, estimate.high), higher, null=null)]
        t_low = t_high = math.nan
        if len(seeded) > 1:
            t_low, t_high = t_interval(seeded, self.settings.level)
            verdicts.append(interval_verdict(Interval(estimate.value, t_low, t_high), higher, null=null))
        return estimate, (t_low, t_high), len(seeded), combine_verdicts(verdicts)

    def _difference(self, quantity: Quantity, candidate: Run, reference: Run, metric: str, kind: str) -> Difference:
        estimate, (t_low, t_high), seeds, verdict = self.judge(quantity, metric, null=1.0 if kind == "ratio" else 0.0)
        return Difference(candidate=candidate, reference=reference, metric=metric, kind=kind, value=estimate.value,
                          low=estimate.low, high=estimate.high, seeds=seeds, t_low=t_low, t_high=t_high, verdict=verdict)

    def difference(self, candidate: Run, reference: Run, metric: str) -> Difference:
        """candidate - reference with its paired interval (the same rows for both) and the verdict."""
        quantity = self.quantity(candidate, metric).combine(self.quantity(reference, metric), subtract)
        return self._difference(quantity, candidate, reference, metric, "difference")

    def ratio(self, candidate: Run, reference: Run, metric: str) -> Difference:
        """candidate / reference (a resilience rate) with its paired interval; verdict against 1."""
        quantity = self.quantity(candidate, metric).combine(self.quantity(reference, metric), divide)
        return self._difference(quantity, candidate, reference, metric, "ratio")

    def better(self, candidate: Quantity, reference: Quantity, metric: str) -> bool:
        """Whether ``candidate`` is judged better than ``reference`` (two quantities of ``metric``, e.g. two rates)."""
        return self.judge(candidate.combine(reference, subtract), metric)[3] == BETTER

    # ---------------------------------------------------------------- bookkeeping
    @property
    def problems(self) -> list[str]:
        """Runs asked for whose states were found but give no interval, and why (in a stable order)."""
        return [f"states of `{m}` under `{c}`: {why}" for (m, c), why in sorted(self._problems.items())]

    @property
    def absent(self) -> list[dict]:
        """Runs asked for without states for some seed of their point (so shown without interval)."""
        return [{"model": m, "condition": c, "seeds": [k for k in seeds if k is not None]}
                for (m, c), seeds in sorted(self._absent.items())]

    def scan_sets(self) -> list[dict]:
        """The sets of val scans the intervals rest on: streets and scans of each."""
        return [{"streets": len({street for _, street in pairs}), "scans": len(pairs)} for pairs in sorted(self._counts)]

    def basis(self) -> str:
        """``6 val streets and 36 scans``: what the intervals rest on (each set of scans, ``/``-separated)."""
        sets = self.scan_sets()
        if not sets:
            return "no per-scan states"
        return " / ".join(f"{s['streets']} val street{'s' * (s['streets'] != 1)} and {s['scans']} "
                          f"scan{'s' * (s['scans'] != 1)}" for s in sets)

    def facts(self) -> dict:
        return {**self.settings.facts(), "stream": list(STREAM), "scan_sets": self.scan_sets(),
                "seeds": list(self.inputs.seeds), "without_states": self.absent, "problems": self.problems}

