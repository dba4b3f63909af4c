"""The sweep's report: :mod:`.tables` (the numbers), :mod:`.figures` (thesis-style plots),
:mod:`.html` (the page), :mod:`.console` (the printed summary), :mod:`.write` (the folder, whole
or not at all)."""

from __future__ import annotations

from forceobs.sensitivity.report.console import console_summary
from forceobs.sensitivity.report.figures import figure_jobs, render_figures
from forceobs.sensitivity.report.html import index_html
from forceobs.sensitivity.report.tables import THESIS, metric_rows, summary, write_metrics_csv
from forceobs.sensitivity.report.write import write_report

__all__ = [
    "THESIS",
    "console_summary",
    "figure_jobs",
    "index_html",
    "metric_rows",
    "render_figures",
    "summary",
    "write_metrics_csv",
    "write_report",
]
