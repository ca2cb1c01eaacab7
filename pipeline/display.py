"""Terminal tables the commands print (rich); no command imports another command, they share this."""

from __future__ import annotations

from typing import Any

HEADLINE_COLUMNS = (("miou", "mIoU"), ("prr_sem", "PRR_sem"), ("ece_sem", "ECE_sem"), ("iou", "IoU"),
                    ("prr_geo", "PRR_geo"), ("ece_geo", "ECE_geo"))
"""The paper's six columns, in its order."""


def percent(value: Any) -> str:
    """A fraction as percent with two decimals; ``n/a`` for a missing or NaN value."""
    return "n/a" if value is None or value != value else f"{100 * value:.2f}"


def print_metrics_table(rows: dict[str, dict[str, Any]], title: str) -> None:
    """One row of headline metrics (percent) per model or head."""
    from rich.console import Console
    from rich.table import Table

    table = Table(title=title)
    table.add_column("model")
    for _, label in HEADLINE_COLUMNS:
        table.add_column(label, justify="right")
    for name, metrics in rows.items():
        table.add_row(name, *(percent(metrics.get(key)) for key, _ in HEADLINE_COLUMNS))
    Console().print(table)
