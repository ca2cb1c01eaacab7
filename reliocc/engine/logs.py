"""Per-epoch training logs: ``reports/train/<model>.csv`` and a JSON twin with provenance.

CSV columns: ``epoch, loss, <each loss term>, lr, wall_time_s`` (wall time = seconds since the
start of training at the end of the epoch). The JSON holds the same rows under ``epochs`` plus
``meta`` (model, settings, checkpoint hash, total wall time, ...).
"""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from reliocc.atomic import atomic_file, write_json
from reliocc.engine.train import EpochRecord


def log_columns(terms: Sequence[str]) -> list[str]:
    """CSV header for a model whose objective logs ``terms``."""
    return ["epoch", "loss", *terms, "lr", "wall_time_s"]


def write_training_log(
    csv_path: str | os.PathLike[str],
    records: Sequence[EpochRecord],
    terms: Sequence[str],
    *,
    meta: dict[str, Any] | None = None,
) -> Path:
    """Write the CSV at ``csv_path`` and ``<same stem>.json`` beside it, atomically; returns the JSON path."""
    csv_path = Path(csv_path)
    columns = log_columns(terms)
    rows = [r.row() for r in records]
    with atomic_file(csv_path) as tmp:
        with open(tmp, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=columns, extrasaction="raise")
            writer.writeheader()
            for row in rows:
                writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    json_path = csv_path.with_suffix(".json")
    write_json(json_path, {"columns": columns, "epochs": rows, "meta": dict(meta or {})})
    return json_path
