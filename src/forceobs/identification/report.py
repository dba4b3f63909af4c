"""The sweep's report: metrics.csv, summary.json, PNG figures and index.html, written atomically.

Figures in the style of thesis 001, ch. 4: estimate vs truth in the ideal case (Fig. 4.10), all
joints at the extreme levels (4.15/4.16), error vs uncertainty for one joint with the fitted
sensitivity (4.19/4.20), sensitivity bars per joint and axis (4.21/4.22), MAPE vs all-joint
uncertainty with the 10 % threshold (4.23/4.24). The whole report is built in a temporary folder
and moved into place at the end, ``summary.json`` and ``index.html`` last: an interrupted sweep
leaves no half-written file (finished parts stay in ``cache/`` for ``--resume``).
"""

from __future__ import annotations

import csv
import html
import json
import math
import multiprocessing as mp
import time
from collections.abc import Callable
from pathlib import Path
from typing import Any

import numpy as np

from ..files import output_folder
from ..plotting import plots_available, pyplot
from .sweep import AXES, SweepResult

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

COLORS = {"x": "#1f77b4", "y": "#2ca02c", "z": "#d62728", "truth": "#222222"}


def _jsonable(obj: Any) -> Any:
    if isinstance(obj, dict):
        return {str(k): _jsonable(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_jsonable(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _jsonable(obj.tolist())
    if isinstance(obj, (np.floating, float)):
        f = float(obj)
        return f if math.isfinite(f) else None
    if isinstance(obj, (np.integer,)):
        return int(obj)
    if isinstance(obj, Path):
        return str(obj)
    return obj


# ------------------------------------------------------------------ tables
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
    from .. import __version__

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
    return _jsonable({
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


# ------------------------------------------------------------------ figures
def _fig(nrows: int, ncols: int, w: float = 5.2, h: float = 2.3):  # noqa: ANN202
    plt = pyplot()

    fig, axs = plt.subplots(nrows, ncols, figsize=(w * ncols, h * nrows + 0.5), squeeze=False)
    # fixed margins (constrained_layout doubles the drawing time)
    fig.subplots_adjust(left=0.75 / (w * ncols), right=1 - 0.15 / (w * ncols),
                        bottom=0.5 / (h * nrows + 0.5), top=1 - 0.75 / (h * nrows + 0.5),
                        hspace=0.35 if nrows > 1 else 0.2, wspace=0.22)
    for ax in axs.flat:
        ax.grid(True, alpha=0.3)
        ax.spines[["top", "right"]].set_visible(False)
    return fig, axs


def _save(fig, path: Path) -> None:  # noqa: ANN001
    fig.savefig(path, dpi=100)
    pyplot().close(fig)


def plot_estimate(result: SweepResult, path: Path) -> None:
    """Fig. 4.10: estimated vs true contact force, ideal case, one column per trajectory."""
    trs = list(result.trajectories.values())
    fig, axs = _fig(3, len(trs))
    for c, tr in enumerate(trs):
        for a, ax_name in enumerate(AXES):
            ax = axs[a, c]
            ax.plot(tr.t, tr.truth[:, a], color=COLORS["truth"], lw=2.2, label="true")
            ax.plot(tr.t, tr.nominal[:, a], color=COLORS[ax_name], lw=1.2, ls="--",
                    label="estimate")
            ax.set_ylabel(f"$F_{ax_name}$ [N]")
            if a == 0:
                ax.set_title(f"{tr.name}: ideal case (exact model)")
                ax.legend(loc="upper right", fontsize=8, frameon=False)
        axs[-1, c].set_xlabel("time [s]")
    fig.suptitle("Estimated vs true contact force (cf. thesis Fig. 4.10)", fontsize=11)
    _save(fig, path)


def plot_all_targets(result: SweepResult, parameter: str, which: str, path: Path) -> None:
    """Fig. 4.15/4.16 (``which="all"``) or 4.17/4.18 (``"one"``): estimates at extreme levels."""
    trs = [tr for tr in result.trajectories.values() if parameter in tr.parameters]
    fig, axs = _fig(3, len(trs))
    for c, tr in enumerate(trs):
        pr = tr.parameters[parameter]
        s = pr.series
        lo, hi = pr.levels.min(), pr.levels.max()
        who = "all joints" if which == "all" else pr.featured
        if parameter == "offset":
            who = "x, y and z" if which == "all" else f"axis {pr.featured}"
        for a, ax_name in enumerate(AXES):
            ax = axs[a, c]
            ax.plot(tr.t, tr.truth[:, a], color=COLORS["truth"], lw=2.2, label="true")
            ax.plot(s["t"], s[f"{which}_hi"][:, a], color=COLORS[ax_name], lw=1.1, ls="--",
                    label=f"{hi:+g} {pr.unit}")
            ax.plot(s["t"], s[f"{which}_lo"][:, a], color=COLORS[ax_name], lw=1.1, ls=":",
                    alpha=0.8, label=f"{lo:+g} {pr.unit}")
            ax.set_ylabel(f"$F_{ax_name}$ [N]")
            if a == 0:
                ax.set_title(f"{tr.name}: {parameter} error on {who}")
                ax.legend(loc="upper right", fontsize=8, frameon=False, ncol=3)
        axs[-1, c].set_xlabel("time [s]")
    ref = "4.15/4.16" if which == "all" else "4.17/4.18"
    fig.suptitle(f"Force estimate with a {parameter} error (cf. thesis Fig. {ref})", fontsize=11)
    _save(fig, path)


def plot_residual_error(result: SweepResult, parameter: str, path: Path) -> None:
    """Fig. 4.12-4.14: residual error per joint with the parameter wrong on all joints.

    For friction the error equals the injected one while a joint moves: ``u Fc_j sign(qd_j)``
    (dashed lines at ``+-|u| Fc_j``) -- 0.3 N m for 10 % of 3 N m in the thesis.
    """
    from ..observers.momentum import resolve_friction

    trs = [tr for tr in result.trajectories.values() if parameter in tr.parameters
           and "res_hi" in tr.parameters[parameter].series]
    fr = resolve_friction(result.robot, result.settings.friction)
    names = result.robot.dof_names
    fig, axs = _fig(2, max(1, len(trs)), h=2.6)
    colors = [f"C{j % 10}" for j in range(len(names))]
    for c, tr in enumerate(trs):
        pr = tr.parameters[parameter]
        s = pr.series
        for r, (key, lv) in enumerate((("res_hi", pr.levels.max()), ("res_lo", pr.levels.min()))):
            ax = axs[r, c]
            top = 0.0
            for j, n in enumerate(names):
                ax.plot(s["t"], s[key][:, j], color=colors[j], lw=0.9, label=n)
                nominal = getattr(fr, "Fc", None)
                if parameter == "coulomb" and nominal is not None:
                    ref = abs(lv) / 100 * nominal[j]
                    top = max(top, ref)
                    ax.axhline(ref, color=colors[j], ls="--", lw=0.6, alpha=0.6)
                    ax.axhline(-ref, color=colors[j], ls="--", lw=0.6, alpha=0.6)
            if top > 0:                  # the plateaus, not the spikes where joints stop
                ax.set_ylim(-2.5 * top, 2.5 * top)
            ax.set_ylabel("$r - \\tau_{ext}$ [N m]")
            ax.set_title(f"{tr.name}: {parameter} {lv:+g} {pr.unit} on all joints")
            if r == 0 and c == 0:
                ax.legend(fontsize=7, frameon=False, ncol=4, loc="lower right")
        axs[-1, c].set_xlabel("time [s]")
    fig.suptitle(f"Residual error with a {parameter} error on all joints (cf. thesis Fig. "
                 "4.12-4.14)", fontsize=11)
    _save(fig, path)


def plot_error_vs_uncertainty(result: SweepResult, parameter: str, path: Path) -> None:
    """Fig. 4.19/4.20: MAE and RMSE per axis vs the uncertainty of one target, with the fit."""
    from . import metrics

    trs = [tr for tr in result.trajectories.values() if parameter in tr.parameters]
    fig, axs = _fig(2, len(trs), h=2.9)
    for c, tr in enumerate(trs):
        pr = tr.parameters[parameter]
        i = pr.targets.index(pr.featured)
        u = pr.levels
        for r, (name, arr) in enumerate((("MAE", pr.force_mae), ("RMSE", pr.force_rmse))):
            ax = axs[r, c]
            for a, ax_name in enumerate(AXES):
                y = arr[i, :, a]
                fit = metrics.sensitivity(u, y)
                ax.plot(u, y, "o", ms=3.5, color=COLORS[ax_name])
                uu = np.linspace(u.min(), u.max(), 101)
                ax.plot(uu, fit["S"] * np.abs(uu) + fit["E0"], "-", lw=1, color=COLORS[ax_name],
                        label=f"{ax_name}: S = {fit['S']:.3g} N/{pr.unit} (R² {fit['r2']:.3f})")
            ax.set_ylabel(f"$E_{{{name.lower()}}}$ [N]")
            ax.legend(fontsize=7.5, frameon=False, loc="upper center")
            if r == 0:
                ax.set_title(f"{tr.name}: {parameter} error on {pr.featured}")
        axs[-1, c].set_xlabel(f"uncertainty [{pr.unit}]")
    fig.suptitle(f"Force error vs {parameter} uncertainty, one target (cf. thesis Fig. "
                 "4.19/4.20)", fontsize=11)
    _save(fig, path)


def plot_sensitivity(result: SweepResult, parameter: str, path: Path) -> None:
    """Fig. 4.21/4.22: |S| per target and axis (MAE bars solid, RMSE hatched)."""
    sens = [r for r in result.sensitivities() if r["parameter"] == parameter
            and r["target"] != "all"]
    trs = [tr for tr in result.trajectories.values() if parameter in tr.parameters]
    fig, axs = _fig(1, len(trs), w=max(5.2, 0.75 * len(trs[0].parameters[parameter].targets)),
                    h=3.4)
    for c, tr in enumerate(trs):
        pr = tr.parameters[parameter]
        targets = pr.targets[:-1]
        x = np.arange(len(targets))
        ax = axs[0, c]
        width = 0.13
        for a, ax_name in enumerate(AXES):
            for m, (metric, hatch) in enumerate((("mae", None), ("rmse", "///"))):
                vals = [abs(next(r["S"] for r in sens if r["trajectory"] == tr.name and
                                 r["target"] == t and r["axis"] == ax_name and
                                 r["metric"] == metric) or 0.0) for t in targets]
                off = (a * 2 + m - 2.5) * width
                ax.bar(x + off, vals, width, color=COLORS[ax_name], hatch=hatch,
                       alpha=0.9 if m == 0 else 0.55, edgecolor="white" if m == 0 else
                       COLORS[ax_name], label=f"$S_{{{metric}}}$ {ax_name}")
        ax.set_xticks(x, [t.replace("joint", "j") for t in targets])
        ax.set_ylabel(f"|S| [N/{pr.unit}]")
        ax.set_title(f"{tr.name}: sensitivity to {parameter}")
        ax.legend(fontsize=7, frameon=False, ncol=3)
    fig.suptitle("Sensitivity S per joint and axis (cf. thesis Fig. 4.21/4.22)", fontsize=11)
    _save(fig, path)


def plot_mape(result: SweepResult, parameter: str, path: Path) -> None:
    """Fig. 4.23/4.24: MAPE in the contact window vs the all-joint uncertainty."""
    lim = result.settings.mape_limit
    th = [r for r in result.thresholds() if r["parameter"] == parameter]
    trs = [tr for tr in result.trajectories.values() if parameter in tr.parameters]
    fig, axs = _fig(1, len(trs), h=3.4)
    for c, tr in enumerate(trs):
        pr = tr.parameters[parameter]
        i = pr.targets.index("all")
        ax = axs[0, c]
        for a, ax_name in enumerate(AXES):
            lvl = next(r["level"] for r in th if r["trajectory"] == tr.name
                       and r["axis"] == ax_name)
            if not np.isfinite(pr.force_mape[i, :, a]).any():
                lab = f"{ax_name}: no force on this axis"
            elif lvl is not None and np.isfinite(lvl):
                lab = f"{ax_name}: {lim:g} % at {lvl:.2g} {pr.unit}"
            else:
                lab = f"{ax_name}: < {lim:g} % in range"
            ax.plot(pr.levels, pr.force_mape[i, :, a], "o-", ms=3, lw=1.2,
                    color=COLORS[ax_name], label=lab)
        ax.axhline(lim, color="k", ls="--", lw=0.9)
        ax.set_xlabel(f"uncertainty on all joints [{pr.unit}]")
        ax.set_ylabel("$E_{mape}$ [%]")
        w0, w1 = tr.ideal.window
        ax.set_title(f"{tr.name}: MAPE in {w0:.2f}-{w1:.2f} s")
        ax.legend(fontsize=8, frameon=False)
    fig.suptitle(f"MAPE vs {parameter} uncertainty on all joints (cf. thesis Fig. 4.23/4.24)",
                 fontsize=11)
    _save(fig, path)


#: A figure of the report: file name, drawing function ``f(result, *extra, path)``, extra
#: arguments, relative cost (the costly ones are started first).
FigureJob = tuple[str, Callable[..., None], tuple, float]


def figure_jobs(result: SweepResult) -> list[FigureJob]:
    """Every figure of the report."""
    jobs: list[FigureJob] = [("fig_4_10_estimate.png", plot_estimate, (), 1.0)]
    for p in result.settings.parameters:
        if p in ("coulomb", "viscous"):
            jobs.append((f"fig_4_12_{p}_residual.png", plot_residual_error, (p,), 1.0))
        jobs += [
            (f"fig_4_15_{p}_all.png", plot_all_targets, (p, "all"), 1.0),
            (f"fig_4_17_{p}_one.png", plot_all_targets, (p, "one"), 1.0),
            (f"fig_4_19_{p}_error.png", plot_error_vs_uncertainty, (p,), 1.0),
            (f"fig_4_21_{p}_sensitivity.png", plot_sensitivity, (p,), 0.6),
            (f"fig_4_23_{p}_mape.png", plot_mape, (p,), 0.6),
        ]
    return jobs


def view_job(result: SweepResult, path: Path) -> None:
    """The nominal run's browser page (``forceobs.viz.save_run_html``), or a ``.skipped`` note."""
    note = path.with_suffix(".skipped")
    try:
        from ..viz import save_run_html
    except ImportError:
        note.write_text("forceobs.viz.save_run_html is not available")
        return
    if result.nominal_log is None:
        note.write_text("no nominal run")
        return
    try:
        save_run_html(result.robot, result.nominal_log, result.nominal_estimate, path=path)
    except Exception as exc:  # noqa: BLE001 - the view is optional, the report is not
        note.write_text(f"{type(exc).__name__}: {exc}")


_WORKER_RESULT: list[SweepResult] = []


def _hold(result: SweepResult) -> None:
    """Pool initializer: the forked worker keeps the result it inherited (never pickled)."""
    _WORKER_RESULT[:] = [result]


def _draw(func: Callable[..., None], extra: tuple, path: Path) -> None:
    func(_WORKER_RESULT[0], *extra, path)


def render_figures(result: SweepResult, folder: Path, *, processes: int = 1,
                   run_html: bool = False) -> tuple[list[str], str | None]:
    """Draw every figure (and the run's browser page) into ``folder``.

    With ``processes > 1`` the figures are drawn by a pool of forked workers. Returns the figure
    names and the page's name (``None`` when skipped; the reason goes to ``result.notes``).
    """
    jobs = figure_jobs(result) if plots_available() else []
    if not jobs:
        result.notes.append("figures skipped: matplotlib is not installed "
                            "(pip install 'forceobs[plots]')")
    page = None
    if run_html and result.trajectories:
        page = f"run_{next(iter(result.trajectories))}.html"
        jobs.append((page, view_job, (), 1.6))
    fork = "fork" in mp.get_all_start_methods()
    if processes > 1 and len(jobs) > 2 and fork:
        from concurrent.futures import ProcessPoolExecutor

        with ProcessPoolExecutor(max_workers=processes, mp_context=mp.get_context("fork"),
                                 initializer=_hold, initargs=(result,)) as pool:
            done = [pool.submit(_draw, func, extra, Path(folder) / name)
                    for name, func, extra, _ in sorted(jobs, key=lambda j: -j[3])]
            for future in done:
                future.result()                   # a worker's error is raised here
    else:
        for name, func, extra, _ in jobs:
            func(result, *extra, Path(folder) / name)
    names = [j[0] for j in jobs if j[1] is not view_job]
    if page is not None:
        skipped = (Path(folder) / page).with_suffix(".skipped")
        if skipped.is_file():
            result.notes.append(f"browser view of the nominal run skipped: "
                                f"{skipped.read_text()}")
            page = None
        elif not (Path(folder) / page).is_file():
            page = None
    return names, page


# ------------------------------------------------------------------ html
def _fmt(v: Any, digits: int = 4) -> str:
    if v is None or (isinstance(v, float) and not math.isfinite(v)):
        return "–"
    if isinstance(v, float):
        return f"{v:.{digits}g}"
    return html.escape(str(v))


def _table(header: list[str], rows: list[list[Any]]) -> str:
    head = "".join(f"<th>{html.escape(h)}</th>" for h in header)
    body = "".join("<tr>" + "".join(f"<td>{_fmt(c)}</td>" for c in r) + "</tr>" for r in rows)
    return f"<table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>"


def index_html(summ: dict[str, Any], images: list[str], extra: list[str]) -> str:
    """The report page: settings, ideal tables, thresholds, sensitivities, figures."""
    s = summ["settings"]
    parts = []
    parts.append(f"<h1>Sensitivity sweep: {html.escape(str(s['robot']))}</h1>")
    parts.append("<p>How wrong the momentum observer's contact-force estimate gets when its model "
                 "is wrong (thesis 001, ch. 4). The simulated robot never changes; only the "
                 "observer's model does.</p>")
    parts.append("<h2>Settings</h2>" + _table(["setting", "value"],
                                              [[k, json.dumps(v)] for k, v in s.items()]))
    for traj, ic in summ["ideal"].items():
        t41 = [[j, d["mae"], d["rmse"]] for j, d in ic["table_4_1_residual"].items()]
        t42 = [[a, d["mae"], d["rmse"], d["mape"]] for a, d in ic["table_4_2_force"].items()]
        w = ic["mape_window_s"]
        parts.append(f"<h2>Ideal case, {html.escape(traj)}</h2><div class='row'>"
                     "<div><h3>Table 4.1: residual r - τ<sub>ext</sub> [N m]</h3>"
                     + _table(["joint", "MAE", "RMSE"], t41) + "</div><div>"
                     f"<h3>Table 4.2: force [N], MAPE [%] in {w[0]:.3f}-{w[1]:.3f} s</h3>"
                     + _table(["axis", "MAE", "RMSE", "MAPE"], t42) + "</div></div>")
    th = [[r["trajectory"], r["parameter"], r["axis"], r["level"], r["level_neg"], r["level_pos"],
           r["unit"]] for r in summ["thresholds"]]
    parts.append(f"<h2>Uncertainty on all joints at which MAPE reaches {s['mape_limit']:g} %</h2>"
                 "<p>Thesis (Coulomb): about 1 % for x and y, 5 % (trajectory 1) and 3 % "
                 "(trajectory 2) for z. – : not reached in the swept range.</p>"
                 + _table(["trajectory", "parameter", "axis", "level", "negative side",
                           "positive side", "unit"], th))
    rc = summ["residual_check"]
    if rc:
        parts.append("<h2>Residual error = injected Coulomb error</h2>"
                     "<p>Median |r - τ<sub>ext</sub>| while the joint moves, all joints at the "
                     "largest level (thesis: 0.3 N m for 10 % of 3 N m).</p>"
                     + _table(["trajectory", "joint", "level %", "injected N m",
                               "residual error N m"],
                              [[r["trajectory"], r["joint"], r["level_pct"], r["injected"],
                                r["residual_error"]] for r in rc]))
    sens = [[r["trajectory"], r["parameter"], r["target"], r["axis"], r["metric"], r["S"],
             r["r2"], r["S_neg"], r["S_pos"], r["unit"]] for r in summ["sensitivity"]]
    pivots = []
    for traj in summ["ideal"]:
        for p in s["parameters"]:
            rows = [r for r in summ["sensitivity"] if r["trajectory"] == traj
                    and r["parameter"] == p and r["metric"] == "mae"]
            if not rows:
                continue
            table = []
            for tgt in dict.fromkeys(r["target"] for r in rows):
                cells: list[Any] = [tgt]
                for ax in AXES:
                    x = next(r for r in rows if r["target"] == tgt and r["axis"] == ax)
                    cells += [x["S"], x["r2"]]
                table.append(cells)
            pivots.append(f"<div><h3>{html.escape(traj)}: S<sub>mae</sub> to {html.escape(p)} "
                          f"[{html.escape(rows[0]['unit'])}]</h3>"
                          + _table(["target", "S x", "R² x", "S y", "R² y", "S z", "R² z"],
                                   table) + "</div>")
    parts.append("<h2>Sensitivity S (slope of the error against |uncertainty|)</h2>"
                 "<p>Thesis: S up to about 0.3 N/% (x, y, joint 3, trajectory 1) and 0.5 N/% "
                 "(z, joint 4, trajectory 2).</p><div class='row'>" + "".join(pivots)
                 + "</div><details><summary>all fits (MAE and RMSE, one-sided slopes)</summary>"
                 + _table(["trajectory", "parameter", "target", "axis", "metric", "S", "R²",
                           "S (neg)", "S (pos)", "unit"], sens) + "</details>")
    parts.append("<h2>Figures</h2>" + "".join(
        f"<figure><img src='{html.escape(im)}' alt='{html.escape(im)}'>"
        f"<figcaption>{html.escape(im)}</figcaption></figure>" for im in images))
    parts += extra
    if summ.get("notes"):
        parts.append("<h2>Notes</h2><ul>" + "".join(f"<li>{html.escape(n)}</li>"
                                                    for n in summ["notes"]) + "</ul>")
    t = summ.get("timings", {})
    parts.append("<p class='small'>Files: metrics.csv, summary.json. Wall time: "
                 + ", ".join(f"{k} {v:.2f} s" for k, v in t.items()) + ".</p>")
    style = ("body{font-family:system-ui,sans-serif;max-width:1200px;margin:2em auto;color:#222}"
             "table{border-collapse:collapse;font-size:13px;margin:.5em 0}"
             "td,th{border:1px solid #ccc;padding:2px 8px;text-align:right}"
             "th{background:#f2f2f2}.row{display:flex;gap:2em;flex-wrap:wrap}"
             "img{max-width:100%;border:1px solid #eee}.small{color:#777;font-size:12px}")
    return ("<!doctype html><html><head><meta charset='utf-8'><title>forceobs sweep</title>"
            f"<style>{style}</style></head><body>" + "\n".join(parts) + "</body></html>\n")


# ------------------------------------------------------------------ writer
def write_report(result: SweepResult, out: Path, *, processes: int = 1,
                 run_html: bool = True, started: float | None = None) -> dict[str, Any]:
    """Write metrics.csv, summary.json, the PNGs and index.html into ``out`` atomically.

    Everything is built in a temporary folder and moved in at the end through
    :func:`forceobs.files.output_folder` (files of the user's in ``out`` stay; figures an earlier
    report wrote and this one does not are removed). Returns the summary.

    Args:
        processes: Forked processes drawing the figures.
        run_html: Also write the browser view of the nominal run (first trajectory) when
            :func:`forceobs.viz.save_run_html` is available.
        started: ``time.perf_counter()`` at the start of the command: the timings then get
            ``report_s`` (figures and files) and ``total_s`` (whole command, up to writing
            summary.json), the same numbers in summary.json, index.html and on the console.
    """
    t_report = time.perf_counter()
    with output_folder(out) as tmp:
        write_metrics_csv(result, tmp / "metrics.csv")
        images, view = render_figures(result, tmp, processes=processes, run_html=run_html)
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
    return summ


# ------------------------------------------------------------------ console
def console_summary(summ: dict[str, Any], out: Path | None = None) -> str:
    """The plain-text summary the CLI prints: ideal case, S per joint and axis, thresholds."""
    lines: list[str] = []
    s = summ["settings"]
    lines.append(f"sensitivity sweep: robot {s['robot']}, trajectories "
                 f"{', '.join(s['trajectories'])}, parameters {', '.join(s['parameters'])}, "
                 f"{len(s['levels'])} levels {min(s['levels']):g}..{max(s['levels']):g}")
    for traj, ic in summ["ideal"].items():
        f = ic["table_4_2_force"]
        w = ic["mape_window_s"]
        lines.append(f"\n[{traj}] ideal case (Table 4.2), force error in N; MAPE in "
                     f"{w[0]:.2f}-{w[1]:.2f} s")
        lines.append("  axis      MAE      RMSE    MAPE %")
        for ax, d in f.items():
            lines.append(f"  {ax:>4} {_num(d['mae']):>8} {_num(d['rmse']):>9} {_num(d['mape']):>9}")
        r = ic["table_4_1_residual"]
        lines.append("  residual MAE per joint (Table 4.1), N m: "
                     + " ".join(f"{_num(d['mae'])}" for d in r.values()))
    sens = summ["sensitivity"]
    for traj in summ["ideal"]:
        for p in s["parameters"]:
            rows = [x for x in sens if x["trajectory"] == traj and x["parameter"] == p
                    and x["metric"] == "mae"]
            if not rows:
                continue
            unit = rows[0]["unit"]
            lines.append(f"\n[{traj}] sensitivity S_mae to {p} ({unit}; R² of the fit)")
            lines.append("  target          S_x             S_y             S_z")
            for tgt in dict.fromkeys(x["target"] for x in rows):
                cells = []
                for ax in AXES:
                    x = next(r for r in rows if r["target"] == tgt and r["axis"] == ax)
                    cells.append(f"{_num(x['S']):>8} ({_num(x['r2'], 3):>5})")
                lines.append(f"  {tgt:<10} " + " ".join(cells))
    th = summ["thresholds"]
    if th:
        lines.append(f"\nall-joint uncertainty at which MAPE reaches {s['mape_limit']:g} % "
                     "(thesis, Coulomb: x 1 %, y 1 %, z 5 % / 3 %)")
        for traj in summ["ideal"]:
            for p in s["parameters"]:
                rows = [x for x in th if x["trajectory"] == traj and x["parameter"] == p]
                if rows:
                    cells = ", ".join(
                        f"{r['axis']} {_num(r['level'], 3)}" if r["level"] is not None else
                        f"{r['axis']} > range" if r.get("mape_defined", True) else
                        f"{r['axis']} n/a (no force)" for r in rows)
                    lines.append(f"  [{traj}] {p} ({rows[0]['unit']}): {cells}")
    rc = summ["residual_check"]
    if rc:
        worst = max(abs(r["residual_error"] - r["injected"]) for r in rc
                    if r["residual_error"] is not None)
        lines.append(f"\nresidual error while moving = injected Coulomb error "
                     f"{rc[0]['injected']:.3g} N m (level {rc[0]['level_pct']:+g} %) within "
                     f"{worst:.2g} N m on every joint")
    for n in summ.get("notes", []):
        lines.append(f"note: {n}")
    t = summ.get("timings", {})
    if t:
        lines.append("time: " + ", ".join(f"{k[:-2]} {v:.2f} s" for k, v in t.items()))
    if out is not None:
        lines.append(f"report: {Path(out) / 'index.html'}")
    return "\n".join(lines)


def _num(v: Any, digits: int = 4) -> str:
    if v is None:
        return "-"
    return f"{v:.{digits}g}"
