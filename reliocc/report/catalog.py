"""What the report knows by name: metrics, models, conditions, the paper's table layouts, colours.

Every table and figure reads its rows and columns from here, so a model or metric is named,
ordered and coloured the same way everywhere. Model and condition names follow
``docs/architecture.md``; a name the catalog does not know is still reported, after the known ones.
"""

from __future__ import annotations

from dataclasses import dataclass

from corruptions.errors import CorruptionError
from corruptions.naming import CLEAN, CORRUPTIONS, parse_condition
from reliocc.classes import CLASS_NAMES
from reliocc.metrics.specs import METRIC_SPECS, MetricSpec

# CORRUPTIONS: the registered corruptions in report order (the paper's four first), from the library
SEVERITIES = ("weak", "strong")
MISSING_CELL = "\u2013"  # en dash: no file, or the metric is undefined for that run


METRICS: dict[str, MetricSpec] = {m.key: m for m in METRIC_SPECS}
"""Every scalar metric, from the metrics' own table (``reliocc.metrics.specs``): key, label, direction, view."""
SCALAR_METRICS: tuple[str, ...] = tuple(METRICS)
"""Scalar keys of ``OccupancyMetrics.compute()`` the report reads (fractions in [0, 1])."""
PAPER_COLUMNS = ("miou", "prr_sem", "ece_sem", "iou", "prr_geo", "ece_geo")
"""The six columns of the paper's Tables 2 and 3, in its order."""
METHOD_COLUMNS = ("miou", "prr_sem_occupied", "ece_sem_occupied", "prr_sem", "ece_sem", "iou", "prr_geo", "ece_geo")
"""Columns of our Tables 2 and 3: the paper's six in its order, reliability led by the ground-truth-occupied view
(PRR_sem,occ, ECE_sem,occ before the all-voxel PRR_sem, ECE_sem: about 4 in 5 valid voxels are empty, and they
dominate PRR_sem and ECE_sem)."""
FIELD_COLUMNS = ("nll_sem_occupied", "brier_sem_occupied", "ece_adaptive_sem_occupied", "nll_sem", "brier_sem",
                 "ece_adaptive_sem", "nll_geo", "brier_geo", "ece_adaptive_geo")
"""The companion table of Tables 2 and 3 (the "field metrics"): per view, in the method table's order of views, the
proper scores (NLL in nats, the Brier score) and the equal-mass ECE beside the table's equal-width one."""
RELIABILITY_COLUMNS = ("prr_sem", "ece_sem", "prr_geo", "ece_geo")
"""The four columns of the paper's ablation Tables 4 and 5."""
ACCURACY_METRICS = ("miou", "iou")
SECOND_VIEW_COLUMNS = ("miou_present", "prr_relis_sem_occupied", "prr_relis_sem", "prr_relis_geo",
                       "prr_sem_occupied_sigma", "prr_sem_sigma", "prr_geo_sigma")
"""Columns of the other-views table: mIoU over the present classes, the PRR as naver/relis computes it (for
comparison with relis-based numbers), and PRR ranked by a learned sigma (only where a model has one)."""
FAILURE_COLUMNS = ("auroc_sem_occupied", "fpr95_sem_occupied", "aurc_sem_occupied", "eaurc_sem_occupied",
                   "auroc_geo", "fpr95_geo", "aurc_geo", "eaurc_geo")
"""The failure-detection and selective-risk table: AUROC, FPR95, AURC, E-AURC of the GT-occupied semantic view and
the geometric view; the all-voxel semantic view folds out (:data:`FAILURE_ALL_VOXEL_COLUMNS`)."""
FAILURE_ALL_VOXEL_COLUMNS = ("auroc_sem", "fpr95_sem", "aurc_sem", "eaurc_sem")
CALIBRATION_DETAIL_COLUMNS = ("ece_by_range_0_20_sem_occupied", "ece_by_range_20_35_sem_occupied",
                              "ece_by_range_35_inf_sem_occupied", "ece_by_range_0_20_geo", "ece_by_range_20_35_geo",
                              "ece_by_range_35_inf_geo", "ece_classwise_sem_occupied", "ece_classwise_sem")
"""The calibration-detail table: ECE by range from the velodyne origin (0-20, 20-35, > 35 m) of the GT-occupied
semantic and the geometric view, and the class-wise ECE; the all-voxel semantic view by range folds out."""
RANGE_ALL_VOXEL_COLUMNS = ("ece_by_range_0_20_sem", "ece_by_range_20_35_sem", "ece_by_range_35_inf_sem")
MCE_METRICS = ("miou", "iou")
"""The metrics of the mean corruption error (``1 - metric`` is the error, RoboBEV's and Robo3D's convention for an
accuracy score: NDS there, mIoU for Robo3D's segmentation)."""
ERROR_SET_FORMULAS = ("prr", "prr_relis", "auroc", "fpr95", "eaurc")
ERROR_SET_METRICS: tuple[str, ...] = tuple(m.key for m in METRIC_SPECS if m.formula in ERROR_SET_FORMULAS)
"""Metrics that rank a model's own errors against its right voxels (PRR, AUROC, FPR95, E-AURC, by confidence or
sigma): two models are compared on them over one error set only when their argmax is the same
(``reliocc.report.comparability``). AURC is not among them: it is the selective risk itself, accuracy included, so
it compares different error sets on one scale."""


@dataclass(frozen=True, slots=True, kw_only=True)
class StereoSpec:
    """A stereo diagnostic of ``reports/stereo/<condition>.json`` (``total``), a fraction."""

    key: str
    label: str
    higher_is_better: bool

    @property
    def arrow(self) -> str:
        return "\u2191" if self.higher_is_better else "\u2193"


STEREO_COLUMNS: dict[str, StereoSpec] = {
    s.key: s for s in (
        StereoSpec(key="within_5pct", label="within 5 %", higher_is_better=True),
        StereoSpec(key="coverage", label="coverage", higher_is_better=True),
        StereoSpec(key="median_relative_error", label="median rel. error", higher_is_better=False),
    )
}
"""Stereo depth of a condition's val frames against the reference depth: share of reference pixels within 5 %
(covered or not), share with an estimate, median relative error of the covered ones."""


@dataclass(frozen=True, slots=True, kw_only=True)
class Roles:
    """Which models are online networks, offline calibrators and reference predictors (from
    ``evaluate`` in params.yaml, in its order): tables, figures and the reading take them from
    here, so a model a user adds is placed where its role says. References are shown for scale,
    never marked best."""

    online: tuple[str, ...] = ()
    offline: tuple[str, ...] = ()
    references: tuple[str, ...] = ()
    external: tuple[str, ...] = ()  # models of other codebases (``evaluate.external``): their files have no seed

    def unseeded(self, model: str) -> bool:
        """A reference or an external model: one file per condition, no training seed."""
        return model in self.references or model in self.external

    def order(self, models: set[str] | list[str] | tuple[str, ...]) -> list[str]:
        """``models`` in role order (online, offline, external, references, each as listed), unknown ones last."""
        known = (*self.online, *self.offline, *self.external, *self.references)
        present = set(models)
        return [m for m in known if m in present] + sorted(present - set(known))
BASELINE = "baseline"
PROPOSED = "reliocc"
PROPOSED_OFFLINE = "reliocc_cal"
PRIOR = "prior"
"""The reference predictor every condition is compared with: per-voxel training class frequencies (no image)."""

PRR_NOT_COMPARABLE: dict[str, str] = {
    "metac": "MetaC sends the voxels it rejects to the uniform distribution, so its argmax (and IoU) change: its PRR "
             "ranks other predictions than an argmax-keeping method's and is not compared with theirs",
}
"""Why a method changes its base's argmax, by design (the reason the report gives; whether a run's argmax changed
is measured from the data, ``reliocc.report.comparability``, this list standing in only where nothing is
measurable)."""
PRR_COLUMNS = ERROR_SET_METRICS  # the former name


def prr_comparable(model: str, metric: str) -> bool:
    """The static rule: False for an error-set metric of a method of :data:`PRR_NOT_COMPARABLE` (the report uses
    the measured one, ``comparability.ArgmaxChecks.comparable``)."""
    return not (metric in ERROR_SET_METRICS and model in PRR_NOT_COMPARABLE)


NOT_COMPARABLE_MARK = "\u2020"
"""After an error-set metric (:data:`ERROR_SET_METRICS`) of a calibrator whose argmax differs from its base's: never
bold, ranked or compared."""
OTHER_NETWORK_MARK = "\u2021"
"""After an error-set metric of another network than the baseline (its argmax differs): compared as the paper does,
but over its own errors."""

DISPLAY_NAMES: dict[str, str] = {
    "baseline": "Baseline",
    "hau": "+ HAU",
    "dul": "+ DUL",
    "mcd": "+ MCD",
    "reliocc": "+ ReliOcc",
    "reliocc_abs": "+ ReliOcc, absolute only",
    "reliocc_rel": "+ ReliOcc, relative only",
    "temps": "+ TempS",
    "diris": "+ DiriS",
    "metac": "+ MetaC",
    "depts": "+ DeptS",
    "reliocc_cal": "+ ReliOcc (offline)",
    "reliocc_cal_scale": "+ ReliOcc (offline), scaling + affine, no uncertainty terms",
    "reliocc_cal_abs": "+ ReliOcc (offline), + absolute",
    "reliocc_cal_rel": "+ ReliOcc (offline), + relative",
    "reliocc_cal_noaffine": "+ ReliOcc (offline), no affine (argmax kept)",
    "empty": "all empty (trivial)",
    "prior": "training prior (trivial)",
}

_COLOURS: dict[str, str] = {
    "baseline": "#3b6fb6",
    "reliocc": "#d1495b",
    "reliocc_abs": "#edae49",
    "reliocc_rel": "#f08a4b",
    "hau": "#2e936e",
    "dul": "#8e6bb5",
    "mcd": "#4fa3b5",
    "temps": "#7f7f7f",
    "diris": "#b07aa1",
    "metac": "#9c755f",
    "depts": "#59a14f",
    "reliocc_cal": "#8b1e3f",
    "reliocc_cal_scale": "#c9a227",
    "reliocc_cal_abs": "#e17c05",
    "reliocc_cal_rel": "#cc503e",
    "reliocc_cal_noaffine": "#5c2a9d",
    "empty": "#bdbdbd",
    "prior": "#555555",
}
_FALLBACK_COLOURS = ("#1b9e77", "#d95f02", "#7570b3", "#e7298a", "#66a61e", "#e6ab02", "#a6761d")


@dataclass(frozen=True, slots=True, kw_only=True)
class TableSpec:
    """One of the paper's method tables: its rows (models), check-mark columns and metric columns."""

    key: str
    title: str
    caption: str
    rows: tuple[str, ...]
    metrics: tuple[str, ...]
    show_references: bool = False
    flags: tuple[str, ...] = ()
    flag_values: tuple[tuple[bool, ...], ...] = ()
    field_metrics: tuple[str, ...] = ()  # the companion "field metrics" table of the same rows (none: no such table)


ONLINE_TABLE = TableSpec(
    key="online",
    title="Online uncertainty learning (paper Table 2)",
    caption="Each method trained from scratch with the network; clean val split.",
    rows=("baseline", "hau", "dul", "mcd", "reliocc"),
    show_references=True,
    metrics=METHOD_COLUMNS,
    field_metrics=FIELD_COLUMNS,
)
OFFLINE_TABLE = TableSpec(
    key="offline",
    title="Offline calibration of the frozen baseline (paper Table 3)",
    caption="Each calibrator fitted on the calib split, never on val; clean val split. The last row is ReliOcc's "
            "calibrator with `affine: false` (W = I, b = 0 fixed): only its temperature acts, so the argmax, "
            "hence mIoU and IoU, stay the baseline's.",
    rows=("baseline", "temps", "diris", "metac", "depts", "reliocc_cal", "reliocc_cal_noaffine"),
    metrics=METHOD_COLUMNS,
    field_metrics=FIELD_COLUMNS,
)
ABLATION_ONLINE_TABLE = TableSpec(
    key="ablation_online",
    title="Ablation of online uncertainty learning (paper Table 4)",
    caption="Which of ReliOcc's two uncertainty losses is trained; clean val split.",
    rows=("baseline", "reliocc_abs", "reliocc_rel", "reliocc"),
    flags=("Absolute unc.", "Relative unc."),
    flag_values=((False, False), (True, False), (False, True), (True, True)),
    metrics=RELIABILITY_COLUMNS,
)
ABLATION_OFFLINE_TABLE = TableSpec(
    key="ablation_offline",
    title="Ablation of offline calibration (paper Table 5)",
    caption="Which parts of ReliOcc's uncertainty-aware calibration are fitted; clean val split. The paper's "
            "\"Scaling Calib.\" row is TempS (one global temperature). Every ReliOcc row scales by a per-voxel "
            "T_σ = k1 σ + k2 from a σ MLP; `reliocc_cal_scale` fits it with the calibration NLL "
            "alone (no uncertainty loss), with the affine W, b; `reliocc_cal_noaffine` has both uncertainty "
            "losses but no affine part.",
    rows=("baseline", "temps", "reliocc_cal_scale", "reliocc_cal_rel", "reliocc_cal_abs", "reliocc_cal",
          "reliocc_cal_noaffine"),
    flags=("Scaling calib.", "Per-voxel T_σ", "Affine W, b", "Relative unc.", "Absolute unc."),
    flag_values=(
        (False, False, False, False, False),
        (True, False, False, False, False),
        (True, True, True, False, False),
        (True, True, True, True, False),
        (True, True, True, False, True),
        (True, True, True, True, True),
        (True, True, False, True, True),
    ),
    metrics=RELIABILITY_COLUMNS,
)
METHOD_TABLES = (ONLINE_TABLE, OFFLINE_TABLE, ABLATION_ONLINE_TABLE, ABLATION_OFFLINE_TABLE)
SEMANTIC_CLASSES = CLASS_NAMES[1:]


EXTERNAL_MARK = " (external)"
"""Said after the name of a model of another codebase wherever it is shown."""


def display_name(model: str, *, external: bool = False) -> str:
    """Human name of a model or method (its key when the catalog does not know it), marked when external."""
    return DISPLAY_NAMES.get(model, model) + (EXTERNAL_MARK if external else "")


def model_colour(model: str) -> str:
    """A fixed hex colour per model, the same in every figure."""
    if model in _COLOURS:
        return _COLOURS[model]
    index = sum(ord(ch) for ch in model) % len(_FALLBACK_COLOURS)
    return _FALLBACK_COLOURS[index]


def is_condition(name: str) -> bool:
    """Whether ``name`` is an evaluation condition (``clean`` or ``<corruption>-<severity>``), not e.g. ``train+calib``."""
    try:
        parse_condition(name)
    except CorruptionError:
        return False
    return True


def condition_order(conditions: set[str] | list[str] | tuple[str, ...]) -> list[str]:
    """``clean`` first, then corruptions in the paper's order, weak before strong, unknown ones last."""

    def key(condition: str) -> tuple[int, int, int, str]:
        if condition == CLEAN:
            return (0, 0, 0, "")
        corruption, severity = parse_condition(condition)
        c_rank = CORRUPTIONS.index(corruption) if corruption in CORRUPTIONS else len(CORRUPTIONS)
        s_rank = SEVERITIES.index(severity) if severity in SEVERITIES else len(SEVERITIES)
        return (1, c_rank, s_rank, condition)

    return sorted(set(conditions), key=key)
