"""Per-epoch training logs ``reports/train/seed<S>/<model>.csv``: versioned, so nothing time-dependent.

Columns: ``epoch, loss, <each loss term>, lr`` and, when the run evaluates the val split after
every epoch, ``val_<metric>`` columns. The same inputs give the same bytes; wall times go to the
untracked stage timings (``logs/timings/``, ``pipeline.options.record_timing``).
"""

from __future__ import annotations

import csv
import os
from collections.abc import Sequence
from pathlib import Path

from reliocc.atomic import atomic_file
from reliocc.engine.train import EpochRecord


def log_columns(terms: Sequence[str], val_metrics: Sequence[str] = ()) -> list[str]:
    """CSV header for a model whose objective logs ``terms`` (and, per epoch, ``val_metrics``)."""
    return ["epoch", "loss", *terms, "lr", *(f"val_{m}" for m in val_metrics)]


def write_training_log(
    csv_path: str | os.PathLike[str], records: Sequence[EpochRecord], terms: Sequence[str], val_metrics: Sequence[str] = ()
) -> Path:
    """Write the CSV at ``csv_path`` atomically (rewritten after every epoch, so it can be watched)."""
    csv_path = Path(csv_path)
    columns = log_columns(terms, val_metrics)
    with atomic_file(csv_path) as tmp:
        with open(tmp, "w", newline="") as handle:
            writer = csv.DictWriter(handle, fieldnames=columns, extrasaction="raise")
            writer.writeheader()
            for record in records:
                row = record.row()
                row.update({f"val_{m}": record.val.get(m, float("nan")) for m in val_metrics})
                writer.writerow({k: (f"{v:.6g}" if isinstance(v, float) else v) for k, v in row.items()})
    return csv_path
