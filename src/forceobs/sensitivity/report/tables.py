"""The sweep report's numbers: metrics.csv rows and summary.json (thesis 001, Tables 4.1/4.2)."""

from __future__ import annotations

import csv
from pathlib import Path
from typing import Any

import numpy as np

from forceobs.io.files import jsonable
from forceobs.sensitivity.sweep import AXES, SweepResult
from forceobs.version import __version__

#: The thesis' findings (001, sec. 4.2) to print beside ours.
THESIS = {
    "table_4_2_mae_traj1": {"x": 0.0039, "y": 0.0023, "z": 0.0082},
    "table_4_2_rms_traj1": {"x": 0.0502, "y": 0.0500, "z": 0.0128},
    "table_4_2_mae_traj2": {"x": 0.0018, "y": 0.0015, "z": 0.0062},
    "table_4_2_rms_traj2": {"x": 0.0500, "y": 0.0500, "z": 0.0118},
    "residual_error_10pct_coulomb_Nm": 0.3,
    "S_max": "about 0.3 (x, y: joint 3, trajectory 1); about 0.5 (z: joint 4, trajectory 2)",
    "mape_10pct_threshold_pct": {"x": 1.0, "y": 1.0, "z_traj1": 5.0, "z_traj2": 3.0},
}


def metric_rows(result: SweepResult) -> list[dict[str, Any]]:
    """Rows of metrics.csv: the ideal case, then every trajectory/parameter/target/level."""
    rows: list[dict[str, Any]] = []
    names = result.robot.dof_names
    for tr in result.trajectories.values():
        ic = tr.ideal
        for a, ax in enumerate(AXES):
            rows.append(dict(trajectory=tr.name, parameter="none", target="", level=0.0, unit="",
                             quantity="force", component=ax, mae=ic.force_mae[a],
                             rmse=ic.force_rmse[a], mape=ic.force_mape[a], moving_error=""))
        for j, n in enumerate(names):
            rows.append(dict(trajectory=tr.name, parameter="none", target="", level=0.0, unit="",
                             quantity="residual", component=n, mae=ic.residual_mae[j],
                             rmse=ic.residual_rmse[j], mape="", moving_error=""))
        for pr in tr.parameters.values():
            for i, target in enumerate(pr.targets):
                for k, lv in enumerate(pr.levels):
                    base = dict(trajectory=tr.name, parameter=pr.parameter, target=target,
                                level=float(lv), unit=pr.unit)
                    for a, ax in enumerate(AXES):
                        rows.append(dict(base, quantity="force", component=ax,
                                         mae=pr.force_mae[i, k, a], rmse=pr.force_rmse[i, k, a],
                                         mape=pr.force_mape[i, k, a], moving_error=""))
                    for j, n in enumerate(names):
                        mv = pr.residual_moving[i, k, j]
                        rows.append(dict(base, quantity="residual", component=n,
                                         mae=pr.residual_mae[i, k, j],
                                         rmse=pr.residual_rmse[i, k, j], mape="",
                                         moving_error="" if not np.isfinite(mv) else mv))
    return rows


def write_metrics_csv(result: SweepResult, path: Path) -> None:
    """metrics.csv: one row per (trajectory, parameter, target, level, quantity, component).

    Force rows: ``mae``/``rmse`` in N over the whole run, ``mape`` in % in the contact window.
    Residual rows: ``mae``/``rmse`` of ``r - tau_ext`` in N m; ``moving_error`` the median
    ``|r - tau_ext|`` while the joint moves (friction parameters, extreme levels).
    """
    cols = ["trajectory", "parameter", "target", "level", "unit", "quantity", "component",
            "mae", "rmse", "mape", "moving_error"]
    with open(path, "w", newline="") as fh:
        w = csv.DictWriter(fh, fieldnames=cols)
        w.writeheader()
        for row in metric_rows(result):
            w.writerow({k: (f"{v:.9g}" if isinstance(v, (float, np.floating)) else v)
                        for k, v in row.items()})


def summary(result: SweepResult, files: list[str]) -> dict[str, Any]:
    """summary.json content: settings, ideal tables, S, thresholds, residual check, timings."""
    s = result.settings
    names = result.robot.dof_names
    ideal = {}
    parts = {}
    for tr in result.trajectories.values():
        ic = tr.ideal
        ideal[tr.name] = {
            "table_4_1_residual": {n: {"mae": ic.residual_mae[j], "rmse": ic.residual_rmse[j]}
                                   for j, n in enumerate(names)},
            "table_4_2_force": {ax: {"mae": ic.force_mae[a], "rmse": ic.force_rmse[a],
                                     "mape": ic.force_mape[a]} for a, ax in enumerate(AXES)},
            "mape_window_s": list(ic.window), "samples": tr.samples,
        }
        parts[tr.name] = {p: {"how": pr.how, "seconds": pr.seconds, "featured": pr.featured,
                              "rerun_deviation": pr.rerun_deviation, "targets": pr.targets}
                          for p, pr in tr.parameters.items()}
    return jsonable({
        "forceobs": __version__,
        "study": "sensitivity of the momentum-observer force estimate to model errors "
                 "(thesis 001, ch. 4)",
        "settings": s.to_dict(),
        "robot": {"name": result.robot.name, "nv": result.robot.nv, "joints": names,
                  "frame": next(iter(result.trajectories.values())).sim_settings.get("frame")
                  if result.trajectories else None},
        "simulation": {t: tr.sim_settings for t, tr in result.trajectories.items()},
        "units": {"force_mae": "N", "force_rmse": "N", "force_mape": "%", "residual": "N m",
                  "S": "N per % (N per mm for offset)", "levels": "% (mm for offset)"},
        "ideal": ideal,
        "sensitivity": result.sensitivities(),
        "thresholds": result.thresholds(),
        "residual_check": result.residual_check(),
        "parts": parts,
        "timings": result.timings,
        "notes": result.notes,
        "thesis": THESIS,
        "files": files,
    })
