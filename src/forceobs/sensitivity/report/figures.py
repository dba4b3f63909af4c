"""The sweep report's figures in the style of thesis 001, ch. 4.

Estimate vs truth in the ideal case (Fig. 4.10), all joints at the extreme levels (4.15/4.16),
error vs uncertainty for one joint with the fitted sensitivity (4.19/4.20), sensitivity bars per
joint and axis (4.21/4.22), MAPE vs all-joint uncertainty with the 10 % threshold (4.23/4.24);
drawn by a pool of forked workers.
"""

from __future__ import annotations

import multiprocessing as mp
from collections.abc import Callable
from pathlib import Path
from typing import TYPE_CHECKING

import numpy as np

from forceobs.plotting import plots_available, pyplot
from forceobs.sensitivity.sweep import AXES, SweepResult

if TYPE_CHECKING:
    from matplotlib.figure import Figure

COLORS = {"x": "#1f77b4", "y": "#2ca02c", "z": "#d62728", "truth": "#222222"}



def _fig(nrows: int, ncols: int, w: float = 5.2, h: float = 2.3) -> tuple[Figure, np.ndarray]:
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


def _save(fig: Figure, path: Path) -> None:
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
    from forceobs.friction import load_friction

    trs = [tr for tr in result.trajectories.values() if parameter in tr.parameters
           and "res_hi" in tr.parameters[parameter].series]
    fr = load_friction(result.settings.friction, result.robot)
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
    from forceobs.sensitivity import metrics

    trs = [tr for tr in result.trajectories.values() if parameter in tr.parameters]
    fig, axs = _fig(2, len(trs), h=2.9)
    for c, tr in enumerate(trs):
        pr = tr.parameters[parameter]
        i = pr.targets.index(pr.featured)
        u = pr.levels
        for r, (name, arr, ideal) in enumerate((("MAE", pr.force_mae, tr.ideal.force_mae),
                                                 ("RMSE", pr.force_rmse, tr.ideal.force_rmse))):
            ax = axs[r, c]
            for a, ax_name in enumerate(AXES):
                y = arr[i, :, a]
                fit = metrics.sensitivity(u, y, ideal[a])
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


#: Writes the browser page of a run: ``page(robot, log, estimate, path=...)``, a module-level
#: function (the forked workers get it by name), e.g. :func:`forceobs.viz.save_run_html`.
RunPage = Callable[..., object]


def view_job(result: SweepResult, page: RunPage, path: Path) -> None:
    """The nominal run's browser page drawn by ``page``, or a ``.skipped`` note."""
    note = path.with_suffix(".skipped")
    if result.nominal_log is None:
        note.write_text("no nominal run")
        return
    try:
        page(result.robot, result.nominal_log, result.nominal_estimate, path=path)
    except Exception as exc:  # noqa: BLE001 - the view is optional, the report is not
        note.write_text(f"{type(exc).__name__}: {exc}")


_WORKER_RESULT: list[SweepResult] = []


def _hold(result: SweepResult) -> None:
    """Pool initializer: the forked worker keeps the result it inherited (never pickled)."""
    _WORKER_RESULT[:] = [result]


def _draw(func: Callable[..., None], extra: tuple, path: Path) -> None:
    func(_WORKER_RESULT[0], *extra, path)


def render_figures(result: SweepResult, folder: Path, *, processes: int = 1,
                   run_page: RunPage | None = None, progress: bool = False
                   ) -> tuple[list[str], str | None]:
    """Draw every figure (and, with ``run_page``, the nominal run's browser page) into ``folder``.

    With ``processes > 1`` the figures are drawn by a pool of forked workers. Returns the figure
    names and the page's name (``None`` when skipped; the reason goes to ``result.notes``).
    ``progress``: a bar on stderr over the figures.
    """
    import sys

    from tqdm import tqdm

    jobs = figure_jobs(result) if plots_available() else []
    if not jobs:
        result.notes.append("figures skipped: matplotlib is not installed "
                            "(pip install 'forceobs[plots]')")
    page = None
    if run_page is not None and result.trajectories:
        page = f"run_{next(iter(result.trajectories))}.html"
        jobs.append((page, view_job, (run_page,), 1.6))
    fork = "fork" in mp.get_all_start_methods()
    bar = tqdm(total=len(jobs), desc="report", unit="figure", file=sys.stderr,
               disable=not progress, leave=False)
    if processes > 1 and len(jobs) > 2 and fork:
        from concurrent.futures import as_completed

        from forceobs.sensitivity.pool import forked_pool

        with forked_pool(processes, initializer=_hold, initargs=(result,)) as pool:
            done = [pool.submit(_draw, func, extra, Path(folder) / name)
                    for name, func, extra, _ in sorted(jobs, key=lambda j: -j[3])]
            for future in as_completed(done):
                future.result()                   # a worker's error is raised here
                bar.update(1)
    else:
        for name, func, extra, _ in jobs:
            func(result, *extra, Path(folder) / name)
            bar.update(1)
    bar.close()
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
