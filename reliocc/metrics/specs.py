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
from reliocc.metrics.definitions import RANGE_NAMES

UNITS = ("fraction", "nats", "score")
"""``fraction``: a number in [0, 1] (PRR in [-1, 1]) that tables print in percent; ``nats`` (NLL) and
``score`` (the Brier score, in [0, 2]): printed as they are."""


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
        needs: None; ``"uncertainty"``: defined only when every scan came with an uncertainty;
            ``"range"``: defined only when every voxel came with its range.
        description: one line for ``compute()["descriptions"]`` and the docs.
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
    description: str = ""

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


_VIEW_TEXT = {
    "geo": "the occupancy prediction (argmax != 0) over all valid voxels",
    "sem": "the top-1 class over all valid voxels",
    "sem_occupied": "the top-1 class over ground-truth-occupied voxels",
}


def _view_rows(
    formula: str, label: str, higher: bool, what: str, *, views: tuple[str, ...] = ("sem", "geo", "sem_occupied"),
    ranking: str = "confidence", unit: str = "fraction", needs: str | None = None, key: str | None = None,
) -> dict[str, MetricSpec]:
    """View -> row of one formula: key ``<key>_<view>[_sigma]``, label ``<label>_<view>[,σ]``; ``what``
    describes the metric (the view's voxels are appended)."""
    sigma = ranking == "sigma"
    suffix, mark = ("_sigma", ",\u03c3") if sigma else ("", "")
    labels = {"sem": "_sem", "geo": "_geo", "sem_occupied": "_sem,occ"}
    rows = {}
    for view in views:
        ranked = f", ranked by the learned uncertainty sigma" if sigma else ""
        rows[view] = MetricSpec(
            key=f"{key or formula}_{view}{suffix}", formula=formula, label=f"{label}{labels[view]}{mark}",
            higher_is_better=higher, view=view.split("_")[0], voxels="occupied" if view == "sem_occupied" else "all",
            unit=unit, ranking=ranking, needs="uncertainty" if sigma else needs,
            description=f"{what}{ranked}; {_VIEW_TEXT[view]}",
        )
    return rows


def _table() -> tuple[MetricSpec, ...]:
    prr = _view_rows("prr", "PRR", True, "prediction rejection ratio (Malinin et al. 2019)")
    ece = _view_rows("ece", "ECE", False, "expected calibration error, 15 equal-width bins")
    prr_sigma = _view_rows("prr", "PRR", True, "prediction rejection ratio", ranking="sigma")
    first = (  # the report's order: the paper's six columns, then the second views
        MetricSpec(key="miou", formula="miou", label="mIoU", higher_is_better=True, view="sem",
                   description="SemanticKITTI mIoU: mean IoU over the semantic classes 1..C-1, a class absent from "
                   "ground truth and prediction scoring 0"),
        prr["sem"], ece["sem"],
        MetricSpec(key="iou", formula="iou", label="IoU", higher_is_better=True, view="geo",
                   description="completion IoU of occupancy (class != 0), dataset-level TP / (TP + FP + FN)"),
        prr["geo"], ece["geo"],
        MetricSpec(key="miou_present", formula="miou_present", label="mIoU_present", higher_is_better=True, view="sem",
                   description="mean IoU over the semantic classes present in the ground truth"),
        prr["sem_occupied"], ece["sem_occupied"], prr_sigma["sem"], prr_sigma["geo"],
        MetricSpec(key="precision", formula="precision", label="Precision", higher_is_better=True, view="geo",
                   description="occupancy precision TP / (TP + FP)"),
        MetricSpec(key="recall", formula="recall", label="Recall", higher_is_better=True, view="geo",
                   description="occupancy recall TP / (TP + FN)"),
        prr_sigma["sem_occupied"],
    )
    sem_views = ("sem", "sem_occupied")
    groups = [
        _view_rows("prr_relis", "PRR_relis", True, "PRR as naver/relis computes it (oracle area eps^2/200, about "
                   "PRR (1 - eps)), for comparison with relis-based numbers only"),
        _view_rows("nll", "NLL", False, "negative log-likelihood -log max(p_true, 1e-15), nats", unit="nats"),
        _view_rows("brier", "Brier", False, "Brier score sum_c (p_c - y_c)^2 (over the C classes; over "
                   "{empty, occupied} for geo)", unit="score"),
        _view_rows("ece_adaptive", "aECE", False, "adaptive ECE: 15 equal-mass bins of the confidence"),
        _view_rows("ece_classwise", "cwECE", False, "class-wise ECE (Kull et al. 2019): 15 bins of p_c against "
                   "1[label = c] for every class c, mean over the classes present", views=sem_views),
        _view_rows("auroc", "AUROC", True, "failure-detection AUROC: right versus wrong voxels scored by confidence"),
        _view_rows("fpr95", "FPR95", False, "fraction of wrong voxels accepted at 95 % of the right ones accepted"),
        _view_rows("aurc", "AURC", False, "area under the risk-coverage curve (Geifman et al. 2018)"),
        _view_rows("eaurc", "E-AURC", False, "AURC minus the AURC of the oracle ranking"),
    ]
    for formula, label, higher, what in (
        ("auroc", "AUROC", True, "failure-detection AUROC"), ("fpr95", "FPR95", False, "FPR at 95 % TPR"),
        ("aurc", "AURC", False, "area under the risk-coverage curve"), ("eaurc", "E-AURC", False, "excess AURC"),
    ):
        groups.append(_view_rows(formula, label, higher, what, ranking="sigma"))
    for name, (lo, hi) in zip(RANGE_NAMES, ((0, 20), (20, 35), (35, None))):
        span = f"{lo}-{hi} m" if hi is not None else f"{lo}+ m"
        rows = _view_rows(f"ece_by_range:{name}", f"ECE_{span.replace(' ', '')}", False,
                          f"ECE of the voxels at {span} from the velodyne origin", needs="range",
                          key=f"ece_by_range_{name}")
        groups.append(rows)
    return first + tuple(row for group in groups for row in group.values())


METRIC_SPECS: tuple[MetricSpec, ...] = _table()
"""Every scalar metric, in report order."""

SPECS: dict[str, MetricSpec] = {spec.key: spec for spec in METRIC_SPECS}

RELIS_SPECS: tuple[MetricSpec, ...] = tuple(SPECS[f"prr_relis_{view}"] for view in ("geo", "sem", "sem_occupied"))
"""The PRR as naver/relis computes it, for comparison only (also in ``compute()["relis_comparable"]``)."""


def spec(key: str) -> MetricSpec:
    """The row of ``key``; ConfigError naming the known keys otherwise."""
    try:
        return SPECS[key]
    except KeyError:
        raise ConfigError(f"unknown metric {key!r}; expected one of {', '.join(SPECS)}") from None


def is_higher_better(key: str) -> bool:
    """The direction of metric ``key``."""
    return spec(key).higher_is_better
