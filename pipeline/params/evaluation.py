"""``evaluate`` and ``report`` sections: which models and conditions run, metric settings, figures.

Names in them are checked against the rest of the file (the raw tree, so no other section needs
to be imported): models against ``models.online``, references and calibrators against the
library's names, conditions against the ``corruptions`` levels, ``report.map_condition`` against
``evaluate.conditions``. An unknown name is one line with the closest known one.
"""

from __future__ import annotations

import difflib
import re
from typing import Annotated, Any

from pydantic import Field, StringConstraints, ValidationInfo, field_validator, model_validator

from corruptions.errors import CorruptionError
from corruptions.naming import CLEAN, CLEAN_SEVERITY, condition_name, parse_condition
from pipeline.params.base import StrictModel
from pipeline.params.loading import ParamsError
from reliocc.calibration.config import METHOD_SECTIONS
from reliocc.engine.settings import EvaluationSettings
from reliocc.engine.settings import EXTERNAL_PLACEHOLDERS as PLACEHOLDERS
from reliocc.methods.references import REFERENCES

LIDAR_METHOD = "lidar"
"""The ``method`` of the LiDAR reference network (``reliocc.methods.lidar``): its models go in ``evaluate.lidar``."""
NON_LEVEL_KEYS = ("seed", "backend")
"""Keys of the ``corruptions`` section that are not a corruption's severity mapping."""


def condition_params_key(condition: str) -> str:
    """``fog-strong`` -> ``corruptions.fog.strong``; ``clean`` -> ``corruptions.clean.none``: the level DVC tracks
    for a condition, so changing one severity re-runs only that condition."""
    corruption, severity = parse_condition(condition)
    return f"corruptions.{corruption}.{severity}"


def available_conditions(tree: dict[str, Any]) -> list[str]:
    """``clean`` and every ``<corruption>-<severity>`` the file's ``corruptions`` section defines."""
    section = tree.get("corruptions") or {}
    levels = [(c, s) for c, table in section.items()
              if c not in NON_LEVEL_KEYS and c != CLEAN and isinstance(table, dict) for s in table]
    return [CLEAN, *(f"{c}-{s}" for c, s in levels)]


class ConditionEntry(StrictModel):
    """One condition of ``evaluate.conditions``: its corruption and severity (a level of ``corruptions``)."""

    corruption: str
    severity: str


def _unknown(name: str, known: list[str] | tuple[str, ...]) -> ValueError:
    close = difflib.get_close_matches(name, list(known), n=1)
    hint = f" (did you mean {close[0]!r}?)" if close else ""
    return ValueError(f"unknown {name!r}{hint}; expected one of {', '.join(known)}")


def _check_names(names: list[str], known: list[str] | tuple[str, ...]) -> list[str]:
    for name in names:
        if name not in known:
            raise _unknown(name, known)
    if len(set(names)) != len(names):
        raise ValueError(f"a name is listed twice in {names}")
    return names


class MetricSettings(StrictModel):
    ece_bins: int = Field(ge=1)
    prr_bins: int = Field(ge=2)


class StateSettings(StrictModel):
    """``evaluate.states``: every scan's metric tallies, kept for the bootstrap intervals."""

    prr_bins: int = Field(ge=2)
    street_frames: int = Field(ge=0)


class ExternalModel(StrictModel):
    """One external model (``evaluate.external``, ``docs/external-models.md``): a ``command`` template that
    writes official-format predictions, or a ``model`` factory (``module:factory``) run in process;
    ``deps`` the one path (a folder or file: its code and weights) DVC tracks for it."""

    name: Annotated[str, StringConstraints(pattern=r"^[a-z][a-z0-9_]*$")]
    command: str | None = None
    model: str | None = None
    deps: str

    @model_validator(mode="after")
    def _one_kind(self) -> ExternalModel:
        if (self.command is None) == (self.model is None):
            raise ValueError(f"external model {self.name!r}: give exactly one of command and model")
        if self.command is not None:
            unknown = sorted(set(re.findall(r"{([^{}]*)}", self.command)) - set(PLACEHOLDERS))
            if unknown:
                raise ValueError(f"external model {self.name!r}: unknown placeholder {{{unknown[0]}}} in its command; "
                                 f"expected {', '.join('{' + k + '}' for k in PLACEHOLDERS)}")
        if self.model is not None and ":" not in self.model:
            raise ValueError(f"external model {self.name!r}: model must be 'package.module:factory', got {self.model!r}")
        return self


class EvaluateParams(StrictModel):
    models: list[str]
    lidar: list[str]  # LiDAR reference models (models.online entries whose method reads the scan): clean only
    references: list[str]
    calibration_base: str
    calibrators: list[str]
    conditions: dict[str, ConditionEntry]
    batch_size: int = Field(ge=1)
    workers: int = Field(ge=0)
    threads: int = Field(ge=1)
    metrics: MetricSettings
    states: StateSettings
    save_samples: int = Field(ge=0)
    external: list[ExternalModel]

    def external_model(self, name: str) -> ExternalModel:
        """The ``evaluate.external`` entry called ``name`` (ParamsError naming the known ones)."""
        for entry in self.external:
            if entry.name == name:
                return entry
        raise ParamsError(f"evaluate.external: no model {name!r} (known: {', '.join(e.name for e in self.external) or 'none'})")

    @field_validator("external")
    @classmethod
    def _external_names(cls, entries: list[ExternalModel], info: ValidationInfo) -> list[ExternalModel]:
        names = [e.name for e in entries]
        if len(set(names)) != len(names):
            raise ValueError(f"a name is listed twice in {names}")
        evaluate = (info.context or {}).get("tree", {}).get("evaluate") or {}
        taken = (set(evaluate.get("models") or []) | set(evaluate.get("lidar") or []) | set(evaluate.get("calibrators") or [])
                 | set(REFERENCES))
        clash = sorted(set(names) & taken)
        if clash:
            raise ValueError(f"external model {clash[0]!r} has the name of a built-in model")
        return entries

    @field_validator("models")
    @classmethod
    def _models(cls, names: list[str], info: ValidationInfo) -> list[str]:
        online = ((info.context or {}).get("tree", {}).get("models") or {}).get("online") or {}
        for name in _check_names(names, list(online)):
            if (online.get(name) or {}).get("method") == LIDAR_METHOD:
                raise ValueError(f"{name!r} reads the LiDAR scan (method {LIDAR_METHOD}): list it in evaluate.lidar, "
                                 "not in the camera models run under every condition")
        return names

    @field_validator("lidar")
    @classmethod
    def _lidar(cls, names: list[str], info: ValidationInfo) -> list[str]:
        tree = (info.context or {}).get("tree", {})
        online = ((tree.get("models") or {}).get("online") or {})
        _check_names(names, list(online))
        camera = set((tree.get("evaluate") or {}).get("models") or [])
        for name in names:
            if name in camera:
                raise ValueError(f"{name!r} is in both models and lidar: a LiDAR model is evaluated on clean only")
            if (online.get(name) or {}).get("method") != LIDAR_METHOD:
                raise ValueError(f"{name!r}: a LiDAR model needs method {LIDAR_METHOD} (models.online.{name}.method)")
        return names

    @field_validator("references")
    @classmethod
    def _references(cls, names: list[str]) -> list[str]:
        return _check_names(names, tuple(REFERENCES))

    @field_validator("calibrators")
    @classmethod
    def _calibrators(cls, names: list[str]) -> list[str]:
        return _check_names(names, tuple(METHOD_SECTIONS))

    @field_validator("conditions")
    @classmethod
    def _conditions(cls, conditions: dict[str, ConditionEntry], info: ValidationInfo) -> dict[str, ConditionEntry]:
        available = available_conditions((info.context or {}).get("tree", {}))
        for name, entry in conditions.items():
            if name not in available:
                raise _unknown(name, available)
            try:
                expected = condition_name(entry.corruption, entry.severity) if entry.corruption != CLEAN else CLEAN
            except CorruptionError as exc:
                raise ValueError(str(exc).strip("\"'")) from None
            if expected != name or (entry.corruption == CLEAN and entry.severity != CLEAN_SEVERITY):
                raise ValueError(f"condition {name!r} must be {{corruption: {parse_condition(name)[0]}, severity: "
                                 f"{parse_condition(name)[1]}}}, got {{corruption: {entry.corruption}, severity: {entry.severity}}}")
        return conditions

    @model_validator(mode="after")
    def _state_bins(self) -> EvaluateParams:
        if self.metrics.prr_bins % self.states.prr_bins:
            raise ValueError(f"states.prr_bins ({self.states.prr_bins}) must divide metrics.prr_bins "
                             f"({self.metrics.prr_bins}): a scan's PRR histogram is the fine one coarsened")
        return self

    def evaluation_settings(self, seed: int, *, states: bool = False, samples: bool = True) -> EvaluationSettings:
        """The library's settings of one evaluation: ``seed`` draws MC dropout's test masks; ``states``
        keeps every scan's tallies (``evaluate.states``); ``samples`` keeps ``save_samples`` scans."""
        return EvaluationSettings(batch_size=self.batch_size, workers=self.workers, ece_bins=self.metrics.ece_bins,
                                  prr_bins=self.metrics.prr_bins, save_samples=self.save_samples if samples else 0,
                                  seed=seed, state_prr_bins=self.states.prr_bins if states else 0,
                                  street_frames=self.states.street_frames)

    @model_validator(mode="after")
    def _extra_seed_models(self, info: ValidationInfo) -> EvaluateParams:
        tree = (info.context or {}).get("tree", {})
        models = ((tree.get("train") or {}).get("extra_seeds") or {}).get("models") or []
        unknown = [m for m in models if m not in self.models] if isinstance(models, list) else []
        if unknown:
            raise ValueError(f"train.extra_seeds.models names {unknown[0]!r}, which is not one of evaluate.models "
                             f"({', '.join(self.models)})")
        return self

    @model_validator(mode="after")
    def _calibration_base(self) -> EvaluateParams:
        if self.calibrators and self.calibration_base not in self.models:
            raise ValueError(f"calibration_base {self.calibration_base!r} (the frozen network the calibrators are fitted on) "
                             f"must be one of evaluate.models ({', '.join(self.models)})")
        return self


class IntervalParams(StrictModel):
    """``report.intervals``: the level of every interval of the report (street-jackknife t, ``docs/statistics.md``)."""

    level: float = Field(gt=0, lt=1)


SECONDARY_PARTS = ("claim", "robustness")
MARGIN_SCALES = ("absolute", "relative")
MARGIN_METRICS = ("miou", "iou")


class FamiliesParams(StrictModel):
    """``report.families``: which tests at the corrupted conditions make the secondary family (Holm-adjusted)."""

    secondary: list[str]

    @field_validator("secondary")
    @classmethod
    def _secondary(cls, names: list[str]) -> list[str]:
        return _check_names(names, SECONDARY_PARTS)


class MarginParams(StrictModel):
    """One non-inferiority margin: a fraction (``absolute``: 0.007 = 0.7 pp) or a share of the reference's value
    (``relative``: 0.05 = 5 %)."""

    margin: float = Field(gt=0, lt=1)
    scale: str

    @field_validator("scale")
    @classmethod
    def _scale(cls, scale: str) -> str:
        if scale not in MARGIN_SCALES:
            raise _unknown(scale, MARGIN_SCALES)
        return scale


class AttributionParams(StrictModel):
    """``report.attribution``: the models evaluated on the attribution variants (``<condition>@clean-stereo``,
    ``<condition>@clean-images``: stage ``attribution@<condition>``) of each of ``conditions``; the report expects
    and reads them."""

    models: list[str]
    conditions: list[str]

    @field_validator("models")
    @classmethod
    def _models(cls, names: list[str], info: ValidationInfo) -> list[str]:
        evaluated = list(((info.context or {}).get("tree", {}).get("evaluate") or {}).get("models") or [])
        return _check_names(names, evaluated) if evaluated else names

    @field_validator("conditions")
    @classmethod
    def _conditions(cls, names: list[str], info: ValidationInfo) -> list[str]:
        if CLEAN in names:
            raise ValueError(f"{CLEAN!r} has no attribution variants (nothing in it is corrupted)")
        evaluated = list(((info.context or {}).get("tree", {}).get("evaluate") or {}).get("conditions") or {})
        return _check_names(names, evaluated) if evaluated else names


class ReportParams(StrictModel):
    """How ``reliocc report`` draws its figures and judges the paper's claims (``docs/statistics.md``)."""

    figure_dpi: int = Field(ge=30, le=600)
    map_samples: int = Field(ge=0)
    map_condition: str
    intervals: IntervalParams
    families: FamiliesParams
    non_inferiority: dict[str, MarginParams]
    attribution: AttributionParams

    @field_validator("non_inferiority")
    @classmethod
    def _margins(cls, margins: dict[str, MarginParams]) -> dict[str, MarginParams]:
        for name in margins:
            if name not in MARGIN_METRICS:
                raise _unknown(name, MARGIN_METRICS)
        return margins

    @field_validator("map_condition")
    @classmethod
    def _map_condition(cls, condition: str, info: ValidationInfo) -> str:
        try:
            parse_condition(condition)
        except CorruptionError as exc:  # UnknownCorruption is a KeyError, which pydantic would not report
            raise ValueError(str(exc).strip("\"'")) from None
        conditions = list(((info.context or {}).get("tree", {}).get("evaluate") or {}).get("conditions") or {})
        if conditions and condition not in conditions:
            raise _unknown(condition, conditions)
        return condition


def extra_seeds(tree: dict[str, Any], where: str = "params") -> tuple[tuple[int, ...], tuple[str, ...]]:
    """``train.extra_seeds`` of the raw tree as (seeds, models): more training seeds for some online models (the
    claim's baseline and ReliOcc) on top of ``train.seeds``; ((), ()) when absent. ValueError (one line) for
    seeds that are not distinct non-negative integers disjoint from ``train.seeds``, or a model not in
    ``evaluate.models``."""
    train = tree.get("train") or {}
    section = train.get("extra_seeds")
    if section is None:
        return (), ()
    if not isinstance(section, dict) or set(section) != {"models", "seeds"}:
        raise ValueError(f"{where}: train.extra_seeds: expected a mapping with keys models and seeds, got {section!r}")
    seeds, models = section["seeds"], section["models"]
    base = train.get("seeds") or [0]
    if (not isinstance(seeds, list) or len(set(map(repr, seeds))) != len(seeds)
            or not all(isinstance(k, int) and not isinstance(k, bool) and k >= 0 for k in seeds)):
        raise ValueError(f"{where}: train.extra_seeds.seeds: expected distinct non-negative integers, got {seeds!r}")
    if set(seeds) & set(base):
        raise ValueError(f"{where}: train.extra_seeds.seeds {sorted(set(seeds) & set(base))} are already in train.seeds")
    evaluated = list((tree.get("evaluate") or {}).get("models") or [])
    if not isinstance(models, list):
        raise ValueError(f"{where}: train.extra_seeds.models: expected a list of model names, got {models!r}")
    try:
        _check_names(models, evaluated)
    except ValueError as exc:
        raise ValueError(f"{where}: train.extra_seeds.models: {exc}") from None
    return tuple(sorted(seeds)), tuple(models)
