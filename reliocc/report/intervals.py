"""Intervals of every number of the report, from the per-scan states (``docs/statistics.md``).

The street jackknife: each (model, condition, seed)'s metrics are computed once on all scans and once with
each val street left out (``bootstrap.street_jackknife``, G + 1 rows, no random draw), and every interval,
paired difference and ratio is read off those arrays: the same street is left out of every run on the same
scans (the val frames are the same under every condition), so every comparison is paired. An interval is
``bootstrap.cluster_t_interval`` of the point, the seed-mean left-out values and, with several seeds, the
per-seed values: t_{G-1} with one seed, Banerjee's combination sqrt(t_{G-1}^2 V_street + t_{k-1}^2 V_seed)
with k seeds. Its coverage at the val design is checked by ``benchmarks/bench_coverage.py``.

Points are the metrics files' values (with several seeds their mean). A (model, condition) without states
for every seed of its point, or whose states do not reproduce its metrics file's exact metrics (:data:`EXACT`:
IoU, mIoU, ECE, NLL, Brier, class-wise ECE, ECE by range, ...), has no interval and is listed
(:attr:`Stats.absent`, :attr:`Stats.problems`). Every metric of ``specs.METRIC_SPECS`` is a function of the
states' summed tallies, so every one has an interval; those read off the fine confidence histogram
(:data:`COARSENED`: PRR, adaptive ECE, AUROC, FPR95, AURC, E-AURC) are recomputed from the states' coarsened
histogram (``evaluate.states.prr_bins``), so their left-out values carry a small binning offset against the file's
point; how large, per metric, is measured on every run and reported (:meth:`Stats.facts`, ``coarsened``).

Also here: the resilience rates and their mean (RoboBEV's mRR: the mean over corruption types of the mean over
each type's severities), the corruption errors and their mean (mCE, :meth:`Stats.mean_corruption_error`), and
whether each run's argmax is its base's (:attr:`Stats.argmax`, ``reliocc.report.comparability``, measured on the
per-scan confusion of the states).
"""

from __future__ import annotations

import hashlib
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from corruptions.registry import CLEAN
from reliocc.classes import CLASS_NAMES
from reliocc.metrics.bootstrap import Interval, cluster_t_interval, is_higher_better, jackknife_variance, metric_names
from reliocc.metrics.bootstrap import replicate_metrics, street_jackknife_counts
from reliocc.metrics.bootstrap import verdict as interval_verdict
from reliocc.metrics.formulas import class_iou
from reliocc.metrics.scan_states import ScanStates, read_states
from reliocc.metrics.specs import METRIC_SPECS, SPECS
from reliocc.report.comparability import ArgmaxChecks
from reliocc.report.estimates import FRACTION, Difference, Estimate, Quantity, BETTER, divide, subtract
from reliocc.report.inputs import ReportInputs
from reliocc.report.resilience import by_corruption
from reliocc.report.seeds import SeedSpread

Run = tuple[str, str]
METHOD = "street jackknife t"
FINE_BIN_FORMULAS = ("prr", "prr_relis", "ece_adaptive", "auroc", "fpr95", "aurc", "eaurc")
"""Formulas that read the fine confidence histogram (``prr_tally``, ``prr_sigma_tally``), which the states keep
coarsened."""
COARSENED: tuple[str, ...] = tuple(m.key for m in METRIC_SPECS if m.formula in FINE_BIN_FORMULAS)
"""Metrics the states recompute from their coarsened histogram: near the file's value, not equal to it."""
EXACT: tuple[str, ...] = tuple(m.key for m in METRIC_SPECS if m.formula not in FINE_BIN_FORMULAS)
"""Metrics whose states value must equal the metrics file's (the same integer tallies, the same formula): a
mismatch means stale states, which are not used."""
CHECKED = EXACT  # the former name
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


def _unit(metric: str) -> str:
    return SPECS[metric].unit if metric in SPECS else FRACTION


def _confusion_digest(states: ScanStates) -> str:
    """sha256 of the scan ids and per-scan confusion matrices in sorted scan order: equal exactly when both runs have
    the same confusion on every scan."""
    order = sorted(range(states.num_scans), key=lambda i: states.scans[i])
    digest = hashlib.sha256("\n".join(states.scans[i] for i in order).encode())
    digest.update(np.ascontiguousarray(states.confusion[order]).tobytes())
    return digest.hexdigest()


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
        self._digests: dict[Run, dict[int | None, str]] = {}
        self._offsets: dict[str, list[float]] = {}  # coarsened metric -> [max |states - file|, max that / se]
        self._bins: set[tuple] = set()  # (file's PRR bins, states' PRR bins) seen
        self._argmax: ArgmaxChecks | None = None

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
        per_seed, scan_set, digests, offsets = [], None, {}, []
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
            for key in (k for k in EXACT if k in record.metrics and k in values):
                point, expected = values[key][-1], record.value(key)
                if not (math.isnan(point) and math.isnan(expected)) and not abs(point - expected) <= MATCH_TOLERANCE:
                    self._problems[run] = (f"states do not match the metrics file{'' if seed is None else f' (seed {seed})'}: "
                                           f"{key} {point:.6f} vs {expected:.6f}")
                    return None
            offsets += [(k, values[k], record.value(k)) for k in COARSENED if k in values and math.isfinite(record.value(k))]
            digests[seed] = _confusion_digest(states)
            settings = record.metrics.get("settings")
            self._bins.add((settings.get("prr_bins") if isinstance(settings, dict) else None, states.prr_bins))
            per_seed.append({k: v[:-1] for k, v in values.items()})
        for key, values, expected in offsets:
            self._offset(key, values, expected)
        self._digests[run] = digests
        self._scan_sets.add(scan_set)
        names = set.intersection(*(set(v) for v in per_seed))
        return _Replicates(scan_set, {k: np.mean([v[k] for v in per_seed], axis=0) for k in sorted(names)})

    def _offset(self, key: str, values: np.ndarray, expected: float) -> None:
        """Keep the largest |states value - file value| of a coarsened metric, absolute and over the jackknife se."""
        point = float(values[-1])
        if not math.isfinite(point):
            return
        gap = abs(point - expected)
        se = math.sqrt(float(jackknife_variance(values[:-1])))
        found = self._offsets.setdefault(key, [0.0, 0.0])
        found[0] = max(found[0], gap)
        if math.isfinite(se) and se > 0:
            found[1] = max(found[1], gap / se)

    def confusion_digests(self, run: Run) -> dict[int | None, str] | None:
        """Training seed -> digest of ``run``'s per-scan confusion matrices (scans in sorted order); None without
        usable states (absent, stale, or of different scans)."""
        run = self._resolve(run)
        self.replicates(run, "iou")
        return self._digests.get(run)

    @property
    def argmax(self) -> ArgmaxChecks:
        """Whether each run's argmax is its base's (``reliocc.report.comparability``), from these states."""
        if self._argmax is None:
            self._argmax = ArgmaxChecks(self.inputs, self.confusion_digests)
        return self._argmax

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
        """mRR over ``conditions`` as RoboBEV defines it (``resilience.mean_resilience_by_corruption``): per
        corruption type the mean of its defined rates (RR_i = sum_l metric_l / (L clean)), then their mean over the
        types; its left-out values only when every condition has paired states."""
        per_type, groups = [], by_corruption(conditions)
        for members in groups.values():
            rates = [self.rate(model, c, metric) for c in members]
            finite = [q for q in rates if math.isfinite(q.point)]
            if finite:
                per_type.append(Quantity.mean(finite, complete=len(rates)))
        return Quantity.mean(per_type, complete=len(groups))

    def corruption_error(self, model: str, conditions: Sequence[str], metric: str, baseline: str) -> Quantity:
        """CE of ``model`` over ``conditions`` (the severities of one corruption): sum_l err(model, c_l) / sum_l
        err(baseline, c_l), err = 1 - metric for a higher-is-better metric (RoboBEV's CE of NDS, Robo3D's of mIoU),
        the metric itself otherwise; paired (the same street left out of every run)."""
        higher = is_higher_better(metric)

        def error(value):
            return 1.0 - value if higher else value

        def errors(of: str) -> Quantity:
            return Quantity.total([self.quantity((of, c), metric).map(error) for c in conditions])

        return errors(model).combine(errors(baseline), divide)

    def mean_corruption_error(self, model: str, conditions: Sequence[str], metric: str, baseline: str) -> Quantity:
        """mCE: the mean over the corruption types of ``conditions`` of :meth:`corruption_error` (undefined unless
        every type's CE is); the baseline's is exactly 1."""
        errors = [self.corruption_error(model, members, metric, baseline) for members in by_corruption(conditions).values()]
        if not errors or not all(math.isfinite(q.point) for q in errors):
            return Quantity(math.nan, {})
        return Quantity.mean(errors, complete=len(errors))

    def interval(self, quantity: Quantity) -> Interval | None:
        """The street-jackknife t interval of ``quantity`` (with its per-seed values when there are several); None
        without left-out values or an undefined point."""
        if quantity.replicates is None or not math.isfinite(quantity.point):
            return None
        seeded = [v for k, v in sorted(quantity.seeds.items(), key=lambda kv: -1 if kv[0] is None else kv[0])]
        return cluster_t_interval(quantity.point, quantity.replicates,
                                  seed_values=seeded if len(seeded) > 1 else None, level=self.settings.level)

    def estimate(self, quantity: Quantity, unit: str = FRACTION) -> Estimate:
        """The number shown: point, interval, spread over seeds (two or more); ``unit`` how it prints."""
        seeded = {k: v for k, v in quantity.seeds.items() if k is not None}
        spread = SeedSpread(values=seeded) if len(seeded) > 1 else None
        interval = self.interval(quantity)
        if interval is None:
            return Estimate(value=quantity.point, spread=spread, unit=unit)
        return Estimate(value=quantity.point, low=interval.low, high=interval.high, spread=spread, unit=unit)

    def value(self, run: Run, metric: str) -> Estimate:
        return self.estimate(self.quantity(run, metric), _unit(metric))

    def judge(self, quantity: Quantity, metric: str, *, null: float = 0.0, candidate: Run = ("", ""),
              reference: Run = ("", ""), kind: str = "difference", higher_is_better: bool | None = None) -> Difference:
        """``quantity`` judged against ``null`` (0 for a difference, 1 for a ratio): "better"/"worse" only where its
        interval excludes ``null``, in the direction of ``metric`` (or ``higher_is_better``: e.g. lower for an mCE
        of mIoU); the two-sided p-value beside."""
        estimate, interval = self.estimate(quantity), self.interval(quantity)
        higher = (metric.startswith("class_iou(") or is_higher_better(metric)) if higher_is_better is None else higher_is_better
        verdict = interval_verdict(Interval(estimate.value, estimate.low, estimate.high), higher, null=null)
        p = interval.p_value(null) if interval is not None else math.nan
        seeded = [k for k in quantity.seeds if k is not None]
        return Difference(candidate=candidate, reference=reference, metric=metric, kind=kind, value=estimate.value,
                          low=estimate.low, high=estimate.high, verdict=verdict, p=p, null=null,
                          seeds=len(seeded) if len(seeded) > 1 else 0, one_seed=tuple(sorted(quantity.one_seed)),
                          unit=_unit(metric))

    def difference(self, candidate: Run, reference: Run, metric: str) -> Difference:
        """candidate - reference with its paired interval (the same street left out of both) and the verdict."""
        quantity = self.quantity(candidate, metric).combine(self.quantity(reference, metric), subtract)
        return self.judge(quantity, metric, candidate=candidate, reference=reference)

    def ratio(self, candidate: Run, reference: Run, metric: str) -> Difference:
        """candidate / reference (a resilience rate) with its paired interval; verdict against 1."""
        quantity = self.quantity(candidate, metric).combine(self.quantity(reference, metric), divide)
        return self.judge(quantity, metric, null=1.0, candidate=candidate, reference=reference, kind="ratio")

    def better(self, candidate: Quantity, reference: Quantity, metric: str, higher_is_better: bool | None = None) -> bool:
        """Whether ``candidate`` is judged better than ``reference`` (two quantities of ``metric``, e.g. two rates; in
        the direction ``higher_is_better`` when given)."""
        return self.judge(candidate.combine(reference, subtract), metric,
                          higher_is_better=higher_is_better).verdict == BETTER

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

    def coarsening(self) -> dict:
        """What the states recompute exactly and what from their coarsened histogram, with the largest offset of each
        coarsened metric's states value from its metrics file's over the runs read (absolute, and over its
        street-jackknife standard error)."""
        bins = sorted(self._bins, key=lambda b: tuple(-1 if x is None else x for x in b))
        return {
            "exact": [k for k in EXACT],
            "coarsened": [k for k in COARSENED],
            "prr_bins": [{"metrics_file": f, "states": s} for f, s in bins],
            "max_offset": {k: {"absolute": v[0], "over_se": v[1]} for k, v in sorted(self._offsets.items())},
            "note": "points are the metrics files' values; the coarsened metrics' left-out values come from the states' "
                    "coarser confidence histogram, offset from the file's point by at most max_offset",
        }

    def facts(self) -> dict:
        seeds = {m: self.seeds_of(m) for m in self.inputs.roles.order(self.inputs.models)
                 if m not in self.inputs.roles.references}
        return {**self.settings.facts(), "scan_sets": self.scan_sets(), "seeds": seeds,
                "without_states": self.absent, "problems": self.problems, "states_recompute": self.coarsening()}

