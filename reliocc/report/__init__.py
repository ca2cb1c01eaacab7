"""The benchmark report: paper-shaped tables, figures, summary.json and an honest reading.

Built only from the per-run files on disk (``docs/architecture.md``, "Per-run files the report
reads"); ``reliocc report`` is its command line. See ``docs/report.md``.
"""

from reliocc.report.build import ReportResult, ReportSettings, ReportSources, build_report

__all__ = ["ReportResult", "ReportSettings", "ReportSources", "build_report"]
