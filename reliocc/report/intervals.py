"""Intervals of every number of the report, from the per-scan states (``docs/statistics.md``).

The street jackknife: each (model, condition, seed)'s metrics are computed once on all scans and once with
each val street left out (``bootstrap.street_jackknife``, G + 1 rows, no random draw), and every interval,
paired difference and ratio is read off those arrays: the same street is left out of every run on the same
scans (the val frames are the same under every condition), so every comparison is paired. An interval is
``bootstrap.cluster_t_interval`` of the point, the seed-mean left-out values and, with several seeds, the
per-seed values: t_{G-1} with one seed, Banerjee's combination sqrt(t_{G-1}^2 V_street + t_{k-1}^2 V_seed)
with k seeds. Its coverage at the val design is checked by ``benchmarks/bench_coverage.py``.

Points are the metrics files' values (with several seeds their mean). A (model, condition) without states
for every seed of its point, or whose states do not reproduce its metrics file's IoU and mIoU, has no
interval and is listed (:attr:`Stats.absent`, :attr:`Stats.problems`).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from corruptions.registry import CLEAN
from reliocc.classes import CLASS_NAMES
from reliocc.metrics.bootstrap import Interval, cluster_t_interval, is_higher_better, metric_names, street_jackknife_counts
from reliocc.metrics.bootstrap import replicate_metrics
from reliocc.metrics.bootstrap import verdict as interval_verdict
from reliocc.metrics.formulas import class_iou
from reliocc.metrics.scan_states import ScanStates, read_states
from reliocc.report.estimates import Difference, Estimate, Quantity, BETTER, divide, subtract
from reliocc.report.inputs import ReportInputs
from reliocc.report.seeds import SeedSpread

Run = tuple[str, str]
METHOD = "street jackknife t"
CHECKED = ("iou", "miou")
"""Metrics whose states value must equal the metrics file's (both exact; the PRRs differ by the bin coarsening)."""
MATCH_TOLERANCE = 1e-9


@dataclass(frozen=True, slots=True, kw_only=True)
class IntervalSettings:
    """``report.intervals``: the confidence level of every interval (the method is fixed: the street jackknife t)."""

    level: float = 0.95

    def facts(self) -> dict:
        return {"method": METHOD, "level": self.level,
                "interval": "point ± sqrt(t_{G-1}^2 V_street + t_{k-1}^2 V_seed): V_street the jackknife variance "
                            "of the G leave-one-street-out values of the seed mean, V_seed the sample variance of "
                            "the k per-seed values / k (none with one seed; Banerjee's conservative combination)",
                "resampling": "each val street left out in turn (no random draw)",
                "coverage": "benchmarks/bench_coverage.py (docs/statistics.md)", "numpy": np.__version__}


@dataclass(frozen=True, slots=True)
class _Replicates:
    """One run's seed-mean leave-one-street-out values per metric, and the scan set they rest on."""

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
                 settings: IntervalSettings | None = None) -> None:
        self.inputs = inputs
        self.settings = settings or IntervalSettings()
        self._sources = {run: dict(by_seed) for run, by_seed in (inputs.state_paths if states is None else states).items()}
        self._scan_sets: set[tuple] = set()
        self._runs: dict[Run, _Replicates | None] = {}
        self._problems: dict[Run, str] = {}
        self._absent: dict[Run, list[int | None]] = {}

    # ---------------------------------------------------------------- left-out values
    def _resolve(self, run: Run) -> Run:
        """A reference's clean run stands for a condition it has no file for (as ``inputs.reference_run``)."""
        model, condition = run
        if model in self.inputs.roles.references and self.inputs.record(run) is None:
            return (model, CLEAN)
        return run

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
            pairs = tuple(sorted(zip(states.scans, states.streets)))
            if scan_set is not None and pairs != scan_set:
                self._problems[run] = "states of its seeds hold different scans"
                return None
            scan_set = pairs
            rows = np.vstack([street_jackknife_counts(states.scans, states.streets),
                              np.ones((1, states.num_scans), np.int64)])  # last row: all scans
            values = replicate_metrics(states, rows, names=metric_names(states))
            values.update(_class_ious(states, rows))
            for key in (k for k in CHECKED if k in record.metrics):
                point, expected = values[key][-1], record.value(key)
                if not (math.isnan(point) and math.isnan(expected)) and not abs(point - expected) <= MATCH_TOLERANCE:
                    self._problems[run] = (f"states do not match the metrics file{'' if seed is None else f' (seed {seed})'}: "
                                           f"{key} {point:.6f} vs {expected:.6f}")
                    return None
            per_seed.append({k: v[:-1] for k, v in values.items()})
        self._scan_sets.add(scan_set)
        names = set.intersection(*(set(v) for v in per_seed))
        return _Replicates(scan_set, {k: np.mean([v[k] for v in per_seed], axis=0) for k in sorted(names)})

    def replicates(self, run: Run, metric: str) -> tuple[tuple, np.ndarray] | None:
        """(scan set, (G,) seed-mean leave-one-street-out values) of ``metric`` for ``run``; None without states."""
        run = self._resolve(run)
        if run not in self._runs:
            self._runs[run] = self._compute(run)
        reps = self._runs[run]
        if reps is None or metric not in reps.values:
            return None
        return reps.scan_set, reps.values[metric]

    # ---------------------------------------------------------------- quantities
    def seeds_of(self, model: str, condition: str = CLEAN) -> list[int]:
        """The training seeds behind ``model``'s number at ``condition`` (none for a reference)."""
        run = self._resolve((model, condition))
        return sorted(k for k in self.inputs.seed_runs.get(run, {}) if k is not None)

    def quantity(self, run: Run, metric: str) -> Quantity:
        """``metric`` of ``run`` (a metric key, or ``class_iou(name)``): the point, the per-seed values and the
        seed-mean left-out values (None without states)."""
        run = self._resolve(run)
        record = self.inputs.record(run)
        point = _point(record, metric) if record is not None else math.nan
        seeds = {k: _point(r, metric) for k, r in self.inputs.seed_runs.get(run, {}).items()}
        found = self.replicates(run, metric) if math.isfinite(point) else None
        single = frozenset({run[0]}) if run[0] not in self.inputs.roles.references and len(seeds) == 1 else frozenset()
        return Quantity(point, seeds, *(found if found is not None else (None, None)), single)

    def rate(self, model: str, condition: str, metric: str) -> Quantity:
        """The resilience rate ``metric``(condition) / ``metric``(clean) of ``model``, paired."""
        return self.quantity((model, condition), metric).combine(self.quantity((model, CLEAN), metric), divide)

    def mean_rate(self, model: str, conditions: Sequence[str], metric: str) -> Quantity:
        """mRR over ``conditions``: the mean of the defined rates (as ``resilience.mean_resilience``); its left-out
        values only when every condition has paired states."""
        rates = [self.rate(model, c, metric) for c in conditions]
        return Quantity.mean([q for q in rates if math.isfinite(q.point)], complete=len(rates))

    def interval(self, quantity: Quantity) -> Interval | None:
        """The street-jackknife t interval of ``quantity`` (with its per-seed values when there are several); None
        without left-out values or an undefined point."""
        if quantity.replicates is None or not math.isfinite(quantity.point):
            return None
        seeded = [v for k, v in sorted(quantity.seeds.items(), key=lambda kv: -1 if kv[0] is None else kv[0])]
        return cluster_t_interval(quantity.point, quantity.replicates,
                                  seed_values=seeded if len(seeded) > 1 else None, level=self.settings.level)

    def estimate(self, quantity: Quantity) -> Estimate:
        """The number shown: point, interval, spread over seeds (two or more)."""
        seeded = {k: v for k, v in quantity.seeds.items() if k is not None}
        spread = SeedSpread(values=seeded) if len(seeded) > 1 else None
        interval = self.interval(quantity)
        if interval is None:
            return Estimate(value=quantity.point, spread=spread)
        return Estimate(value=quantity.point, low=interval.low, high=interval.high, spread=spread)

    def value(self, run: Run, metric: str) -> Estimate:
        return self.estimate(self.quantity(run, metric))

    def judge(self, quantity: Quantity, metric: str, *, null: float = 0.0, candidate: Run = ("", ""),
              reference: Run = ("", ""), kind: str = "difference") -> Difference:
        """``quantity`` judged against ``null`` (0 for a difference, 1 for a ratio): "better"/"worse" only where its
        interval excludes ``null``, in the direction of ``metric``; the two-sided p-value beside."""
        estimate, interval = self.estimate(quantity), self.interval(quantity)
        higher = metric.startswith("class_iou(") or is_higher_better(metric)
        verdict = interval_verdict(Interval(estimate.value, estimate.low, estimate.high), higher, null=null)
        p = interval.p_value(null) if interval is not None else math.nan
        seeded = [k for k in quantity.seeds if k is not None]
        return Difference(candidate=candidate, reference=reference, metric=metric, kind=kind, value=estimate.value,
                          low=estimate.low, high=estimate.high, verdict=verdict, p=p, null=null,
                          seeds=len(seeded) if len(seeded) > 1 else 0, one_seed=tuple(sorted(quantity.one_seed)))

    def difference(self, candidate: Run, reference: Run, metric: str) -> Difference:
        """candidate - reference with its paired interval (the same street left out of both) and the verdict."""
        quantity = self.quantity(candidate, metric).combine(self.quantity(reference, metric), subtract)
        return self.judge(quantity, metric, candidate=candidate, reference=reference)

    def ratio(self, candidate: Run, reference: Run, metric: str) -> Difference:
        """candidate / reference (a resilience rate) with its paired interval; verdict against 1."""
        quantity = self.quantity(candidate, metric).combine(self.quantity(reference, metric), divide)
        return self.judge(quantity, metric, null=1.0, candidate=candidate, reference=reference, kind="ratio")

    def better(self, candidate: Quantity, reference: Quantity, metric: str) -> bool:
        """Whether ``candidate`` is judged better than ``reference`` (two quantities of ``metric``, e.g. two rates)."""
        return self.judge(candidate.combine(reference, subtract), metric).verdict == BETTER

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
        return [{"streets": len({street for _, street in pairs}), "scans": len(pairs)} for pairs in sorted(self._scan_sets)]

    def basis(self) -> str:
        """``6 val streets and 36 scans``: what the intervals rest on (each set of scans, ``/``-separated)."""
        sets = self.scan_sets()
        if not sets:
            return "no per-scan states"
        return " / ".join(f"{s['streets']} val street{'s' * (s['streets'] != 1)} and {s['scans']} "
                          f"scan{'s' * (s['scans'] != 1)}" for s in sets)

    def facts(self) -> dict:
        seeds = {m: self.seeds_of(m) for m in self.inputs.roles.order(self.inputs.models)
                 if m not in self.inputs.roles.references}
        return {**self.settings.facts(), "scan_sets": self.scan_sets(), "seeds": seeds,
                "without_states": self.absent, "problems": self.problems}

