"""Where the benchmark's artifacts live, and which stage makes each: the one place the layout is spelled.

    data/dataset/                         the dataset folder (manifest.json)                  stage data
    data/stereo/                          stereo depth of the train and calib frames          stage stereo
    data/conditions/<K>/                  a condition's val frames and their stereo depth     stage condition@K
    models/seed<S>/<model>.pt             an online network of training seed S                stage train@<model>-<S>
                                          (a seed of train.extra_seeds: train_extra@<model>-<S>)
                                          (a LiDAR model of evaluate.lidar)                   stage train_lidar@<model>-<S>
    models/reference/<name>.pt            a reference predictor (no seed)                     stage reference@<name>
    models/seed<S>/offline/<name>.pt      an offline calibrator on seed S's base network      stage calibrate@<S>
    models/seed<S>/offline/resamples/<name>@r<k>.pt   its fit on bootstrap resample k of the calib streets  stage calibrate@<S>
    reports/train/seed<S>/<model>.csv     a network's training log
    reports/calibration/seed<S>/<name>.csv  a calibrator's fitting curve
    reports/metrics/<K>/seed<S>/<head>.json   a head's metrics under K (references: no seed<S>/)  stage evaluate@K
    reports/metrics/clean/seed<S>/resamples/<name>@r<k>.json   a resampled calibrator's (clean only, no samples
                                          or states)                                           stage evaluate@clean
    artifacts/samples/<K>/..., artifacts/states/<K>/...   the same layout, .npz
    artifacts/predictions/<name>/<K>/     an external model's predictions under K         stage external@...
    reports/external/<K>/<name>.json      its metrics (and <name>.npz: its per-scan states)  stage external@...

``tests/test_layout.py`` checks that ``dvc.yaml``'s stages write exactly these paths. Paths are
relative to the project (the DVC root) unless a ``Layout`` is given other folders.
"""

from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

from reliocc.seeds import seed_folder

__all__ = ["ATTRIBUTION_VARIANTS", "CLEAN_IMAGES", "CLEAN_STEREO", "Layout", "OFFLINE_FOLDER", "REFERENCE_FOLDER",
           "RESAMPLES_FOLDER", "parse_resample_head", "resample_file", "resample_head", "variant_name", "variant_of"]

REFERENCE_FOLDER = "reference"
OFFLINE_FOLDER = "offline"
RESAMPLES_FOLDER = "resamples"
"""The folder, beside a seed's calibrators and their clean metrics, of their fits on bootstrap resamples."""
_RESAMPLE_MARK = "@r"


def resample_head(name: str, resample: int) -> str:
    """``temps@r2``: calibrator ``name`` fitted on bootstrap resample ``resample`` of the calib streets."""
    if isinstance(resample, bool) or not isinstance(resample, int) or resample < 0:
        raise ValueError(f"a resample index is an integer >= 0, got {resample!r}")
    return f"{name}{_RESAMPLE_MARK}{resample}"


def parse_resample_head(head: str) -> tuple[str, int] | None:
    """``temps@r2`` -> (``temps``, 2); None for any other name."""
    name, mark, digits = head.rpartition(_RESAMPLE_MARK)
    if not mark or not name or not digits.isdigit() or resample_head(name, int(digits)) != head:
        return None
    return name, int(digits)


def resample_file(folder: Path, name: str, resample: int, suffix: str) -> Path:
    """``<folder>/resamples/<name>@r<k><suffix>``: a resampled calibrator's file beside its single fit's folder."""
    return Path(folder) / RESAMPLES_FOLDER / f"{resample_head(name, resample)}{suffix}"


CLEAN_STEREO = "clean-stereo"
"""Attribution variant: the condition's corrupted images with the clean stereo depth."""
CLEAN_IMAGES = "clean-images"
"""Attribution variant: the clean images with the condition's (corrupted) stereo depth."""
ATTRIBUTION_VARIANTS = (CLEAN_STEREO, CLEAN_IMAGES)
VARIANT_SEPARATOR = "@"


def variant_name(condition: str, variant: str) -> str:
    """``fog-strong`` + ``clean-stereo`` -> ``fog-strong@clean-stereo`` (a folder of the metrics and states trees)."""
    return f"{condition}{VARIANT_SEPARATOR}{variant}"


def variant_of(name: str) -> tuple[str, str] | None:
    """``fog-strong@clean-stereo`` -> (``fog-strong``, ``clean-stereo``); None for a plain condition or an unknown
    variant."""
    condition, sep, variant = str(name).partition(VARIANT_SEPARATOR)
    return (condition, variant) if sep and variant in ATTRIBUTION_VARIANTS else None


@dataclass(frozen=True, slots=True, kw_only=True)
class Layout:
    """The artifact folders (defaults: the pipeline's) and every artifact path built from them."""

    dataset: Path = Path("data/dataset")
    stereo: Path = Path("data/stereo")
    conditions: Path = Path("data/conditions")
    models: Path = Path("models")
    train_logs: Path = Path("reports/train")
    calibration_logs: Path = Path("reports/calibration")
    metrics: Path = Path("reports/metrics")
    samples: Path = Path("artifacts/samples")
    states: Path = Path("artifacts/states")
    predictions: Path = Path("artifacts/predictions")
    external: Path = Path("reports/external")

    def condition(self, name: str) -> Path:
        """``data/conditions/<name>``: the condition's val frames (both cameras) and their stereo depth."""
        return self.conditions / name

    def checkpoint(self, model: str, seed: int | None) -> Path:
        """``models/seed<S>/<model>.pt``, or ``models/reference/<model>.pt`` for a reference (``seed`` None)."""
        folder = REFERENCE_FOLDER if seed is None else seed_folder(seed)
        return self.models / folder / f"{model}.pt"

    def calibrator(self, name: str, seed: int) -> Path:
        """``models/seed<S>/offline/<name>.pt``: a calibrator fitted on seed S's calibration base."""
        return self.offline(seed) / f"{name}.pt"

    def offline(self, seed: int) -> Path:
        return self.models / seed_folder(seed) / OFFLINE_FOLDER

    def resampled_calibrator(self, name: str, seed: int, resample: int) -> Path:
        """``models/seed<S>/offline/resamples/<name>@r<k>.pt``: the calibrator fitted on resample k (``calibrate@S``)."""
        return resample_file(self.offline(seed), name, resample, ".pt")

    def resample_results(self, kind: str, condition: str, seed: int) -> Path:
        """``reports/metrics/<K>/seed<S>/resamples`` (``kind`` ``metrics``): the resampled calibrators' results."""
        return self.results(kind, condition, seed) / RESAMPLES_FOLDER

    def train_log(self, model: str, seed: int) -> Path:
        return self.train_logs / seed_folder(seed) / f"{model}.csv"

    def calibration_log_folder(self, seed: int) -> Path:
        return self.calibration_logs / seed_folder(seed)

    def results(self, kind: str, condition: str, seed: int | None = None) -> Path:
        """The folder of a condition's ``metrics`` (.json), ``samples`` or ``states`` (.npz), of seed S (or the
        references' folder, ``seed`` None)."""
        root = {"metrics": self.metrics, "samples": self.samples, "states": self.states}[kind]
        return root / condition if seed is None else root / condition / seed_folder(seed)

    def result(self, kind: str, condition: str, head: str, seed: int | None = None) -> Path:
        suffix = ".json" if kind == "metrics" else ".npz"
        return self.results(kind, condition, seed) / f"{head}{suffix}"

    def external_predictions(self, name: str, condition: str) -> Path:
        """``artifacts/predictions/<name>/<K>``: ``sequences/SS/predictions/FFFFFF.label`` (+ ``.conf.npz``)."""
        return self.predictions / name / condition

    def external_result(self, name: str, condition: str, suffix: str = ".json") -> Path:
        """``reports/external/<K>/<name>.json`` (metrics) or ``.npz`` (per-scan states) of an external model."""
        return self.external / condition / f"{name}{suffix}"

    @staticmethod
    def checkpoint_stage(model: str, seed: int | None, extra: bool = False) -> str:
        """The DVC stage that writes a checkpoint: ``train@<model>-<S>``, ``train_extra@<model>-<S>`` for a seed of
        ``train.extra_seeds`` (``extra``) or ``reference@<model>``."""
        if seed is None:
            return f"reference@{model}"
        return f"{'train_extra' if extra else 'train'}@{model}-{seed}"

    @staticmethod
    def lidar_stage(model: str, seed: int) -> str:
        """The DVC stage that trains a LiDAR model of ``evaluate.lidar``: ``train_lidar@<model>-<S>``."""
        return f"train_lidar@{model}-{seed}"

    @staticmethod
    def calibrator_stage(seed: int) -> str:
        return f"calibrate@{seed}"

    @staticmethod
    def condition_stage(condition: str) -> str:
        return f"condition@{condition}"
