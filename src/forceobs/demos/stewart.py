"""The experiments of paper 003 (figs. 7-9) in simulation: a leg's impedance fit (fig. 7), a push on
the shell located by eq. (11)/(16) (fig. 8), three impulses at one point located by eq. (12)-(14)
(fig. 9). :func:`run_demo` returns a JSON-able summary and can write ``summary.json``,
``runs.npz`` and three PNGs. docs/stewart.md.
"""

from __future__ import annotations

import json
from dataclasses import asdict, replace
from pathlib import Path

import numpy as np

from forceobs.errors import InvalidParameter
from forceobs.io.files import check_output_folder, output_folder
from forceobs.model.spatial import shift_wrench
from forceobs.sensors.stewart.contact import (
    estimate_shell_contact,
    estimate_shell_contact_free,
    estimate_shell_contact_normal,
    shell_point,
)
from forceobs.sensors.stewart.estimate import estimate_stewart_wrench, simulate_stewart
from forceobs.sensors.stewart.impedance import (
    LegImpedance,
    RationalImpedance,
    identify_impedance,
    impedance_experiment,
)
from forceobs.sensors.stewart.platform import StewartPlatform
from forceobs.sensors.stewart.pneumatic import LegParameters

#: Impedance models the demo can use: identified eq. (7)-shaped model, identified eq. (17),
#: eq. (17) with the paper's K and T1.
IMPEDANCES = ("rational", "eq17-fit", "eq17")

#: Contact points the paper reports for the three impulses of fig. 9 (alpha, beta in deg).
PAPER_FIG9 = {20: (125.0, 32.0), 40: (120.0, 42.0), 60: (121.0, 51.0)}


def smooth_bump(t: np.ndarray, start: float, rise: float, hold: float) -> np.ndarray:
    """0 -> 1 -> 0 with raised-cosine edges of ``rise`` s, flat for ``hold`` s (a human push)."""
    up = np.clip((t - start) / rise, 0, 1)
    down = np.clip((t - start - rise - hold) / rise, 0, 1)
    return 0.5 * (1 - np.cos(np.pi * up)) - 0.5 * (1 - np.cos(np.pi * down))


def _wrench_at_centre(point: np.ndarray, force: np.ndarray) -> np.ndarray:
    """Wrenches (N, 6) at the shell centre of forces (N, 3) applied at ``point`` (m)."""
    return shift_wrench(np.hstack([force, np.zeros_like(force)]), -np.asarray(point, float))


def _err_deg(a: float, b: float) -> float:
    return float(np.degrees(np.arctan2(np.sin(a - b), np.cos(a - b))))


def run_demo(out: str | Path | None = None, *, radius: float = 0.15, force: float = 20.0,
             alpha_deg: float = 120.0, beta_deg: float = 42.0,
             angles_deg: tuple[float, ...] = (20.0, 40.0, 60.0), quantize: bool = False,
             impedance: str = "rational", seed: int = 0, plots: bool = True,
             progress: bool = False) -> dict:
    """Run the fig. 7-9 experiments on the shipped platform (docs/stewart.md).

    Args:
        out: Folder for the results (nothing written if ``None``).
        radius, force: Shell radius, m; peak force of each push, N.
        alpha_deg, beta_deg, angles_deg: Contact point and fig. 9 elevations, deg.
        quantize: Quantise the sensors like the paper's (12.2 um, 29.4 Pa).
        impedance: ``"rational"`` (identified, fig. 7, shape of eq. (7)), ``"eq17-fit"`` (eq. (17),
            identified ``K``, ``T1``) or ``"eq17"`` (``K = 6.0e4 N/m``, ``T1 = 0.13 s``).
    """
    for name, value in (("radius", radius), ("force", force)):
        if not (np.isfinite(value) and value > 0):
            raise InvalidParameter(name, value, "must be a positive finite number (m, N)")
    if int(seed) != seed or seed < 0:
        raise InvalidParameter("seed", seed, "give a whole number >= 0")
    for name, value in (("alpha_deg", alpha_deg), ("beta_deg", beta_deg),
                        *((f"angles_deg[{i}]", a) for i, a in enumerate(angles_deg))):
        if not np.isfinite(value):
            raise InvalidParameter(name, value, "give a finite angle in deg")
    if out is not None:
        out = check_output_folder(out, command="stewart demo", expect=["summary.json",
                                                                       "runs.npz"])
    if impedance not in IMPEDANCES:
        raise InvalidParameter("impedance", impedance, f"use one of {', '.join(IMPEDANCES)}")
    from tqdm import tqdm

    bar = tqdm(total=4, desc="stewart demo", disable=not progress, leave=False)
    platform = StewartPlatform("stewart6")
    params = LegParameters()
    if quantize:
        params = replace(params, position_resolution=12.2e-6, pressure_resolution=29.4)
    a0, b0 = np.radians(alpha_deg), np.radians(beta_deg)
    normal = shell_point(a0, b0, 1.0)
    point = radius * normal
    dt = params.dt

    # fig. 7: identification
    paper = LegImpedance()
    fit = fit2 = None
    models: dict[str, LegImpedance | RationalImpedance] = {"eq17": paper}
    if impedance != "eq17":
        _, f_id, x_id = impedance_experiment(params, seed=seed)
        fit = identify_impedance(f_id, x_id, dt)
        fit2 = identify_impedance(f_id, x_id, dt, order=2)
        models.update({"eq17-fit": fit.impedance, "rational": fit2.impedance})
    model = models[impedance]
    bar.update()

    # fig. 8: normal push
    t8 = np.arange(int(round(6.0 / dt))) * dt
    mag8 = force * smooth_bump(t8, 1.0, 0.5, 2.0)
    W8 = _wrench_at_centre(point, -mag8[:, None] * normal)
    run8 = simulate_stewart(platform, t8, W8, params=params)
    est8 = estimate_stewart_wrench(platform, run8.t, run8.l, run8.l_ref, impedance=model)
    bar.update()
    k8 = int(np.argmax(mag8))
    hold = mag8 > 0.999 * force
    settled = hold & (t8 >= t8[k8] + 4 * max(model.T1, 0.0))   # 4 T1 into the hold
    pushing8 = mag8 > 0.5 * force
    by_model = {}
    for name, imp in models.items():
        rel = estimate_stewart_wrench(platform, run8.t, run8.l, run8.l_ref, impedance=imp).magnitude
        rel = rel / np.maximum(mag8, 1e-12) - 1
        by_model[name] = {"K": imp.K, "T1": imp.T1,
                          "error_pct_at_peak": float(100 * rel[k8]),
                          "error_pct_max_during_hold": float(100 * np.max(np.abs(rel[hold]))),
                          "error_pct_max_above_half_force": float(
                              100 * np.max(np.abs(rel[pushing8])))}
    cp8 = estimate_shell_contact_normal(est8.wrench[k8], radius)
    gn8 = estimate_shell_contact(est8.wrench[k8], radius)
    pushing = est8.magnitude > 0.1 * force
    a8 = np.full(len(t8), np.nan)
    b8 = np.full(len(t8), np.nan)
    for i in np.flatnonzero(pushing):
        c = estimate_shell_contact_normal(est8.wrench[i], radius)
        a8[i], b8[i] = c.alpha_deg, c.beta_deg
    fig8 = {
        "true_force_N": float(mag8[k8]),
        "estimated_force_N": float(est8.magnitude[k8]),
        "force_error_pct_at_peak": float(100 * (est8.magnitude[k8] / mag8[k8] - 1)),
        "force_error_pct_max_during_hold": float(100 * np.max(np.abs(
            est8.magnitude[hold] / mag8[hold] - 1))),
        "force_error_pct_settled": float(100 * np.max(np.abs(
            est8.magnitude[settled] / mag8[settled] - 1))),
        "alpha_deg_eq16": cp8.alpha_deg, "beta_deg_eq16": cp8.beta_deg,
        "alpha_deg_eq13": gn8.alpha_deg, "beta_deg_eq13": gn8.beta_deg,
        "contact_error_deg_max_during_hold": float(max(
            np.nanmax(np.abs(a8[hold] - alpha_deg)), np.nanmax(np.abs(b8[hold] - beta_deg)))),
        "force_error_by_impedance": by_model,
    }

    # fig. 9: three impulses, arbitrary directions in the vertical plane through the point
    starts = [1.0 + 2.0 * i for i in range(len(angles_deg))]
    t9 = np.arange(int(round((starts[-1] + 2.0) / dt))) * dt
    W9 = np.zeros((len(t9), 6))
    mag9 = np.zeros(len(t9))
    dirs = []
    for s, g in zip(starts, np.radians(angles_deg), strict=True):
        u = -np.array([np.cos(g) * np.cos(a0), np.cos(g) * np.sin(a0), np.sin(g)])
        dirs.append(u)
        m = force * smooth_bump(t9, s, 0.3, 0.0)
        mag9 += m
        W9 += _wrench_at_centre(point, m[:, None] * u)
    run9 = simulate_stewart(platform, t9, W9, params=params)
    est9 = estimate_stewart_wrench(platform, run9.t, run9.l, run9.l_ref, impedance=model)
    dia9 = estimate_stewart_wrench(platform, run9.t, run9.l, run9.l_ref, impedance=model,
                           method="diagonal")
    bar.update()
    rows = []
    peaks = []
    for s, g, u in zip(starts, angles_deg, dirs, strict=True):
        win = (t9 >= s) & (t9 < s + 0.6)
        k = int(np.flatnonzero(win)[np.argmax(mag9[win])])
        peaks.append(k)
        ours = estimate_shell_contact(est9.wrench[k], radius)
        diag = estimate_shell_contact(dia9.wrench[k], radius)
        eq16 = estimate_shell_contact_normal(est9.wrench[k], radius)
        fdir = est9.force[k] / np.linalg.norm(est9.force[k])
        pa, pb = PAPER_FIG9.get(int(round(g)), (float("nan"), float("nan")))
        rows.append({
            "elevation_deg": float(g),
            "true_force_N": float(mag9[k]), "estimated_force_N": float(est9.magnitude[k]),
            "force_error_pct": float(100 * (est9.magnitude[k] / mag9[k] - 1)),
            "force_direction_error_deg": float(np.degrees(np.arccos(np.clip(fdir @ u, -1, 1)))),
            "alpha_deg": ours.alpha_deg, "beta_deg": ours.beta_deg,
            "alpha_deg_diagonal_JtJ": diag.alpha_deg, "beta_deg_diagonal_JtJ": diag.beta_deg,
            "alpha_deg_eq16": eq16.alpha_deg, "beta_deg_eq16": eq16.beta_deg,
            "alpha_deg_paper": pa, "beta_deg_paper": pb,
        })
    free = estimate_shell_contact_free(est9.wrench[peaks], radius_bounds=(0.0, 2 * radius))
    single = estimate_shell_contact_free(est9.wrench[peaks[0]], radius_bounds=(0.0, 2 * radius))
    bar.update()
    bar.close()
    summary = {
        "platform": platform.robot.name, "radius_m": radius, "force_N": force,
        "contact_deg": [alpha_deg, beta_deg], "quantized_sensors": quantize,
        "impedance": {"model": impedance, "used": {"type": type(model).__name__, **asdict(model),
                                                    "K_lowfreq": model.K, "T1_lowfreq": model.T1},
                      "paper": asdict(paper),
                      "eq17_fit": None if fit is None else {
                          **asdict(fit.impedance), "median_rel_error": fit.rel_error,
                          "band_Hz": list(fit.band)},
                      "rational_fit": None if fit2 is None else {
                          **asdict(fit2.impedance), "median_rel_error": fit2.rel_error,
                          "band_Hz": list(fit2.band)}},
        "fig8_normal": fig8,
        "fig9_arbitrary": rows,
        "free_radius": {"alpha_deg": free.alpha_deg, "beta_deg": free.beta_deg,
                        "radius_m": free.radius, "well_posed": free.well_posed,
                        "condition": free.condition, "residual_Nm": free.residual},
        "free_radius_single_wrench": {"well_posed": single.well_posed,
                                      "condition": single.condition,
                                      "radius_m": single.radius},
    }
    if out is not None:
        out = Path(out)
        with output_folder(out, command="stewart demo") as tmp:
            (tmp / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
            np.savez(tmp / "runs.npz", t8=t8, true_force8=mag8, est_wrench8=est8.wrench,
                     l8=run8.l, t9=t9, true_force9=mag9, true_wrench9=W9,
                     est_wrench9=est9.wrench, est_wrench9_diagonal=dia9.wrench, l9=run9.l,
                     settings=json.dumps(run8.settings))
            if plots:
                from forceobs.demos.stewart_plots import plot_fig7, plot_fig8, plot_fig9

                if fit is not None and fit2 is not None:
                    plot_fig7(fit, paper, tmp / "fig7_impedance.png", fit2.impedance)
                plot_fig8(t8, mag8, est8.magnitude, a8, b8, alpha_deg, beta_deg,
                          tmp / "fig8_normal.png")
                plot_fig9(t9, mag9, est9.magnitude, rows, free, radius, point, dirs,
                          tmp / "fig9_arbitrary.png")
    return summary


def format_summary(s: dict) -> str:
    """The summary as the lines ``forceobs stewart demo`` prints."""
    imp = s["impedance"]["used"]
    f8 = s["fig8_normal"]
    a, b = s["contact_deg"]
    lines = [
        f"impedance used: {s['impedance']['model']} ({imp['type']}), K = {imp['K_lowfreq']:.4g} "
        f"N/m, T1 = {imp['T1_lowfreq']:.3g} s at low frequency (paper eq. 17: K = 6.0e4 N/m, "
        "T1 = 0.13 s)",
        f"fig. 8 (normal push at alpha = {a:g}, beta = {b:g} deg):",
        f"  force  true {f8['true_force_N']:.2f} N  est {f8['estimated_force_N']:.2f} N "
        f"({f8['force_error_pct_at_peak']:+.2f} % at peak, "
        f"max {f8['force_error_pct_max_during_hold']:.2f} % "
        f"during the hold, {f8['force_error_pct_settled']:.2f} % once settled, 4 T1 into it)",
        f"  contact eq. 16: alpha {f8['alpha_deg_eq16']:.2f}  beta {f8['beta_deg_eq16']:.2f} deg "
        f"(max error {f8['contact_error_deg_max_during_hold']:.3f} deg during the hold)",
        "  |f| error by leg model (at peak / max during hold / max while |f| > half):",
        *(f"    {n:9s} K = {m['K']:.4g} N/m, T1 = {m['T1']:.3g} s: {m['error_pct_at_peak']:+.2f} %"
          f" / {m['error_pct_max_during_hold']:.2f} % / {m['error_pct_max_above_half_force']:.2f} %"
          for n, m in f8["force_error_by_impedance"].items()),
        "fig. 9 (impulses at the same point; ours with r fixed | diagonal J^T J | eq. 16 | paper):",
    ]
    for r in s["fig9_arbitrary"]:
        lines.append(
            f"  {r['elevation_deg']:4.0f} deg: |f| {r['true_force_N']:5.2f} -> "
            f"{r['estimated_force_N']:5.2f} N ({r['force_error_pct']:+.1f} %), "
            f"(a, b) = ({r['alpha_deg']:.1f}, {r['beta_deg']:.1f}) | "
            f"({r['alpha_deg_diagonal_JtJ']:.1f}, {r['beta_deg_diagonal_JtJ']:.1f}) | "
            f"({r['alpha_deg_eq16']:.1f}, {r['beta_deg_eq16']:.1f}) | "
            f"({r['alpha_deg_paper']:.0f}, {r['beta_deg_paper']:.0f})")
    fr = s["free_radius"]
    lines.append(f"r free (CasADi, 3 peaks): (a, b) = ({fr['alpha_deg']:.2f}, "
                 f"{fr['beta_deg']:.2f}) deg,"
                 f" r = {fr['radius_m'] * 1e3:.1f} mm (shell {s['radius_m'] * 1e3:.0f} mm), "
                 f"well posed: {fr['well_posed']}")
    sw = s["free_radius_single_wrench"]
    lines.append(f"r free from one wrench: well posed: {sw['well_posed']} "
                 f"(condition {sw['condition']:.1e}: only the line of action is known)")
    return "\n".join(lines)
