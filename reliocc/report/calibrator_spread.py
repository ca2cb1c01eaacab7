"""How much an offline calibrator's reliability depends on the calib data it was fitted on.

Every calibrator of ``evaluate.calibrators`` is fitted once on the whole calib split (its head
``<name>``) and, with ``calibrate.resamples`` = R, on R bootstrap resamples of the calib streets
(heads ``<name>@r<k>``, ``reliocc.engine.calibration``), all evaluated on clean val. This module
reads those metrics files (``reliocc.layout``: ``<metrics>/clean/seed<S>/<name>.json`` and
``<metrics>/clean/seed<S>/resamples/<name>@r<k>.json``) and gives, per calibrator and metric
(``SPREAD_METRICS``), the single fit's value beside the resamples' n, mean, sample sd, min and max::

    {"condition": "clean", "metrics": [...], "resamples": R found, "seeds": [...],
     "calibrators": {name: {metric: {"single", "n", "mean", "sd", "min", "max", "values": {"<S>/r<k>": v}}}},
     "missing": ["<path>", ...]}

With several training seeds, ``single`` is the mean of the seeds' single fits, ``mean``/``min``/``max``
run over every (seed, resample) fit, and ``sd`` is the pooled within-seed sd (the square root of the
mean of each seed's variance over its resamples): the fit's variance for a given network, not the
networks'. Values are fractions (as the metrics files); undefined ones are null.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from corruptions.naming import CLEAN
from reliocc.errors import DataFormatError
from reliocc.layout import RESAMPLES_FOLDER, parse_resample_head, resample_head
from reliocc.seeds import seed_folder

SPREAD_METRICS = ("ece_sem", "ece_geo", "prr_sem", "prr_geo")
"""The reliability numbers whose spread over the resamples is reported."""


def read_values(path: Path, head: str, condition: str) -> dict[str, float]:
    """``SPREAD_METRICS`` of one metrics document (NaN where null), which must be ``head``'s under ``condition``
    (``DataFormatError`` naming the file otherwise)."""
    try:
        doc = json.loads(Path(path).read_text())
    except (OSError, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DataFormatError(f"{path}: cannot read metrics file ({exc.__class__.__name__})") from None
    if not isinstance(doc, dict) or not isinstance(doc.get("metrics"), dict):
        raise DataFormatError(f"{path}: metrics file must hold an object with a 'metrics' object")
    if (doc.get("model"), doc.get("condition")) != (head, condition):
        raise DataFormatError(f"{path}: holds model {doc.get('model')!r} condition {doc.get('condition')!r}, "
                              f"its path says {head!r} / {condition!r}")
    values = {}
    for metric in SPREAD_METRICS:
        raw = doc["metrics"].get(metric)
        values[metric] = float(raw) if isinstance(raw, (int, float)) and not isinstance(raw, bool) else math.nan
    return values


def _clean(x: float) -> float | None:
    return float(x) if math.isfinite(x) else None


def spread_of(single: float, per_seed: dict[int, dict[int, float]]) -> dict:
    """The single fit's value beside the resample fits' n, mean, pooled within-seed sd, min and max;
    ``per_seed``: seed -> resample -> value (NaN = undefined, left out of the statistics)."""
    values = {f"{seed}/r{k}": v for seed, by_k in sorted(per_seed.items()) for k, v in sorted(by_k.items())}
    finite = np.array([v for v in values.values() if math.isfinite(v)], dtype=np.float64)
    variances = [np.var(arr, ddof=1) for arr in (np.array([v for v in by_k.values() if math.isfinite(v)])
                                                 for by_k in per_seed.values()) if arr.size > 1]
    return {
        "single": _clean(single),
        "n": int(finite.size),
        "mean": _clean(float(finite.mean())) if finite.size else None,
        "sd": _clean(float(math.sqrt(np.mean(variances)))) if variances else None,
        "min": _clean(float(finite.min())) if finite.size else None,
        "max": _clean(float(finite.max())) if finite.size else None,
        "values": {key: _clean(v) for key, v in values.items()},
    }


def calibrator_spread(metrics_dir: Path, calibrators: Sequence[str], seeds: Sequence[int],
                      condition: str = CLEAN) -> dict:
    """The ``summary.json`` block described in the module docstring, from the files under ``metrics_dir``
    (the resample indices are the ones found; a calibrator's missing single fit is listed in ``missing``)."""
    seeds = tuple(seeds) or (0,)
    block: dict = {"condition": condition, "metrics": list(SPREAD_METRICS), "seeds": list(seeds), "calibrators": {},
                   "missing": []}
    found: set[int] = set()
    for name in calibrators:
        singles: dict[int, dict[str, float]] = {}
        resampled: dict[int, dict[int, dict[str, float]]] = {}
        for seed in seeds:
            folder = Path(metrics_dir) / condition / seed_folder(seed)
            path = folder / f"{name}.json"
            if path.is_file():
                singles[seed] = read_values(path, name, condition)
            else:
                block["missing"].append(str(path))
            for candidate in sorted((folder / RESAMPLES_FOLDER).glob(f"{name}@r*.json")):
                parsed = parse_resample_head(candidate.stem)
                if parsed is None or parsed[0] != name or candidate.stem != resample_head(name, parsed[1]):
                    continue
                resampled.setdefault(seed, {})[parsed[1]] = read_values(candidate, candidate.stem, condition)
                found.add(parsed[1])
        if not singles and not resampled:
            continue
        block["calibrators"][name] = {
            metric: spread_of(
                float(np.mean([v[metric] for v in singles.values()])) if singles else math.nan,
                {seed: {k: v[metric] for k, v in by_k.items()} for seed, by_k in resampled.items()},
            )
            for metric in SPREAD_METRICS
        }
    block["resamples"] = len(found)
    return block


def _percent(value: float | None, digits: int = 2) -> str:
    return "-" if value is None else f"{100 * value:.{digits}f}"


def spread_table(block: dict) -> str:
    """A Markdown table of the block (percent): per calibrator, each metric's single fit and the resamples'
    mean +- sd [min, max]; for the README (``reliocc.report.build``)."""
    metrics = block["metrics"]
    head = "| calibrator | " + " | ".join(f"{m} single | {m} resamples: mean ± sd [min, max]" for m in metrics) + " |"
    rule = "|---|" + "---|---|" * len(metrics)
    rows = []
    for name, entry in block["calibrators"].items():
        cells = []
        for metric in metrics:
            e = entry[metric]
            spread = (f"{_percent(e['mean'])} ± {_percent(e['sd'])} [{_percent(e['min'])}, {_percent(e['max'])}] "
                      f"(n = {e['n']})" if e["n"] else "-")
            cells += [_percent(e["single"]), spread]
        rows.append(f"| `{name}` | " + " | ".join(cells) + " |")
    return "\n".join([head, rule, *rows])
