"""``forceobs identify``: joint friction (and base inertial parameters) from a contact-free log."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from ..errors import InvalidParameter
from .robot_options import add_robot_options, robot_from_args


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "identify", help="identify joint friction from a contact-free joint log",
        description="Least squares on tau - (M qdd + C qd + g) (or window-integrated momentum) "
                    "for Coulomb, viscous and offset friction per joint, with 95% intervals. "
                    "OUT loads straight into `forceobs observe --friction OUT`.")
    p.add_argument("log", type=Path, help="contact-free joint log (.npz or .csv)")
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
    p.add_argument("--order", type=int, default=3, help="Savitzky-Golay polynomial order (3)")
    p.add_argument("--torque-hold", choices=("zoh", "linear"), default="zoh")
    p.add_argument("--confidence", type=float, default=0.95, help="interval level (0.95)")
    p.add_argument("--out", type=Path, required=True, help="friction JSON to write")
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from ..identification.differentiate import Differentiator
    from ..identification.friction_id import identify_friction
    from ..identification.momentum_id import identify_friction_momentum
    from ..log import load_log

    if args.out.suffix.lower() != ".json":
        raise InvalidParameter("--out", str(args.out), "use a .json file name")
    description = None
    if args.with_inertia:
        description = args.description or args.out.with_suffix(".toml")
        if description.suffix.lower() != ".toml":
            raise InvalidParameter("--description", str(description), "use a .toml file name")
    elif args.description is not None:
        raise InvalidParameter("--description", str(args.description),
                               "needs --with-inertia (only then are inertias identified)")
    robot = robot_from_args(args)
    log = load_log(args.log, robot)
    if args.method == "momentum":
        if args.model != "coulomb-viscous" or args.with_inertia:
            raise InvalidParameter("--method", "momentum",
                                   "supports --model coulomb-viscous without --with-inertia")
        fit = identify_friction_momentum(
            robot, log, window=args.window or 0.1, offset=not args.no_offset,
            v_min=0.05 if args.v_min is None else args.v_min, confidence=args.confidence,
            torque_hold=args.torque_hold)
    else:
        diff = Differentiator("savgol", args.window or 0.05, args.order)
        fit = identify_friction(robot, log, model=args.model, offset=not args.no_offset,
                                with_inertia=args.with_inertia, v_min=args.v_min,
                                differentiator=diff, confidence=args.confidence,
                                torque_hold=args.torque_hold)
    fit.settings["log"] = str(args.log)
    desc = None
    if description is not None and fit.inertia is not None:
        from ..robot import description_from_parameters

        desc = description_from_parameters(
            robot, fit.inertia.full_parameters(robot), friction=args.out.resolve(),
            name=description.stem,
            source=f"forceobs identify --with-inertia on {args.log} (robot {args.robot}): "
                   f"{fit.inertia.rank} base parameters and the friction of {args.out.name}")
    fit.save(args.out)
    if desc is not None:
        desc.save(description)
    print(fit.table())
    if desc is not None:
        print(f"wrote {args.out} and {description} (identified inertia with this friction; "
              f"use: forceobs observe LOG --robot {description})", file=sys.stderr)
    else:
        print(f"wrote {args.out} (use: forceobs observe LOG --robot {args.robot} "
              f"--friction {args.out})", file=sys.stderr)
    return 0
