"""The sweep's report written into its folder atomically: metrics.csv, summary.json, the PNG
figures, index.html (and the nominal run's browser page)."""

from __future__ import annotations

import json
import time
from pathlib import Path
from typing import Any

from forceobs.io.files import output_folder
from forceobs.sensitivity.report.figures import RunPage, render_figures
from forceobs.sensitivity.report.html import index_html
from forceobs.sensitivity.report.tables import summary, write_metrics_csv
from forceobs.sensitivity.sweep import SweepResult
from forceobs.sensitivity.sweep.run import finish_cache


def write_report(result: SweepResult, out: Path, *, processes: int = 1,
                 run_page: RunPage | None = None, started: float | None = None,
                 progress: bool = False) -> dict[str, Any]:
    """Write metrics.csv, summary.json, the PNGs and index.html into ``out``; return the summary.

    Through :func:`forceobs.io.files.output_folder` (the user's files stay; figures an earlier
    report wrote and this one does not are removed).

    Args:
        processes: Forked processes drawing the figures.
        run_page: Writes the browser view of the nominal run (e.g.
            :func:`forceobs.viz.save_run_html`); ``None``: no view.
        started: ``time.perf_counter()`` at the command's start: adds ``report_s`` and ``total_s``
            to the timings (summary.json, index.html and the console).
    """
    t_report = time.perf_counter()
    with output_folder(out, command="sweep") as tmp:
        write_metrics_csv(result, tmp / "metrics.csv")
        images, view = render_figures(result, tmp, processes=processes, run_page=run_page,
                                      progress=progress)
        extra: list[str] = []
        files = ["metrics.csv", *images]
        if view:
            files.append(view)
            extra.append(f"<h2>Nominal run in the browser</h2><p><a href='{view}'>{view}</a>"
                         " (robot, contact trail, true and estimated force).</p>")
        files += ["summary.json", "index.html"]
        if started is not None:
            now = time.perf_counter()
            result.timings["sweep_s"] = result.timings.pop("total_s",
                                                           result.timings.get("sweep_s", 0.0))
            result.timings["report_s"] = now - t_report
            result.timings["total_s"] = now - started
        summ = summary(result, files)
        (tmp / "summary.json").write_text(json.dumps(summ, indent=1) + "\n")
        (tmp / "index.html").write_text(index_html(summ, images, extra))
    finish_cache(out)
    return summ
