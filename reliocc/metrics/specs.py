"""The table of every scalar metric: key, formula, view, direction, label and unit, in one place.

``OccupancyMetrics.compute()`` reports every row of ``METRIC_SPECS`` (top-level keys), the bootstrap
(``reliocc.metrics.bootstrap``) resamples them, and the report reads its column labels and
directions from here. Each row names its batched formula in ``reliocc.metrics.formulas.FORMULAS``.
Adding a metric: a formula there, a row here, and (if it needs new sums) a tally in ``statistics``.

Views: ``view`` is the prediction scored, ``"sem"`` (top-1 class) or ``"geo"`` (occupancy);
``voxels`` is ``"all"`` (every valid voxel) or ``"occupied"`` (ground-truth-occupied valid voxels).
The key suffix names both: ``_geo``, ``_sem``, ``_sem_occupied`` (see ``docs/metrics.md``).
"""

from __future__ import annotations

from dataclasses import dataclass

from reliocc.errors import ConfigError

UNITS = ("fraction", "nats")
"""``fraction``: a number in [0, 1] (PRR in [-1, 1]) that tables print in percent; ``nats``: printed as is."""


@dataclass(frozen=True, slots=True, kw_only=True)
class MetricSpec:
    """One scalar metric.

    Attributes:
        key: its name in ``compute()``, the states and the report, e.g. ``prr_sem_occupied_sigma``.
        formula: its batched formula, a key of ``formulas.FORMULAS``.
        label: the column label, e.g. ``PRR_sem,occ``.
        higher_is_better: the direction (False for the calibration errors).
        view: ``"sem"`` or ``"geo"``: which prediction it scores (and which figure family shows it).
        voxels: ``"all"`` or ``"occupied"``: which valid voxels enter.
        unit: one of ``UNITS``.
        ranking: ``"confidence"`` or ``"sigma"`` (ranked by the learned uncertainty) for ranking metrics.
        needs: None, or ``"uncertainty"``: defined only when every scan came with an uncertainty.
    """

    key: str
    formula: str
    label: str
    higher_is_better: bool
    view: str
    voxels: str = "all"
    unit: str = "fraction"
    ranking: str = "confidence"
    needs: str | None = None

    @property
    def tally_view(self) -> str:
        """The reported tally view it reads: ``geo``, ``sem`` or ``sem_occupied``."""
        return f"{self.view}_occupied" if self.voxels == "occupied" else self.view

    @property
    def arrow(self) -> str:
        return "\u2191" if self.higher_is_better else "\u2193"

    @property
    def header(self) -> str:
        """Markdown column header, e.g. ``PRR_sem (%) ↑`` (``NLL_sem (nats) ↓`` for a value in nats)."""
        unit = "%" if self.unit == "fraction" else self.unit
        return f"{self.label} ({unit}) {self.arrow}"


def _view_rows(formula: str, label: str, higher: bool, *, geo: bool = True, ranking: str = "confidence") -> tuple[MetricSpec, ...]:
    """The rows of one formula over the views: ``_geo`` (if ``geo``), ``_sem``, ``_sem_occupied``."""
    sigma = ranking == "sigma"
    suffix, mark, needs = ("_sigma", ",\u03c3", "uncertainty") if sigma else ("", "", None)
    rows = [
        MetricSpec(key=f"{formula}_sem{suffix}", formula=formula, label=f"{label}_sem{mark}", higher_is_better=higher,
                   view="sem", ranking=ranking, needs=needs),
        MetricSpec(key=f"{formula}_sem_occupied{suffix}", formula=formula, label=f"{label}_sem,occ{mark}",
                   higher_is_better=higher, view="sem", voxels="occupied", ranking=ranking, needs=needs),
    ]
    if geo:
        rows.insert(1, MetricSpec(key=f"{formula}_geo{suffix}", formula=formula, label=f"{label}_geo{mark}",
                                  higher_is_better=higher, view="geo", ranking=ranking, needs=needs))
    return tuple(rows)


def _table() -> tuple[MetricSpec, ...]:
    prr, ece = _view_rows("prr", "PRR", True), _view_rows("ece", "ECE", False)
    prr_sigma = _view_rows("prr", "PRR", True, ranking="sigma")
    first = (  # the report's order: the paper's six columns, then the second views
        MetricSpec(key="miou", formula="miou", label="mIoU", higher_is_better=True, view="sem"),
        prr[0], ece[0],
        MetricSpec(key="iou", formula="iou", label="IoU", higher_is_better=True, view="geo"),
        prr[1], ece[1],
        MetricSpec(key="miou_present", formula="miou_present", label="mIoU_present", higher_is_better=True, view="sem"),
        prr[2], ece[2], prr_sigma[0], prr_sigma[1],
        MetricSpec(key="precision", formula="precision", label="Precision", higher_is_better=True, view="geo"),
        MetricSpec(key="recall", formula="recall", label="Recall", higher_is_better=True, view="geo"),
        prr_sigma[2],
    )
    return first


METRIC_SPECS: tuple[MetricSpec, ...] = _table()
"""Every scalar metric, in report order."""

SPECS: dict[str, MetricSpec] = {spec.key: spec for spec in METRIC_SPECS}

RELIS_SPECS: tuple[MetricSpec, ...] = _view_rows("prr_relis", "PRR_relis", True)
"""The PRR as naver/relis computes it, for comparison only: ``compute()["relis_comparable"]``."""


def spec(key: str) -> MetricSpec:
    """The row of ``key``; ConfigError naming the known keys otherwise."""
    try:
        return SPECS[key]
    except KeyError:
        raise ConfigError(f"unknown metric {key!r}; expected one of {', '.join(SPECS)}") from None


def is_higher_better(key: str) -> bool:
    """The direction of metric ``key``."""
    return spec(key).higher_is_better
