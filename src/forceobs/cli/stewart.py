"""``forceobs stewart demo | estimate``: the Stewart-platform estimator of paper 003."""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path
from typing import Any

import numpy as np

from forceobs.cli.outputs import add_overwrite_option, claim_file
from forceobs.cli.robot_options import add_robot_options, robot_from_args
from forceobs.errors import InvalidParameter, LogError


def register(sub: argparse._SubParsersAction) -> None:
    """Add the ``stewart`` command group."""
    p = sub.add_parser("stewart", help="pneumatic Stewart platform: force and contact point "
                                       "from leg position errors (paper 003)")
    s = p.add_subparsers(dest="stewart_command", metavar="ACTION", parser_class=type(p))
    d = s.add_parser("demo", help="simulate figs. 7-9 (normal push, three impulses) and print "
                                  "estimated force and contact point against the truth")
    d.add_argument("--out", default="results/stewart-demo", help="output folder (PNGs, JSON, npz)")
    d.add_argument("--radius", type=float, default=0.15, help="shell radius in m")
    d.add_argument("--force", type=float, default=20.0, help="peak force of each push in N")
    d.add_argument("--alpha-deg", type=float, default=120.0, help="contact azimuth in deg")
    d.add_argument("--beta-deg", type=float, default=42.0, help="contact elevation in deg")
    d.add_argument("--quantize", action="store_true",
                   help="quantise sensors like the paper's (12.2 um, 29.4 Pa)")
    d.add_argument("--impedance", choices=("rational", "eq17-fit", "eq17"), default="rational",
                   help="leg model: identified 2nd-order (eq. 7 shape, default), identified eq. 17,"
                        " or eq. 17 with the paper's K, T1 (no identification, fast)")
    d.add_argument("--no-plots", action="store_true", help="skip the PNGs")
    d.add_argument("--seed", type=int, default=0, help="seed of the identification force")
    d.set_defaults(func=_run_demo)
    e = s.add_parser("estimate", help="wrench (and contact point) from a log of leg "
                                      "displacements on your platform")
    e.add_argument("log", help=".npz with 't' (N,) in s (uniform), 'l' (N, 6) measured piston "
                   "displacements in m, 'l_ref' (N, 6) or (6,) their references; the log must "
                   "start with an unloaded stretch (--zero-time)")
    add_robot_options(e, default="stewart6",
                      help_suffix=" of the platform, with frames base_a..f, plate_a..f, platform "
                                  "and optionally shell (default stewart6)")
    e.add_argument("--out", required=True, help="output .npz")
    add_overwrite_option(e)
    e.add_argument("--stroke", type=float, default=0.035, help="piston stroke in m (0.035)")
    e.add_argument("--K", type=float, default=6.0e4, help="leg integral stiffness K, N/m (eq. 17)")
    e.add_argument("--T1", type=float, default=0.13, help="leg time constant T1, s (eq. 17)")
    e.add_argument("--omega-n", type=float, default=8.0, help="target response wn, rad/s")
    e.add_argument("--zeta", type=float, default=1.0, help="target response damping")
    e.add_argument("--hold", choices=("zoh", "linear", "tustin"), default="zoh",
                   help="how the controllers apply l_ref between samples (zoh: held)")
    e.add_argument("--zero-time", type=float, default=0.25,
                   help="length in s of the unloaded stretch the log starts with; its mean leg "
                        "error is the zero (default 0.25; 0 = the first sample)")
    e.add_argument("--method", choices=("full", "diagonal"), default="full",
                   help="J^T f at the measured pose, or the paper's eq. 10 (diagonal J^T J)")
    e.add_argument("--frame", default=None, help="plate frame of the wrench (default: shell, "
                                                 "else platform)")
    e.add_argument("--radius", type=float, default=None,
                   help="shell radius in m: also locate the contact point (eq. 12-14)")
    e.add_argument("--min-force", type=float, default=1.0,
                   help="locate the contact only where |f| exceeds this, N")
    e.set_defaults(func=_run_estimate)


def _angle_ok(name: str, value: float, limit: float) -> None:
    if not (np.isfinite(value) and abs(value) <= limit):
        raise InvalidParameter(name, value, f"give a finite angle within +-{limit:g} deg")


def _run_demo(args: argparse.Namespace) -> int:
    from forceobs.demos.stewart import format_summary, run_demo

    _angle_ok("--beta-deg", args.beta_deg, 90.0)
    _angle_ok("--alpha-deg", args.alpha_deg, 360.0)
    if not (np.isfinite(args.radius) and 0 < args.radius <= 1.0):
        raise InvalidParameter("--radius", args.radius, "give the shell radius in m, 0 < r <= 1")
    if not args.no_plots:
        from forceobs.plotting import require_plots

        require_plots("--no-plots")
    summary = run_demo(args.out, radius=args.radius, force=args.force, alpha_deg=args.alpha_deg,
                       beta_deg=args.beta_deg, quantize=args.quantize,
                       impedance=args.impedance, seed=args.seed, plots=not args.no_plots,
                       progress=sys.stderr.isatty())
    print(format_summary(summary))
    from pathlib import Path

    pngs = sorted(p.name for p in Path(args.out).glob("fig*.png"))   # no fig7 under eq17
    print(f"wrote {args.out}/summary.json, runs.npz" + (f", {', '.join(pngs)}" if pngs else ""))
    return 0


def _load(path: Path) -> dict[str, np.ndarray]:
    from forceobs.io.log import open_npz

    if not path.is_file():
        raise LogError("no such file; give an .npz log with t, l, l_ref", path=path)
    if path.suffix.lower() != ".npz":
        raise LogError("is not an .npz; give an .npz log with t, l, l_ref (leg lengths in m)",
                       path=path)
    out = {}
    with open_npz(path) as z:           # object arrays are one-line LogErrors naming them
        for key in ("t", "l", "l_ref"):
            if key not in z.files:
                raise LogError(f"no array {key!r}; arrays are {', '.join(z.files)}", path=path,
                               column=key)
            try:
                out[key] = np.asarray(z[key], dtype=float)
            except (TypeError, ValueError):
                raise LogError(f"not numeric (dtype {z[key].dtype})", path=path,
                               column=key) from None
    return out


def _run_estimate(args: argparse.Namespace) -> int:
    from forceobs.io.files import atomic_path, record_output_file
    from forceobs.sensors.stewart.contact import estimate_shell_contact
    from forceobs.sensors.stewart.estimate import estimate_stewart_wrench
    from forceobs.sensors.stewart.impedance import LegImpedance
    from forceobs.sensors.stewart.platform import StewartPlatform

    for name, v in (("--K", args.K), ("--T1", args.T1), ("--stroke", args.stroke),
                    ("--omega-n", args.omega_n), ("--zeta", args.zeta),
                    ("--min-force", args.min_force)):
        if not (np.isfinite(v) and v > 0):
            raise InvalidParameter(name, v, "must be a positive finite number (SI units)")
    if args.radius is not None and not (np.isfinite(args.radius) and 0 < args.radius <= 1.0):
        raise InvalidParameter("--radius", args.radius, "give the shell radius in m, 0 < r <= 1")
    if not (np.isfinite(args.zero_time) and args.zero_time >= 0):
        raise InvalidParameter("--zero-time", args.zero_time, "give the length in s (>= 0) of "
                               "the unloaded stretch the log starts with")
    path = Path(args.log)
    robot = robot_from_args(args)
    out = claim_file(args, args.out, robot=robot)
    data = _load(path)
    platform = StewartPlatform(robot, stroke=args.stroke)
    t, l = data["t"], data["l"]
    if t.ndim != 1 or len(t) < 2:
        raise LogError(f"shape {t.shape}: give (N,) times, N >= 2", path=path, column="t")
    if l.shape != (len(t), 6):
        raise LogError(f"shape {l.shape}: give ({len(t)}, 6) displacements of legs a..f in m",
                       path=path, column="l")
    est = estimate_stewart_wrench(platform, t, l, data["l_ref"],
                                  impedance=LegImpedance(args.K, args.T1), frame=args.frame,
                                  method=args.method, omega_n=args.omega_n, zeta=args.zeta,
                                  hold=args.hold, zero_time=args.zero_time)
    arrays: dict[str, Any] = {"t": t, "wrench": est.wrench, "wrench_plate": est.wrench_local,
                              "h": est.h, "leg_force": est.leg_force}
    if args.radius is not None:
        point = np.full((len(t), 3), np.nan)
        valid = np.zeros(len(t), bool)
        for i in np.flatnonzero(est.magnitude > args.min_force):
            c = estimate_shell_contact(est.wrench[i], args.radius, min_force=args.min_force)
            point[i], valid[i] = c.point, c.well_posed
        R = est.rotation
        assert R is not None  # est.wrench_local above has checked it
        arrays.update(contact_point=point, contact_valid=valid,
                      contact_point_plate=np.einsum("nji,nj->ni", R, point))
    where = est.frame
    settings = {"robot": platform.robot.name, "frame": where, "method": args.method,
                "impedance": {"K": args.K, "T1": args.T1}, "hold": args.hold,
                "zero_time": args.zero_time,
                "omega_n": args.omega_n, "zeta": args.zeta, "radius": args.radius,
                "reference": "wrench: world axes at the frame origin; wrench_plate: the frame's "
                             "axes; contact_point: world axes from the frame origin"}
    with atomic_path(out) as tmp, open(tmp, "wb") as fh:
        np.savez(fh, **arrays, settings=json.dumps(settings))
    record_output_file(out, "stewart estimate")
    k = int(np.argmax(est.magnitude))
    print(f"{len(t)} samples on {platform.robot.name}, wrench at frame {where!r}"
          + ("" if platform.shell_frame else " (the model has no 'shell' frame: the wrench is "
             "at the plate origin)")
          + f"; largest |f| {est.magnitude[k]:.2f} N at t = {t[k]:.3f} s")
    print(f"wrote {args.out}", file=sys.stderr)
    return 0
