"""Figures of the flange experiment: drift in x and beta over time (paper 002, figs. 9-12)."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from forceobs.io.files import atomic_path
from forceobs.plotting import pyplot
from forceobs.sim.rigs.flange import VARIANTS, FlangeRun

_COLORS = {"none": "#d62728", "rotation": "#ff7f0e", "translation": "#2ca02c", "nominal": "#1f77b4"}
_STYLES = {"none": "-", "rotation": "--", "translation": "-", "nominal": "-."}
_TITLES = {"surface": "pin pressed on a surface, no lateral force (figs. 9-10)",
           "hole": "pin in the threaded hole, lateral play (figs. 11-12)",
           "full": "full contact with a misaligned object"}


def plot_scenario(runs: dict[tuple[str, str], FlangeRun], scenario: str, path: str | Path) -> Path:
    """PNG with x_d, beta_d (desired pose against the reference), real beta and delta over time."""
    plt = pyplot()

    fig, axes = plt.subplots(4, 1, figsize=(8.5, 10), sharex=True,
                             gridspec_kw={"height_ratios": [3, 3, 2, 1.4]})
    for (s, v), run in runs.items():
        if s != scenario:
            continue
        kw = {"color": _COLORS.get(v), "ls": _STYLES.get(v, "-"), "label": f"{v}: {VARIANTS[v]}",
              "lw": 1.8}
        axes[0].plot(run.t, run.desired_position[:, 0] * 1e3, **kw)
        axes[1].plot(run.t, run.desired_rotation[:, 1] * 1e3, **kw)
        axes[2].plot(run.t, run.real_rotation[:, 1] * 1e3, **kw)
        axes[3].plot(run.t, run.delta, **kw)
    axes[0].set_ylabel("desired x - x_r [mm]")
    axes[1].set_ylabel("desired beta [mrad]")
    axes[2].set_ylabel("real tool beta [mrad]")
    axes[3].set_ylabel("delta")
    axes[3].set_ylim(-0.05, 1.05)
    axes[3].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
    axes[0].legend(fontsize=8, loc="best")
    fig.suptitle(f"Compliant flange sensor: {_TITLES.get(scenario, scenario)}", fontsize=11)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return Path(path)


def plot_detection(surface: FlangeRun, full: FlangeRun, path: str | Path) -> Path:
    """PNG of delta and TCP torque in point-surface contact against full contact."""
    plt = pyplot()

    fig, axes = plt.subplots(2, 1, figsize=(8.5, 5.5), sharex=True)
    for run, name, c in ((surface, "point-surface contact", "#d62728"),
                         (full, "full contact with a torque", "#1f77b4")):
        axes[0].plot(run.t, run.delta, color=c, label=name)
        axes[1].semilogy(run.t, np.maximum(run.torque, 1e-3), color=c, label=name)
    axes[0].set_ylabel("delta (1 = point-surface)")
    axes[1].set_ylabel("|m_t| at the TCP [N m]")
    axes[1].set_xlabel("time [s]")
    for ax in axes:
        ax.grid(alpha=0.3)
        ax.legend(fontsize=8)
    fig.suptitle("Point-surface detection (paper 002, sec. 4.1)", fontsize=11)
    fig.tight_layout()
    with atomic_path(path) as tmp:
        fig.savefig(tmp, dpi=110)
    plt.close(fig)
    return Path(path)
