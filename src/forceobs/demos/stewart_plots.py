"""PNG figures of the Stewart demo, laid out like figs. 7-9 of paper 003_601787e99828aefe."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from forceobs.plotting import pyplot
from forceobs.sensors.stewart.contact import ShellContact
from forceobs.sensors.stewart.impedance import ImpedanceFit, LegImpedance, RationalImpedance


def plot_fig7(fit: ImpedanceFit, paper: LegImpedance, path: str | Path,
              rational: LegImpedance | RationalImpedance | None = None) -> None:
    """Bode diagram of the identified leg impedance (fig. 7)."""
    plt = pyplot()
    sel = (fit.freq > 0.02) & (fit.freq < 20)
    fq = fit.freq[sel]
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    models = [(fit.impedance, "-", "eq. 17 fit"), (paper, "--", "paper eq. 17")]
    if rational is not None:
        models.append((rational, "-.", "2nd-order fit"))
    for model, style, label in models:
        r = model.response(fq)
        ax1.loglog(fq, np.abs(r), style, label=f"{label}: K={model.K:.3g} N/m, T1={model.T1:.3g} s")
        ax2.semilogx(fq, np.degrees(np.angle(r)), style)
    ax1.loglog(fq, np.abs(fit.measured[sel]), ".", ms=3, color="k", label="simulated leg (FFT)")
    ax2.semilogx(fq, np.degrees(np.angle(fit.measured[sel])), ".", ms=3, color="k")
    for ax in (ax1, ax2):
        ax.axvspan(*fit.band, color="0.9", zorder=0)
        ax.grid(True, which="both", alpha=0.3)
    ax1.set_ylabel("|I_mp| (N/m)")
    ax2.set_ylabel("phase (deg)")
    ax2.set_xlabel("frequency (Hz); shaded: band of the eq. 17 fit")
    ax1.legend(fontsize=8)
    ax1.set_title("Leg mechanical impedance (fig. 7)")
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_fig8(t: np.ndarray, true: np.ndarray, est: np.ndarray, alpha: np.ndarray,
              beta: np.ndarray, alpha0: float, beta0: float, path: str | Path) -> None:
    """Force magnitude and contact point of the normal push (fig. 8 b, c)."""
    plt = pyplot()
    fig, (ax1, ax2) = plt.subplots(2, 1, figsize=(7, 6), sharex=True)
    ax1.plot(t, true, ":", color="k", label="applied")
    ax1.plot(t, est, "-", color="C0", label="estimated (eq. 11)")
    ax1.set_ylabel("|f| (N)")
    ax1.legend()
    ax1.set_title("Force normal to the shell (fig. 8)")
    ax2.plot(t, alpha, "-", color="C1", label="alpha (eq. 16)")
    ax2.plot(t, beta, "--", color="C2", label="beta (eq. 16)")
    ax2.axhline(alpha0, color="C1", lw=0.6)
    ax2.axhline(beta0, color="C2", lw=0.6)
    ax2.set_ylabel("contact point (deg)")
    ax2.set_xlabel("time (s)")
    ax2.legend()
    for ax in (ax1, ax2):
        ax.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def plot_fig9(t: np.ndarray, true: np.ndarray, est: np.ndarray, rows: list[dict],
              free: ShellContact, radius: float, point: np.ndarray, dirs: list[np.ndarray],
              path: str | Path) -> None:
    """Magnitudes of the impulses and the estimated contact points (fig. 9 b, c)."""
    plt = pyplot()
    fig = plt.figure(figsize=(11, 4.5))
    ax1 = fig.add_subplot(1, 2, 1)
    ax1.plot(t, true, ":", color="k", label="applied")
    ax1.plot(t, est, "-", color="C0", label="estimated (eq. 11)")
    ax1.set_xlabel("time (s)")
    ax1.set_ylabel("|f| (N)")
    ax1.set_title("Impulses in arbitrary directions (fig. 9 b)")
    ax1.legend()
    ax1.grid(True, alpha=0.3)
    ax2 = fig.add_subplot(1, 2, 2)
    # the vertical plane through the contact point: horizontal distance from the axis vs height
    th = np.linspace(-0.2, np.pi / 2, 100)
    ax2.plot(radius * np.cos(th), radius * np.sin(th), color="0.6", lw=1, label="shell")
    ph = np.hypot(point[0], point[1])
    for i, (r, u) in enumerate(zip(rows, dirs, strict=True)):
        uh = np.hypot(u[0], u[1]) * np.sign(u[0] * point[0] + u[1] * point[1])
        ax2.annotate("", xy=(ph, point[2]), xytext=(ph - 0.08 * uh, point[2] - 0.08 * u[2]),
                     arrowprops={"arrowstyle": "->", "color": f"C{i}"})
        for key, mark, lab in (("", "o", "ours"), ("_paper", "x", "paper")):
            b = np.radians(r[f"beta_deg{key}"])
            ax2.plot(radius * np.cos(b), radius * np.sin(b), mark, color=f"C{i}", ms=8,
                     mfc="none" if mark == "o" else None,
                     label=f"{r['elevation_deg']:.0f} deg: {lab} beta = {r[f'beta_deg{key}']:.1f}")
    ax2.plot(np.hypot(*free.point[:2]), free.point[2], "*", color="k", ms=10,
             label=f"r free (3 peaks): beta = {free.beta_deg:.1f}, r = {free.radius * 1e3:.0f} mm")
    ax2.set_aspect("equal")
    ax2.set_xlabel("distance from the axis in the plane of the point (m)")
    ax2.set_ylabel("height above the shell centre (m)")
    ax2.set_title("Contact point (fig. 9 c)")
    ax2.legend(fontsize=7, loc="lower left")
    ax2.grid(True, alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)
