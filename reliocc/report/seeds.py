"""Training seeds: where each seed's files live, which seeds each model is trained with, one record per
(model, condition) from several seeds, and the spread over seeds.

Layout (``docs/report.md``, "Training seeds"): a network's or calibrator's seed k writes
``<root>/<condition>/seed<k>/<model>.<ext>`` (metrics, states, samples) and ``<root>/seed<k>/<model>.csv``
(training and fitting curves); the trivial references have no seed and stay at
``<root>/<condition>/<model>.<ext>``. A file of the flat (single-seed) layout that belongs to a seeded
model stands for the first expected seed, unless that model has seeded files there too (they win).
"""

from __future__ import annotations

import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from reliocc.seeds import parse_seed_folder

UNSEEDED = None
"""The seed key of a file without a seed (a trivial reference): the same file stands for every seed."""


def seed_of(name: str) -> int | None:
    """``seed12`` -> 12; any other folder name -> None."""
    return parse_seed_folder(name)


def condition_files(root: Path, suffix: str) -> list[tuple[str, str, int | None, Path]]:
    """(model, condition, seed or None, path) of ``<root>/<condition>/<model><suffix>`` and
    ``<root>/<condition>/seed<k>/<model><suffix>``, sorted by path."""
    found = [(p.stem, p.parent.name, None, p) for p in root.glob(f"*/*{suffix}") if p.is_file()]
    for path in root.glob(f"*/seed*/*{suffix}"):
        seed = seed_of(path.parent.name)
        if seed is not None and path.is_file():
            found.append((path.stem, path.parent.parent.name, seed, path))
    return sorted(found, key=lambda item: str(item[3]))


def log_files(root: Path, suffix: str = ".csv") -> list[tuple[str, int | None, Path]]:
    """(model, seed or None, path) of ``<root>/<model><suffix>`` and ``<root>/seed<k>/<model><suffix>``."""
    found: list[tuple[str, int | None, Path]] = [(p.stem, None, p) for p in root.glob(f"*{suffix}") if p.is_file()]
    for path in root.glob(f"seed*/*{suffix}"):
        seed = seed_of(path.parent.name)
        if seed is not None and path.is_file():
            found.append((path.stem, seed, path))
    return sorted(found, key=lambda item: str(item[2]))


def assign_seeds(found: Mapping[int | None, object], seeds: Sequence[int], unseeded: bool) -> dict:
    """Seed -> file of one (model, condition): seeded files as found; a flat file is :data:`UNSEEDED` for a
    reference (``unseeded``) and the first expected seed for any other model, unless seeded files exist."""
    seeded = {k: v for k, v in found.items() if k is not None}
    if seeded and not unseeded:
        return dict(sorted(seeded.items()))
    if None in found:
        return {None: found[None]} if unseeded else {(seeds[0] if seeds else 0): found[None]}
    return dict(sorted(seeded.items()))


def first_seed(by_seed: Mapping[int | None, object]) -> object | None:
    """The file of the lowest seed (or the unseeded one): what the maps and training curves use."""
    if not by_seed:
        return None
    return by_seed[min(by_seed, key=lambda k: -1 if k is None else k)]


# -------------------------------------------------------------------------------- spread
@dataclass(frozen=True, slots=True, kw_only=True)
class SeedSpread:
    """One number over n training seeds: their mean, sample standard deviation, min and max (NaN when a
    seed's value is undefined; sd NaN for n = 1)."""

    values: dict[int, float]

    @property
    def count(self) -> int:
        return len(self.values)

    def _array(self) -> np.ndarray:
        return np.array([self.values[k] for k in sorted(self.values)], dtype=np.float64)

    @property
    def mean(self) -> float:
        return float(self._array().mean()) if self.values else math.nan

    @property
    def sd(self) -> float:
        return float(self._array().std(ddof=1)) if self.count > 1 else math.nan

    @property
    def low(self) -> float:
        return float(self._array().min()) if self.values else math.nan

    @property
    def high(self) -> float:
        return float(self._array().max()) if self.values else math.nan

    def as_dict(self) -> dict:
        def clean(x: float) -> float | None:
            return x if math.isfinite(x) else None

        return {"n": self.count, "mean": clean(self.mean), "sd": clean(self.sd), "min": clean(self.low),
                "max": clean(self.high), "values": {str(k): clean(v) for k, v in sorted(self.values.items())}}


# -------------------------------------------------------------------------------- one record from several seeds
def _mean(values: Sequence[object]) -> float:
    """Mean of numbers; NaN when any is missing or undefined (a seed without the value)."""
    floats = [float(v) if isinstance(v, (int, float)) and not isinstance(v, bool) else math.nan for v in values]
    return float(np.mean(floats)) if floats and all(math.isfinite(f) for f in floats) else math.nan


def mean_record(records: Mapping[int | None, object], scalar_keys: Sequence[str]):
    """One run record (``inputs.RunRecord``) standing for ``records`` {seed: record} of one (model, condition):
    the record itself for one seed; else the scalars and per-class IoUs averaged over the seeds, every other
    entry (curves, bins, counts) the first seed's, and ``run["seeds"]`` the seeds averaged."""
    first = first_seed(records)
    if len(records) == 1:
        return first
    ordered = [records[k] for k in sorted(records, key=lambda k: -1 if k is None else k)]
    metrics = dict(first.metrics)
    for key in scalar_keys:
        if any(key in r.metrics for r in ordered):
            metrics[key] = _mean([r.metrics.get(key) for r in ordered])
    names = sorted({n for r in ordered for n in r.metrics.get("per_class_iou", {})})
    metrics["per_class_iou"] = {n: _mean([r.metrics.get("per_class_iou", {}).get(n) for r in ordered]) for n in names}
    present = list(dict.fromkeys(c for r in ordered for c in (r.metrics.get("present_classes") or [])))
    if present:
        metrics["present_classes"] = present
    run = dict(first.run, seeds=[k for k in sorted(records) if k is not None])
    return type(first)(model=first.model, condition=first.condition, metrics=metrics, run=run, path=first.path)


# -------------------------------------------------------------------------------- which seeds each model has
@dataclass(frozen=True, slots=True, kw_only=True)
class SeedPlan:
    """The training seeds the params ask for: ``seeds`` (``train.seeds``) for every network and calibrator,
    and ``extra`` (``train.extra_seeds.seeds``) on top for the ``extra_models`` (``train.extra_seeds.models``):
    the models the paper's claim compares get more seeds than the rest."""

    seeds: tuple[int, ...] = (0,)
    extra: tuple[int, ...] = ()
    extra_models: tuple[str, ...] = ()

    def of(self, model: str) -> tuple[int, ...]:
        """The seeds ``model`` is trained (or fitted) with, sorted."""
        return tuple(sorted(set(self.seeds) | (set(self.extra) if model in self.extra_models else set())))

    def describe(self, models: Sequence[str]) -> str:
        """``3 training seeds (0, 1, 2) for baseline and reliocc; one (0) for the other models``."""
        groups: dict[tuple[int, ...], list[str]] = {}
        for model in models:
            groups.setdefault(self.of(model), []).append(model)
        parts = []
        for seeds, members in sorted(groups.items(), key=lambda kv: (-len(kv[0]), kv[0])):
            count = "one training seed" if len(seeds) == 1 else f"{len(seeds)} training seeds"
            who = ("every model" if len(groups) == 1 else
                   "the other models" if len(members) > 3 and parts else ", ".join(f"`{m}`" for m in members))
            parts.append(f"{count} ({', '.join(map(str, seeds))}) for {who}")
        return "; ".join(parts)
