"""Read the per-run files the report is built from, checking each against the contract.

- ``<metrics>/<condition>/seed<k>/<model>.json`` (a trivial reference: ``<metrics>/<condition>/<model>.json``):
  ``{"model", "condition", "metrics", "run"}`` (``docs/architecture.md``, "Per-run files the report reads").
- ``<train>/seed<k>/<model>.csv``: one row per epoch, ``epoch, loss, <terms>, lr`` and optional ``val_<metric>`` columns.
- ``<samples>/<condition>/seed<k>/<model>.npz``: ``labels``, ``pred``, ``confidence`` (S, X, Y, Z), optional ``sigma``.
- ``<states>/<condition>/seed<k>/<model>.npz``: every val scan's metric tallies (``reliocc.metrics.scan_states``),
  indexed here, read by ``reliocc.report.intervals``.
- the attribution variants of a condition, ``<condition>@clean-stereo`` (its corrupted images with the clean
  stereo depth) and ``<condition>@clean-images`` (the clean images with its stereo depth), in the same layout:
  read into :attr:`ReportInputs.variants`, not into ``runs`` (they are not conditions of the tables).
- ``<stereo>/<condition>.json``: stereo diagnostics, ``{"condition", "total": {"within_5pct", "coverage",
  "median_relative_error", "pixels"}, "sequences": {...}}``; ``train+calib.json`` is the training frames', not a condition.

The flat single-seed layout (no ``seed<k>`` level) is read too: see ``reliocc.report.seeds``.
A folder or file that is absent is not an error (the report leaves its cells out and lists it);
a file that is present but does not parse raises ``DataFormatError`` naming it.
"""

from __future__ import annotations

import csv
import json
import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from corruptions.registry import CLEAN
from reliocc.errors import DataFormatError
from reliocc.layout import variant_of
from reliocc.report.catalog import SCALAR_METRICS, Roles, is_condition
from reliocc.report.seeds import SeedPlan, assign_seeds, condition_files, first_seed, log_files, mean_record, seed_of

TRAIN_BOOKKEEPING_COLUMNS = ("epoch", "lr", "wall_time_s")
"""Columns of a training CSV that are neither loss terms nor val metrics (``val_*``)."""
VAL_PREFIX = "val_"
TOTAL_LOSS_COLUMNS = ("loss", "total")
"""Names of the total-loss column (training logs say ``loss``, calibrator fits may say ``total``)."""


@dataclass(frozen=True, slots=True, kw_only=True)
class RunRecord:
    """One evaluated (model, condition): its metrics dict (NaN for undefined) and run info."""

    model: str
    condition: str
    metrics: dict[str, Any]
    run: dict[str, Any]
    path: Path

    def value(self, key: str) -> float:
        """A scalar metric as a float fraction; NaN when absent or undefined."""
        raw = self.metrics.get(key)
        return float(raw) if isinstance(raw, (int, float)) and not isinstance(raw, bool) else math.nan


@dataclass(frozen=True, slots=True, kw_only=True)
class TrainLog:
    """One training CSV: its columns as float arrays of one value per epoch (NaN for blanks)."""

    model: str
    columns: dict[str, np.ndarray]
    path: Path

    @property
    def loss_terms(self) -> list[str]:
        """Every loss column (not ``epoch``, ``lr`` or a ``val_*`` metric), the total loss first."""
        terms = [c for c in self.columns if c not in TRAIN_BOOKKEEPING_COLUMNS and not c.startswith(VAL_PREFIX)]
        return sorted(terms, key=lambda c: (c not in TOTAL_LOSS_COLUMNS, list(self.columns).index(c)))

    @property
    def val_metrics(self) -> list[str]:
        """The val metrics logged after every epoch (``val_iou`` -> ``iou``), in column order."""
        return [c[len(VAL_PREFIX):] for c in self.columns if c.startswith(VAL_PREFIX)]


@dataclass(frozen=True, slots=True, kw_only=True)
class SampleSet:
    """A few val samples of one (model, condition) for the top-view figures; arrays (S, X, Y, Z)."""

    labels: np.ndarray
    pred: np.ndarray
    confidence: np.ndarray
    sigma: np.ndarray | None
    names: list[str]
    path: Path


@dataclass(slots=True, kw_only=True)
class ReportInputs:
    """Everything found on disk; ``runs`` keyed by (model, condition), ``samples`` by the same.

    ``runs`` holds one record per (model, condition): with several training seeds the mean over them
    (``seeds.mean_record``), each seed's own in ``seed_runs`` (seed None: a reference, no seed).
    ``variants``: the same for the attribution variants (``<condition>@clean-stereo``, ``@clean-images``),
    whose seeds are in ``seed_runs`` and ``state_paths`` too. ``train_logs`` and ``sample_paths`` are the
    first seed's; ``state_paths`` every seed's.
    """

    roles: Roles = field(default_factory=Roles)
    seeds: tuple[int, ...] = (0,)
    plan: SeedPlan = field(default_factory=SeedPlan)
    runs: dict[tuple[str, str], RunRecord] = field(default_factory=dict)
    variants: dict[tuple[str, str], RunRecord] = field(default_factory=dict)
    seed_runs: dict[tuple[str, str], dict[int | None, RunRecord]] = field(default_factory=dict)
    state_paths: dict[tuple[str, str], dict[int | None, Path]] = field(default_factory=dict)
    train_logs: dict[str, TrainLog] = field(default_factory=dict)
    sample_paths: dict[tuple[str, str], Path] = field(default_factory=dict)
    stereo: dict[str, dict[str, Any]] = field(default_factory=dict)
    """Stereo diagnostics per condition (and per training split group, e.g. ``train+calib``)."""

    @property
    def models(self) -> set[str]:
        return {m for m, _ in self.runs}

    @property
    def conditions(self) -> set[str]:
        return {c for _, c in self.runs}

    def get(self, model: str, condition: str) -> RunRecord | None:
        return self.runs.get((model, condition))

    def record(self, run: tuple[str, str]) -> RunRecord | None:
        """The record of a run or of an attribution variant (None when absent)."""
        return self.runs.get(run) or self.variants.get(run)

    def reference_run(self, model: str, condition: str) -> RunRecord | None:
        """A reference predictor's run at ``condition``; it reads no image, so where that condition has no
        file its clean run stands in (the val labels are the same under every corruption)."""
        return self.runs.get((model, condition)) or self.runs.get((model, CLEAN))

    @property
    def stereo_conditions(self) -> set[str]:
        """Conditions with stereo diagnostics (the training split group ``train+calib`` is not one)."""
        return {c for c in self.stereo if is_condition(c)}

    def stereo_total(self, condition: str, key: str) -> float:
        """``total[key]`` of a condition's stereo diagnostics as a fraction; NaN when absent."""
        doc = self.stereo.get(condition)
        value = doc["total"].get(key) if doc is not None else None
        return float(value) if isinstance(value, (int, float)) and not isinstance(value, bool) else math.nan


def _fail(path: Path, what: str) -> DataFormatError:
    return DataFormatError(f"{path}: {what}")


def _nan_for_null(value: Any) -> Any:
    return math.nan if value is None else value


def layout_key(path: Path) -> tuple[str, str]:
    """(model, condition) that a metrics or samples file's place in the tree says:
    ``<root>/<condition>/[seed<k>/]<model>.<ext>`` (one folder per condition, written by ``reliocc evaluate condition``)."""
    folder = path.parent
    return path.stem, (folder.parent.name if seed_of(folder.name) is not None else folder.name)


def read_run(path: Path) -> RunRecord:
    """Read one metrics JSON; ``model`` and ``condition`` must match its place in the tree (:func:`layout_key`)."""
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError) as exc:
        raise _fail(path, f"cannot read metrics file ({exc.__class__.__name__})") from None
    except json.JSONDecodeError as exc:
        raise _fail(path, f"metrics file is not valid JSON (line {exc.lineno}: {exc.msg})") from None
    if not isinstance(doc, dict):
        raise _fail(path, "metrics file must hold a JSON object")
    for key, kind in (("model", str), ("condition", str), ("metrics", dict)):
        if not isinstance(doc.get(key), kind):
            raise _fail(path, f"key {key!r} missing or not a {kind.__name__}")
    run = doc.get("run", {})
    if not isinstance(run, dict):
        raise _fail(path, "key 'run' must be an object")
    expected = layout_key(path)
    if (doc["model"], doc["condition"]) != expected:
        raise _fail(
            path,
            f"holds model {doc['model']!r} condition {doc['condition']!r} but its path says "
            f"{expected[0]!r} / {expected[1]!r}",
        )
    metrics = dict(doc["metrics"])
    for key in SCALAR_METRICS:
        value = metrics.get(key)
        if value is not None and (isinstance(value, bool) or not isinstance(value, (int, float))):
            raise _fail(path, f"metrics.{key} must be a number or null, got {value!r}")
        if key in metrics:
            metrics[key] = _nan_for_null(value)
    per_class = metrics.get("per_class_iou", {})
    if not isinstance(per_class, dict):
        raise _fail(path, "metrics.per_class_iou must be an object of class name -> number")
    metrics["per_class_iou"] = {str(k): float(_nan_for_null(v)) for k, v in per_class.items()}
    return RunRecord(model=doc["model"], condition=doc["condition"], metrics=metrics, run=run, path=path)


def read_train_log(path: Path) -> TrainLog:
    """Read one training CSV into float columns (blank cells -> NaN)."""
    try:
        with Path(path).open(newline="") as handle:
            rows = list(csv.reader(handle))
    except (OSError, UnicodeDecodeError, csv.Error) as exc:
        raise _fail(path, f"cannot read training log ({exc.__class__.__name__})") from None
    if not rows or "epoch" not in rows[0]:
        raise _fail(path, "training log needs a header row with an 'epoch' column")
    header = [h.strip() for h in rows[0]]
    values: list[list[float]] = []
    for line_no, row in enumerate(rows[1:], start=2):
        if not row:
            continue
        if len(row) != len(header):
            raise _fail(path, f"line {line_no} has {len(row)} fields, the header has {len(header)}")
        parsed = []
        for name, cell in zip(header, row):
            try:
                parsed.append(float(cell) if cell.strip() else math.nan)
            except ValueError:
                raise _fail(path, f"line {line_no}, column {name!r}: {cell!r} is not a number") from None
        values.append(parsed)
    table = np.array(values, dtype=np.float64).reshape(len(values), len(header))
    columns = {name: table[:, i] for i, name in enumerate(header)}
    return TrainLog(model=path.stem, columns=columns, path=path)


def read_samples(path: Path) -> SampleSet:
    """Read one samples npz (``allow_pickle=False``) and check the arrays agree in shape."""
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except (OSError, ValueError, EOFError) as exc:
        raise _fail(path, f"cannot read samples file ({exc.__class__.__name__}: {exc})".splitlines()[0]) from None
    for key in ("labels", "pred", "confidence"):
        if key not in arrays:
            raise _fail(path, f"samples file lacks array {key!r} (has {sorted(arrays)})")
    shape = arrays["labels"].shape
    if len(shape) != 4:
        raise _fail(path, f"labels must be (S, X, Y, Z), got shape {shape}")
    for key in ("pred", "confidence", "sigma"):
        if key in arrays and arrays[key].shape != shape:
            raise _fail(path, f"{key} has shape {arrays[key].shape}, labels have {shape}")
    seqs = arrays.get("sequence", np.array([""] * shape[0]))
    frames = arrays.get("frame", np.arange(shape[0]))
    names = [f"{s}/{int(f):06d}" if str(s) else f"sample {i}" for i, (s, f) in enumerate(zip(seqs, frames))]
    return SampleSet(
        labels=arrays["labels"].astype(np.uint8),
        pred=arrays["pred"].astype(np.uint8),
        confidence=arrays["confidence"].astype(np.float32),
        sigma=arrays["sigma"].astype(np.float32) if "sigma" in arrays else None,
        names=names,
        path=path,
    )


def read_stereo(path: Path) -> dict[str, Any]:
    """One stereo diagnostics JSON (``reliocc stereo dataset`` / ``corrupt dataset``): its ``condition``,
    ``reference``, ``total`` summary and per-sequence summaries."""
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise _fail(path, f"cannot read stereo diagnostics ({exc.__class__.__name__})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("total"), dict) or not isinstance(doc.get("condition"), str):
        raise _fail(path, "stereo diagnostics need a 'condition' and a 'total' summary")
    for key in ("coverage", "median_relative_error", "within_5pct"):
        doc["total"][key] = _nan_for_null(doc["total"].get(key))
    return doc


def _by_run(root: Path | None, suffix: str, roles: Roles, seeds: tuple[int, ...],
            conditions: tuple[str, ...] = (), plan: SeedPlan | None = None,
            variants: tuple[str, ...] | None = None) -> dict[tuple[str, str], dict]:
    """(model, condition) -> seed -> path of the tree under ``root`` (``seeds.assign_seeds``); with ``conditions``
    (and roles), only the runs the params ask for: a file of another profile or an older run is not read, nor a
    seed folder of a seed the ``plan`` does not give that model, nor an attribution variant outside ``variants``."""
    found: dict[tuple[str, str], dict[int | None, Path]] = {}
    wanted = set(roles.online) | set(roles.offline) | set(roles.references) | set(roles.external)
    if root is not None and root.is_dir():
        for model, condition, seed, path in condition_files(root, suffix):
            base = (variant_of(condition) or (condition, None))[0]
            if conditions and wanted and (model not in wanted or base not in conditions):
                continue
            if conditions and wanted and plan is not None and seed is not None and seed not in plan.of(model):
                continue
            if conditions and wanted and variants is not None and base != condition and condition not in variants:
                continue
            found.setdefault((model, condition), {})[seed] = path
    return {run: assign_seeds(paths, seeds, roles.unseeded(run[0])) for run, paths in sorted(found.items())}


def gather_inputs(metrics_dir: Path | None, train_dirs: list[Path] | tuple[Path, ...] = (), samples_dir: Path | None = None,
                  roles: Roles | None = None, stereo_dir: Path | None = None, states_dir: Path | None = None,
                  seeds: tuple[int, ...] = (0,), conditions: tuple[str, ...] = (),
                  plan: SeedPlan | None = None, external_dir: Path | None = None,
                  variants: tuple[str, ...] | None = None) -> ReportInputs:
    """Read the metrics files, training logs and stereo diagnostics found (in sorted order); index the samples
    and states files. ``seeds``: the expected training seeds (``train.seeds``), the first standing for a flat file.
    With ``conditions`` and ``roles`` (what the params ask for), only their files are read: the models of the
    roles under those conditions, their logs, the conditions' stereo diagnostics (and ``train+calib``).
    ``external_dir`` holds the external models' ``<condition>/<name>.json`` and ``.npz`` (their states);
    ``variants``: the attribution variants the params ask for (``<condition>@clean-stereo``, ...; None: any)."""
    roles = roles or Roles()
    inputs = ReportInputs(roles=roles, seeds=tuple(sorted(seeds)) or (0,),
                          plan=plan or SeedPlan(seeds=tuple(sorted(seeds)) or (0,)))
    selective = bool(conditions) and bool(roles.online or roles.offline or roles.references)
    found = _by_run(metrics_dir, ".json", roles, inputs.seeds, conditions, inputs.plan, variants)
    external = _by_run(external_dir, ".json", roles, inputs.seeds, conditions, inputs.plan)
    for run, paths in {**found, **{r: p for r, p in external.items() if r[0] in roles.external}}.items():
        records = {seed: read_run(path) for seed, path in paths.items()}
        inputs.seed_runs[run] = records
        (inputs.variants if variant_of(run[1]) else inputs.runs)[run] = mean_record(records, SCALAR_METRICS)
    models = set(roles.online) | set(roles.offline)
    for train_dir in train_dirs:
        logs: dict[str, dict[int | None, Path]] = {}
        for model, seed, path in log_files(train_dir) if train_dir.is_dir() else []:
            if not selective or model in models:
                logs.setdefault(model, {})[seed] = path
        for model, paths in logs.items():
            inputs.train_logs[model] = read_train_log(first_seed(assign_seeds(paths, inputs.seeds, False)))
    if stereo_dir is not None and stereo_dir.is_dir():
        for path in sorted(stereo_dir.glob("*.json")):
            if selective and is_condition(path.stem) and path.stem not in conditions:
                continue
            doc = read_stereo(path)
            inputs.stereo[doc["condition"]] = doc
    for run, paths in _by_run(samples_dir, ".npz", roles, inputs.seeds, conditions, inputs.plan).items():
        inputs.sample_paths[run] = first_seed(paths)
    inputs.state_paths = _by_run(states_dir, ".npz", roles, inputs.seeds, conditions, inputs.plan, variants)
    inputs.state_paths.update({r: p for r, p in _by_run(external_dir, ".npz", roles, inputs.seeds, conditions, inputs.plan).items()
                               if r[0] in roles.external})
    return inputs


RUN_IDENTITY = ("data_fingerprint", "num_samples")
"""What every metrics file of one report must agree on: the dataset evaluated and the number of val scans."""


def check_one_run(inputs: ReportInputs, data_fingerprint: str | None = None) -> list[Path]:
    """Every metrics file read must come from the same dataset (``run.data_fingerprint``, and the dataset
    of ``--data`` when given) and count the same val scans (``run.num_samples``).

    Returns:
        The files that record no data fingerprint (older files; the report lists them as unverified).

    Raises:
        DataFormatError: the first file that disagrees with the others, naming both values.
    """
    reference: dict[str, tuple[Any, Path | str]] = {}
    if data_fingerprint is not None:
        reference["data_fingerprint"] = (data_fingerprint, "the dataset given with --data")
    unverified = []
    for _, records in sorted(inputs.seed_runs.items()):
        for record in records.values():
            for key in RUN_IDENTITY:
                value = record.run.get(key)
                if value is None:
                    if key == "data_fingerprint":
                        unverified.append(record.path)
                    continue
                if key not in reference:
                    reference[key] = (value, record.path)
                elif reference[key][0] != value:
                    raise _fail(record.path, f"run.{key} is {value!r} but {reference[key][1]} has {reference[key][0]!r}: "
                                             "the metrics come from different runs (another profile or dataset); "
                                             "re-run the evaluation or remove the stale files")
    return unverified
