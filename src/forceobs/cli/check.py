"""``forceobs check``: a pre-flight report on a joint log before trusting a force estimate."""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from forceobs.cli.logopts import LOG_HELP, add_log_options, add_torque_hold_option
from forceobs.cli.robot_options import add_robot_options, robot_from_args


def register(sub: argparse._SubParsersAction) -> None:
    p = sub.add_parser(
        "check", help="pre-flight report on a joint log (exit 1 when something is wrong)",
        description="Checks LOG against the robot before an estimate is trusted: joint names, "
                    "rate and jitter, repeated stamps, velocity against dq/dt and its noise, "
                    "saturated or frozen channels, the ghost force on a contact-free stretch "
                    "at the chosen gain, and the suggested gain. One line per check; exit "
                    "status 0 when nothing is wrong, 1 when something is, 2 on a usage error.")
    p.add_argument("log", type=Path, help=LOG_HELP)
    add_robot_options(p)
    p.add_argument("--frame", default=None, help="frame of the ghost force (the tool frame)")
    p.add_argument("--gain", default="auto", metavar="K|K1,..,Kn|auto",
                   help="the gain the estimate will use ('auto': the suggested one)")
    p.add_argument("--bandwidth", type=float, default=None, metavar="HZ",
                   help="bandwidth of the suggested gain, Hz (10)")
    p.add_argument("--free", default=None, metavar="START:END",
                   help="contact-free stretch in s from the log's first sample (the first 3 s)")
    p.add_argument("--friction", default="robot",
                   help="friction JSON or preset name; 'robot' = the robot's preset, 'none'")
    p.add_argument("--deadband", default="0", metavar="RAD_S|auto",
                   help="standstill deadband of the estimate (see observe)")
    add_torque_hold_option(p)
    p.add_argument("--max-ghost", type=float, default=None, metavar="N",
                   help="ghost force above this is a problem, N (5)")
    add_log_options(p)
    p.set_defaults(func=run)


def run(args: argparse.Namespace) -> int:
    from forceobs.cli.observe import deadband_option
    from forceobs.cli.observer_options import gain_option, parse_span
    from forceobs.errors import ForceobsError, InvalidParameter, LogError
    from forceobs.io.log import load_log
    from forceobs.observers.preflight import MAX_GHOST, Finding, preflight

    robot = robot_from_args(args)
    frame = args.frame or robot.tool_frame
    robot.frame_id(frame)
    free = parse_span(args.free, "--free")
    max_ghost = MAX_GHOST if args.max_ghost is None else args.max_ghost
    if not max_ghost > 0:
        raise InvalidParameter("--max-ghost", args.max_ghost, "give a force > 0 in N")
    gain = "auto" if args.gain == "auto" else gain_option(args.gain, robot.nv)
    raw = load_log(args.log, None, columns=args.columns, topic=args.topic, stamp=args.stamp)
    try:
        log = raw.for_robot(robot)
    except LogError as exc:
        # the one thing check is for: a log that does not belong to this robot is a finding
        print(Finding("joints", "problem", str(exc)).line())
        return 1
    deadband = deadband_option(args.deadband, log, free, robot.nv)
    try:
        report = preflight(robot, log, gain=gain, bandwidth=args.bandwidth, free=free,
                           friction=args.friction, deadband=deadband, frame=frame,
                           torque_hold=args.torque_hold, max_ghost=max_ghost)
    except InvalidParameter:
        raise
    except ForceobsError as exc:
        print(Finding("log", "problem", str(exc)).line())
        return 1
    print(report.text())
    bad = sum(f.level == "problem" for f in report.findings)
    print(f"{args.log}: {'fit for the observer' if report.ok else f'{bad} problem(s)'}",
          file=sys.stderr)
    return 0 if report.ok else 1
