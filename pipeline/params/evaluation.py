"""``evaluate`` and ``report`` sections: which models and conditions run, metric settings, figures."""

from __future__ import annotations

from pipeline.params.base import StrictModel


class MetricSettings(StrictModel):
    ece_bins: int
    prr_bins: int


class EvaluateParams(StrictModel):
    models: list[str]
    conditions: list[str]
    batch_size: int
    metrics: MetricSettings
    save_samples: int


class ReportParams(StrictModel):
    figure_dpi: int
