"""The benchmark report: paper-shaped tables, figures, summary.json and an honest reading.

Built only from the per-run files on disk (``docs/architecture.md``, "Per-run files the report
reads"); ``reliocc report`` is its command line and ``build.build_report`` its entry point. See
``docs/report.md``. This package file imports nothing: import the modules.
"""
