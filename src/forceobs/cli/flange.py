"""``forceobs flange``: the compliant-flange experiment (paper 002) and the sensor designer."""

from __future__ import annotations

import argparse
import json
import sys
from dataclasses import replace
from pathlib import Path

import numpy as np


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser("flange", help="compliant F/T sensor at the flange (paper 002)",
                       description="Force control through a compliant sensor at the flange: "
                                   "pressing experiment and large-scale sensor design.")
    s = p.add_subparsers(dest="flange_command", metavar="ACTION", parser_class=type(p))
    d = s.add_parser("demo", help="simulate figs. 9-12 (drift in x and beta) and plot them",
                     description="Runs the pin-on-surface and pin-in-hole experiments with and "
                                 "without each compensation (eq. 28, 29, 30), a full-contact run "
                                 "for the detector, and writes PNGs, runs.npz, summary.json and "
                                 "report.md to OUT.")
    d.add_argument("--out", type=Path, default=Path("results/flange-demo"), help="output folder")
    d.add_argument("--duration", type=float, default=5.0, help="simulated time per run, s (5)")
    d.add_argument("--force", type=float, default=80.0, help="pressing force, N (80)")
    d.add_argument("--method", choices=("exact", "twist"), default="exact",
                   help="TCP displacement: exact transform (eq. 11) or twist (eq. 23-24)")
    d.add_argument("--offset", choices=("paper", "tcp_diagonal", "tcp"), default="tcp_diagonal",
                   help="compliance of the desired offset, eq. (5)-(6)")
    d.add_argument("--seed", type=int, default=0, help="seed of the sensor noise (0)")
    d.add_argument("--no-plots", action="store_true",
                   help="skip the PNGs (figures need the plots extra, matplotlib)")
    d.set_defaults(func=_run_demo)
    g = s.add_parser("design", help="large-scale compliant sensor from springs (sec. 5)",
                     description="Spring stiffnesses and resulting ranges of the two-unit, "
                                 "three-spring-pair sensor (eq. 31-36).")
    g.add_argument("--axial-force", type=float, default=1200.0, help="wanted f_x range, N")
    g.add_argument("--lateral-force", type=float, default=1200.0, help="wanted f_y, f_z range, N")
    g.add_argument("--radius", type=float, default=0.25, help="spring circle radius, m")
    g.add_argument("--units", type=int, default=2, help="measuring units in series (2)")
    g.add_argument("--json", action="store_true", help="print JSON instead of a table")
    g.set_defaults(func=_run_design)


def _run_design(args: argparse.Namespace) -> int:
    from forceobs.sensors.flange.design import design_large_sensor

    d = design_large_sensor(args.axial_force, args.lateral_force, args.radius, units=args.units)
    if args.json:
        print(json.dumps({"s_x": d.s_x, "s_yz": d.s_yz, "radius": d.radius,
                          "force_range": d.force_range.tolist(),
                          "moment_range": d.moment_range.tolist(),
                          "deflection_range": d.deflection_range.tolist(),
                          "moment_factors": d.moment_factors.tolist(),
                          "yz_isotropic": d.yz_isotropic}, indent=2))
    else:
        print(d.table())
    return 0


def _fmt_rows(rows: list[dict]) -> str:
    out = ["| scenario | variant | x drift [mm] | beta drift [mrad] | real beta [mrad] "
           "| x / none | beta / none |",
           "| --- | --- | --- | --- | --- | --- | --- |"]
    for r in rows:
        out.append(f"| {r['scenario']} | {r['variant']} | {r['x_mm']:.4f} | {r['beta_mrad']:.4f} | "
                   f"{r['real_beta_mrad']:.4f} | {r['x_ratio']:.2%} | {r['beta_ratio']:.2%} |")
    return "\n".join(out)


def _run_demo(args: argparse.Namespace) -> int:
    from forceobs.demos.flange_plots import plot_detection, plot_scenario
    from forceobs.io.files import check_output_folder, output_folder
    from forceobs.sensors import ft
    from forceobs.sensors.flange.design import design_large_sensor
    from forceobs.sensors.flange.pose import ToolGeometry, twist_error
    from forceobs.sim.rigs.flange import (
        FlangeSimConfig,
        config_dict,
        default_robot,
        drift_table,
        run_experiment,
        simulate_flange,
    )

    args.out = check_output_folder(args.out, command="flange demo",
                                   expect=["runs.npz", "summary.json", "report.md"])
    if not args.no_plots:
        from forceobs.plotting import require_plots

        require_plots("--no-plots")                 # before the simulations, not after
    cfg = FlangeSimConfig(duration=args.duration, force=args.force, method=args.method,
                          offset=args.offset, seed=args.seed)
    cfg.check()
    robot = default_robot()
    design = design_large_sensor(1200.0, 1200.0, 0.25)
    sensor = design.sensor()
    runs = run_experiment(cfg, robot=robot, sensor=sensor, progress=sys.stderr.isatty())
    full = simulate_flange(replace(cfg, scenario="full", offset="tcp"), "nominal", robot=robot,
                           sensor=sensor)
    rows = drift_table(runs)
    geom = ToolGeometry.from_robot(robot)
    xi = runs[("surface", "rotation")].deflection[-1]
    terr = twist_error(geom.sensor_T_tcp, xi)
    plate = ft.ForcePlate()
    tables = ft.calibration_tables(ft.simulate_calibration(plate, np.random.default_rng(args.seed)))
    on = full.t >= min(1.0, full.t[-1] / 2)
    summary = {
        "settings": config_dict(cfg), "drift": rows,
        "design": {"s_x": design.s_x, "s_yz": design.s_yz, "radius": design.radius,
                   "moment_factors": design.moment_factors.tolist(),
                   "range_ratio": design.range_ratio.tolist(), "yz_isotropic": design.yz_isotropic},
        "twist_error": {"translation_m": terr[0], "rotation_rad": terr[1]},
        "detection": {"surface_delta_mean": float(runs[("surface", "translation")].delta[
            runs[("surface", "translation")].contact].mean()),
            "full_delta_max_second_half_or_after_1s": float(full.delta[on].max())},
    }
    report = ["# forceobs flange demo", "", "Final drift of the desired pose after contact "
              "(paper 002, figs. 9-12):", "", _fmt_rows(rows), "",
              "## Large-scale sensor (sec. 5)", "", design.table(), "",
              f"Twist (eq. 23-24) vs exact (eq. 11) TCP displacement at the final deflection: "
              f"{terr[0] * 1e6:.3f} um, {terr[1] * 1e6:.3f} urad.", "",
              "## Force plate calibration (thesis Tables 3.3-3.5, simulated ideal sensor)", ""]
    for m, tab in tables.items():
        report.append(ft.format_calibration_table(tab, m, ft.THESIS_TABLES.get(m)))
    with output_folder(args.out, command="flange demo") as tmp:
        if not args.no_plots:
            for s in ("surface", "hole"):
                plot_scenario(runs, s, tmp / f"flange_{s}.png")
            plot_detection(runs[("surface", "translation")], full, tmp / "flange_detection.png")
        arrays = {}
        for (s, v), r in list(runs.items()) + [(("full", "nominal"), full)]:
            for k in ("t", "desired_position", "desired_rotation", "real_position",
                      "real_rotation", "delta", "force", "torque", "contact", "deflection"):
                arrays[f"{s}/{v}/{k}"] = getattr(r, k)
        np.savez(tmp / "runs.npz", settings=json.dumps(config_dict(cfg)), **arrays)
        (tmp / "summary.json").write_text(json.dumps(summary, indent=2))
        (tmp / "report.md").write_text("\n".join(report) + "\n")
    print(_fmt_rows(rows))
    pngs = "" if args.no_plots else "flange_surface.png, flange_hole.png, flange_detection.png, "
    print(f"wrote {args.out}/ ({pngs}runs.npz, summary.json, report.md)", file=sys.stderr)
    return 0
