"""``forceobs identify``: joint friction (and base inertial parameters) from a contact-free log."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from forceobs.cli.logopts import LOG_HELP, add_log_options, add_torque_hold_option, read_log
from forceobs.cli.robot_options import add_robot_options, robot_from_args
from forceobs.errors import InvalidParameter

#: What a robot description written by `--with-inertia` says of its source (and how a later run
#: knows the file is its own to replace).
WRITTEN_BY = "forceobs identify --with-inertia"


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "identify", help="identify joint friction from a contact-free joint log",
        description="Least squares on tau - (M qdd + C qd + g) (or window-integrated momentum) "
                    "for Coulomb, viscous and offset friction per joint, with 95% intervals. "
                    "OUT loads straight into `forceobs observe --friction OUT`.")
    p.add_argument("log", type=Path, help="contact-free " + LOG_HELP)
    add_robot_options(p)
    p.add_argument("--model", choices=("coulomb-viscous", "tanh", "stribeck", "gaz"),
                   default="coulomb-viscous",
                   help="friction shape (the nonlinear ones are fitted with CasADi/IPOPT)")
    p.add_argument("--method", choices=("acceleration", "momentum"), default="acceleration",
                   help="regress on smoothed accelerations, or on momentum over windows "
                        "(acceleration-free, coulomb-viscous only)")
    p.add_argument("--with-inertia", action="store_true",
                   help="identify the rigid-body base parameters too (URDF inertias not "
                        "trusted) and write a robot description with them and this friction")
    p.add_argument("--description", type=Path, default=None, metavar="ROBOT.toml",
                   help="with --with-inertia: the robot description to write (default: OUT "
                        "with .toml); load it with --robot ROBOT.toml in observe, sweep, "
                        "simulate")
    p.add_argument("--no-offset", action="store_true", help="no constant torque offset F0")
    p.add_argument("--v-min", type=float, default=None,
                   help="leave out samples slower than this, rad/s (0.05; 0 for tanh/gaz)")
    p.add_argument("--window", type=float, default=None,
                   help="Savitzky-Golay window in s (0.05), or the momentum window (0.1)")
    p.add_argument("--order", type=int, default=3,
                   help="Savitzky-Golay polynomial order (3; 2-5 suit a derivative)")
    p.add_argument("--velocity-scale", default="robot", metavar="robot|fit|RAD_S",
                   help="sign smoothing tanh(qd / vs) of the coulomb-viscous shape: 'robot' keeps "
                        "the robot's preset (the shape the observer compensates), 'fit' fits it, "
                        "or a number (0 = exact sign)")
    add_torque_hold_option(p)
    p.add_argument("--confidence", type=float, default=0.95, help="interval level (0.95)")
    p.add_argument("--out", type=Path, required=True, help="friction JSON to write")
    add_log_options(p)
    p.set_defaults(func=run)


def check_args(args: argparse.Namespace) -> None:
    """The options' ranges, before any work (one-line InvalidParameter naming the option)."""
    import numpy as np

    if args.window is not None and not (np.isfinite(args.window) and args.window > 0):
        raise InvalidParameter("--window", args.window, "must be a positive duration in s "
                               "(leave it out for the default, 0.05 s or 0.1 s for momentum)")
    if args.order < 1:
        raise InvalidParameter("--order", args.order, "must be >= 1 (2-5 suit derivatives)")
    if args.v_min is not None and not (np.isfinite(args.v_min) and args.v_min >= 0):
        raise InvalidParameter("--v-min", args.v_min, "must be >= 0 rad/s")
    if not 0 < args.confidence < 1:
        raise InvalidParameter("--confidence", args.confidence, "must be in (0, 1), e.g. 0.95")


#: Largest RMS difference between the smoothed and the logged velocity, relative to the
#: velocity's RMS, that a differentiator may leave (a good one leaves about 1 %).
MAX_SMOOTHING_ERROR = 0.5


def check_smoothing(diff, log) -> None:
    """Refuse a Savitzky-Golay order/window that does not reproduce the logged velocity.

    A polynomial order close to the window length makes the least-squares fit of the filter
    ill-conditioned: the "smoothed" velocity comes out near zero and every sample then looks
    still. Compared away from the ends, where the filter is symmetric.
    """
    import numpy as np

    from forceobs.identification.differentiate import clock_summary

    clock = clock_summary(log.t)
    dt = clock["median_dt"]
    w = diff.samples(dt)
    if len(log.t) < 3 * w:
        return                                   # the identifier reports a too short log
    import warnings

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")          # scipy's RankWarning: reported below
        vs = diff.smooth(log.v, dt if clock["even"] else log.t)  # uneven: fitted in time
    h = w // 2 + 1
    raw = log.v[h:-h]
    scale = np.sqrt(np.mean(raw**2, axis=0))
    moving = scale > 1e-9
    if not moving.any():
        return
    err = np.sqrt(np.mean((vs[h:-h] - raw) ** 2, axis=0))[moving] / scale[moving]
    worst = float(np.max(err))
    if not worst <= MAX_SMOOTHING_ERROR:
        raise InvalidParameter(
            "--order", diff.order,
            f"with a {w}-sample window ({diff.window:g} s) the Savitzky-Golay filter does not "
            f"reproduce the velocity (RMS difference {worst:.0%} of it): a fit of this order is "
            "ill-conditioned and smooths the velocity away; use a lower --order (2..5)")


def run(args: argparse.Namespace) -> int:
    from forceobs.identification.differentiate import Differentiator
    from forceobs.identification.friction_id import identify_friction
    from forceobs.identification.momentum_id import identify_friction_momentum

    if args.out.suffix.lower() != ".json":
        raise InvalidParameter("--out", str(args.out), "use a .json file name")
    check_args(args)
    description = None
    if args.with_inertia:
        description = args.description or args.out.with_suffix(".toml")
        if description.suffix.lower() != ".toml":
            raise InvalidParameter("--description", str(description), "use a .toml file name")
        _check_description_target(description, args.robot)
    elif args.description is not None:
        raise InvalidParameter("--description", str(args.description),
                               "needs --with-inertia (only then are inertias identified)")
    robot = robot_from_args(args)
    log = read_log(args, args.log, robot)
    if args.method == "momentum":
        if args.model != "coulomb-viscous" or args.with_inertia:
            raise InvalidParameter("--method", "momentum",
                                   "supports --model coulomb-viscous without --with-inertia")
        fit = identify_friction_momentum(
            robot, log, window=0.1 if args.window is None else args.window,
            offset=not args.no_offset,
            v_min=0.05 if args.v_min is None else args.v_min, confidence=args.confidence,
            torque_hold=args.torque_hold, velocity_scale=args.velocity_scale)
    else:
        diff = Differentiator("savgol", 0.05 if args.window is None else args.window,
                              args.order)
        check_smoothing(diff, log)
        fit = identify_friction(robot, log, model=args.model, offset=not args.no_offset,
                                with_inertia=args.with_inertia, v_min=args.v_min,
                                differentiator=diff, confidence=args.confidence,
                                torque_hold=args.torque_hold, velocity_scale=args.velocity_scale)
    fit.settings["log"] = str(args.log)
    fit.settings["log_source"] = log.source
    desc = None
    if description is not None and fit.inertia is not None:
        from forceobs.model.robot import description_from_parameters

        desc = description_from_parameters(
            robot, fit.inertia.full_parameters(robot), friction=args.out.resolve(),
            name=description.stem,
            source=f"{WRITTEN_BY} on {args.log} (robot {args.robot}): "
                   f"{fit.inertia.rank} base parameters and the friction of {args.out.name}")
    fit.save(args.out)
    if desc is not None and description is not None:
        desc.save(description)
    print(fit.table())
    if desc is not None:
        odd = [n for n, li in desc.links.items() if not li.is_physical()]
        note = (f"; {len(odd)} of {len(desc.links)} links ({', '.join(odd)}) are not physically "
                "consistent on their own: only the identifiable combinations are meaningful"
                if odd else "")
        print(f"wrote {args.out} and {description} (identified inertia with this friction; "
              f"use: forceobs observe LOG --robot {description}){note}", file=sys.stderr)
    else:
        print(f"wrote {args.out} (use: forceobs observe LOG --robot {args.robot} "
              f"--friction {args.out})", file=sys.stderr)
    return 0


def _check_description_target(path: Path, robot: str) -> None:
    """Never overwrite a description forceobs did not write, nor the one the robot came from."""
    if Path(str(robot)).expanduser().resolve() == path.expanduser().resolve():
        raise InvalidParameter("--description", str(path), "is the robot's own description; "
                               "give another file name")
    if path.exists():
        try:
            ours = WRITTEN_BY in path.read_text(errors="replace")
        except OSError:
            ours = False
        if not ours:
            raise InvalidParameter("--description", str(path), "exists and was not written by "
                                   "`forceobs identify`; move it or give --description NEW.toml")

